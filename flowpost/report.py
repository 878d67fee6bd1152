"""One-page report of a run: every figure as PNG, a metrics table (JSON and CSV) and an
``index.html`` showing them (``flowpost report``): a short summary first (the headline numbers,
beside the paper's for one of its reference runs, and the units), then the figures, then the
full table with what each count and front means, the run and its scenario.

The analysis is computed once and kept in the report folder (``analysis.nc``); a later report of
the same run reuses it. An analysis file of another run is refused (its fingerprint differs).

This module only renders: the metrics are computed below it
(:func:`flowpost.run_metrics.report_metrics`), the summary's numbers set beside the paper's in
:mod:`flowpost.validation.headline`, and the figures drawn by :mod:`flowpost.plots` (their
captions: :mod:`flowpost.plots.captions`). Of flowpost, only the command line imports it (the
demo's kernel warm-up, :mod:`flowpost.commands._warmup`, draws a small report).
"""

from __future__ import annotations

import contextlib
import csv
import html
import json
import logging
import pathlib
import sys

from flowpost.io.wording import Spelling, Worded, spell
from flowpost.plots.captions import CAPTIONS, COMPARE_CAPTIONS
from flowpost.run_metrics import report_metrics
from flowpost.validation.headline import paper_scenario, summary_rows

__all__ = ["write_report", "write_comparison", "MissingFiguresError", "ANALYSIS_NAME",
           "COMPARE_CAPTIONS", "UNITS", "paper_scenario", "summary_rows", "count_legend"]

logger = logging.getLogger(__name__)

ANALYSIS_NAME = "analysis.nc"

UNITS = ("Units are SI throughout (m, s, J, m^3; angles in degrees, volumes also in L where "
         "marked): shares of the dissipation and solid fractions are fractions of 1 (0.662 is "
         "66.2 %) in this page, its figures and every file (metrics.json, metrics.csv, the "
         "analysis, flowpost export --csv); angular velocities are in rad/s (the paper's Fig. 8 "
         "gives degree/s: 1 rad/s = 57.3 degree/s).")
"""The report's statement of its units, shown on its page."""


class MissingFiguresError(RuntimeError):
    """Figures of a report (or a comparison) could not be drawn. It was written without them;
    its page (and a report's ``metrics.json``, ``missing_figures``) says why. The message names
    the parameter that accepts that, ``allow_missing`` (``params``; the command line names its
    flag, :mod:`flowpost.io.wording`).

    Attributes
    ----------
    index : pathlib.Path
        The report's ``index.html``.
    failures : dict of str to str
        Figure name -> why it could not be drawn.
    """

    params = ("allow_missing",)

    def __init__(self, index, failures):
        self.index = pathlib.Path(index)
        self.failures = dict(failures)
        why = "; ".join(f"{name}: {reason}" for name, reason in self.failures.items())
        self.template = (f"{len(self.failures)} figure(s) could not be drawn ({why}); the page "
                         f"{self.index} was written without them (pass `allow_missing=` to "
                         "accept that)")
        super().__init__(spell(self.template, self.params))

    def worded(self, spelling: Spelling | None = None) -> str:
        """The message with ``spelling``'s words for ``allow_missing`` (Python's by default;
        :func:`flowpost.io.wording.spell`)."""
        return spell(self.template, self.params, spelling)


def _reason(exc: BaseException) -> str:
    """One line saying why a figure failed."""
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text.splitlines()[0]}" if text else type(exc).__name__


def write_report(run_path, out_dir=None, analysis=None, force: bool = False,
                 progress: bool | None = None, workers: int | None = None,
                 measured=None, allow_missing: bool = False) -> pathlib.Path:
    """Write the report of a run and return the path of its ``index.html``.

    A figure that cannot be drawn does not stop the report: the page says why in its place, the
    reason is logged (a warning of this module's logger) and, unless ``allow_missing``,
    :class:`MissingFiguresError` is raised once everything else is written. A figure whose data
    the run lacks (e.g. energies) is drawn with panels that say so and is not a failure.

    Parameters
    ----------
    run_path : path-like or Run
        The run file, or a run already opened (e.g. another code's, with
        ``flowpost.open_run(path, dt=..., axes=...)``).
    out_dir : path-like, optional
        Folder of the report (default ``<run name>_report`` beside the run). A folder that
        already holds a report is refused unless ``force``.
    analysis : path-like or xarray.Dataset, optional
        An analysis of this run (from ``flowpost analyse``); refused if it is of another run.
        Default: ``out_dir/analysis.nc`` when it matches the run, else a new analysis (saved
        there).
    force : bool
        Overwrite an existing report.
    progress : bool, optional
        Progress bars (default: when stderr is a terminal).
    workers : int, optional
        Processes of the analysis.
    measured : path-like, optional
        A measured deposit contour for Fig. 5 (CSV, see :func:`flowpost.plots.kinematics.read_contour_csv`).
    allow_missing : bool
        Return normally when figures could not be drawn (they are still logged and listed).

    Returns
    -------
    pathlib.Path
        ``out_dir/index.html``.

    Raises
    ------
    MissingFiguresError
        When figures could not be drawn and not ``allow_missing`` (after the report is written).
    """
    from flowpost.io import open_run
    from flowpost.plots import DPI, FIGURES, NEEDS_RUN

    given = run_path if hasattr(run_path, "frame") else None   # an open Run (other codes' runs)
    run_path = pathlib.Path(given.path if given is not None else run_path)
    out_dir = (run_path.with_name(run_path.stem + "_report") if out_dir is None
               else pathlib.Path(out_dir))
    if out_dir.exists() and not out_dir.is_dir():
        raise FileExistsError(f"{out_dir} exists and is not a folder; expected a report folder")
    index = out_dir / "index.html"
    if index.exists() and not force:
        raise FileExistsError(Worded(f"{out_dir} already holds a report; pass `force=` to "
                                     "overwrite it", ["force"]))
    if progress is None:
        progress = sys.stderr.isatty()
    with (contextlib.nullcontext(given) if given is not None else open_run(run_path)) as run:
        out_dir.mkdir(parents=True, exist_ok=True)
        from flowpost.analysis.pipeline import from_first_particles, load_or_analyse

        ds, how = load_or_analyse(run, analysis, cache=out_dir / ANALYSIS_NAME, force=force,
                                  save=True, workers=workers, progress=progress)

        ds = from_first_particles(ds)          # figures start at the first frame with particles
        figures, failures = [], {}
        names = list(FIGURES)
        if progress:
            from tqdm.auto import tqdm

            names = tqdm(names, desc="figures", unit="figure")
        for name in names:
            try:
                kwargs = {"run": run} if name in NEEDS_RUN else {}
                if name == "fig5" and measured is not None:
                    kwargs["measured"] = measured
                fig = FIGURES[name](ds, **kwargs)
                fig.savefig(out_dir / f"{name}.png", dpi=DPI)
                figures.append(name)
            except Exception as exc:  # one broken figure must not lose the report
                failures[name] = _reason(exc)
                logger.warning("%s could not be drawn: %s", name, failures[name],
                               exc_info=logger.isEnabledFor(logging.DEBUG))
        summary = run.summary()
        scenario = run.scenario
    rows = report_metrics(ds)
    _write_metrics(out_dir, rows, ds, failures)
    index.write_text(_html(run_path, ds, rows, figures, failures, summary, scenario, how))
    if failures and not allow_missing:
        raise MissingFiguresError(index, failures)
    return index


def _write_metrics(out_dir, rows, ds, failures):
    meta = {k: ds.attrs.get(k) for k in ("run_path", "run_hash", "alpha", "evict_radius",
                                         "bin_width", "threshold", "smooth_dx",
                                         "smooth_dt")}
    data = {"run": {k: (v.item() if hasattr(v, "item") else v) for k, v in meta.items()},
            "metrics": {name: {"value": value, "unit": unit, "description": text}
                        for name, value, unit, text in rows},
            "missing_figures": dict(failures)}
    (out_dir / "metrics.json").write_text(json.dumps(data, indent=2) + "\n")
    with open(out_dir / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["name", "value", "unit", "description"])
        for name, value, unit, text in rows:
            w.writerow([name, "" if value is None else value, unit, text])


def _smoothing_text(ds) -> str:
    """The smoothing of the x-density and of the fronts, as the analysis recorded it."""
    dx, dt = ds.attrs.get("smooth_dx"), ds.attrs.get("smooth_dt")
    if dx is None or dt is None:
        return ""
    return (f"; x-density smoothed by LOWESS over +-{_fmt(float(dx))} m and "
            f"+-{_fmt(float(dt))} s; X_min(t) and X_max(t) from the kept particles (a sliding "
            f"segment), smoothed over +-{_fmt(float(dt))} s")


def _fmt(value) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


_STYLE = ("<style>body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;"
          "color:#222}img{max-width:100%;border:1px solid #ddd}table{border-collapse:collapse}"
          "td,th{border:1px solid #ccc;padding:3px 8px;text-align:left;vertical-align:top}"
          "td.num{text-align:right;white-space:nowrap}"
          "pre{background:#f6f6f6;padding:1em;overflow-x:auto}"
          "pre.wrap{white-space:pre-wrap;overflow-wrap:anywhere}figure{margin:2em 0}"
          ".err{color:#a00}.note{color:#555;font-size:90%}</style></head><body>")


def count_legend(rows) -> str:
    """What the table's counts and fronts are, with this run's numbers, as one paragraph."""
    v = {name: value for name, value, *_ in rows}

    def num(name, unit=""):
        x = v.get(name)
        return "n/a" if x is None else (f"{x:,}" if isinstance(x, int) else f"{x:.3g}{unit}")

    return (f"Counts: n_particles ({num('n_particles')}) is every particle of the run; "
            f"n_kept_final ({num('n_kept_final')}) those the eviction keeps at the last frame "
            f"(another centre within the eviction radius), n_evicted_final "
            f"({num('n_evicted_final')}) the isolated rest; n_deposit ({num('n_deposit')}) the "
            "deposit, the largest group of kept particles linked within the eviction radius "
            "(the deposit metrics R, L, W, H, X_CM are its). Fronts: runout "
            f"({num('runout', ' m')}) reaches the deposit's farthest brick corner; "
            f"front_final_x ({num('front_final_x', ' m')}) is the x-density front X_max of the "
            "kept centres (where the smoothed particles per segment fall below the threshold), "
            "which lies behind it.")


def _html(run_path, ds, rows, figures, failures, summary, scenario, how) -> str:
    e = html.escape
    compare = paper_scenario(ds)
    head = ("<tr><th>metric</th><th>what</th><th>this run</th>"
            + ("<th>paper (Mollon et al. 2012)</th>" if compare else "") + "<th>unit</th></tr>")
    parts = [
        "<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>",
        f"<title>flowpost report: {e(run_path.name)}</title>",
        _STYLE,
        f"<h1>Report of {e(run_path.name)}</h1>",
        "<h2>Summary</h2>",
        "<p>" + ("The run is one of the paper's reference runs: its numbers stand beside the "
                 "paper's (<code>flowpost validate</code> gives the verdicts)." if compare else
                 "The headline numbers (the paper's stand beside them for a run of its "
                 "reference scenarios).") + "</p>",
        f"<table>{head}",
    ]
    for name, what, ours, paper, unit in summary_rows(ds, rows):
        parts.append(f"<tr><td>{e(name)}</td><td>{e(what)}</td><td class='num'>{e(ours)}</td>"
                     + (f"<td class='num'>{e(paper)}</td>" if compare else "")
                     + f"<td>{e(unit or '1')}</td></tr>")
    parts += [
        "</table>",
        f"<p class='note'>{e(UNITS)}</p>",
        f"<p class='note'>Analysis {e(how)} with alpha = {e(_fmt(ds.attrs.get('alpha')))} m, "
        f"eviction radius {e(_fmt(ds.attrs.get('evict_radius')))} m, x-density segments of "
        f"{e(_fmt(ds.attrs.get('bin_width')))} m, threshold {e(_fmt(ds.attrs.get('threshold')))}"
        f"{e(_smoothing_text(ds))}"
        f" (Mollon et al. 2012, Appendix A). Files: <a href='metrics.json'>metrics.json</a>, "
        f"<a href='metrics.csv'>metrics.csv</a>, <a href='{ANALYSIS_NAME}'>{ANALYSIS_NAME}</a>."
        "</p>",
        "<h2>Figures</h2>",
    ]
    if failures:
        parts.append(f"<p class='err'>{len(failures)} figure(s) could not be drawn: "
                     f"{e(', '.join(failures))} (the reason is in each one's place below).</p>")
    for name in CAPTIONS:
        if name in figures:
            parts.append(f"<figure><img src='{name}.png' alt='{name}'><figcaption><b>{name}</b>: "
                         f"{e(CAPTIONS[name])}</figcaption></figure>")
        elif name in failures:
            parts.append(f"<p class='err'><b>{name}</b> could not be drawn: "
                         f"{e(failures[name])}</p>")
    parts += ["<h2>Metrics</h2>", f"<p>{e(count_legend(rows))}</p>",
              "<table><tr><th>name</th><th>value</th><th>unit</th><th>description</th></tr>"]
    for name, value, unit, text in rows:
        parts.append(f"<tr><td>{e(name)}</td><td class='num'>{e(_fmt(value))}</td>"
                     f"<td>{e(unit)}</td><td>{e(text)}</td></tr>")
    parts += ["</table>", "<h2>Run</h2>", f"<pre class='wrap'>{e(summary)}</pre>",
              "<h2>Scenario</h2>"]
    if scenario.strip():
        n_lines = len(scenario.splitlines())
        parts.append(f"<details{' open' if n_lines <= 200 else ''}><summary>the scenario the run "
                     f"was made from ({n_lines} lines of TOML)</summary><pre>{e(scenario)}</pre>"
                     "</details>")
    else:
        parts.append("<p>(the run records none)</p>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


# -- comparison of runs (Sect. 6, Figs. 11-16) -------------------------------------------------


def _check_names(names) -> list[str]:
    from flowpost.plots import COMPARE_FIGURES

    names = list(COMPARE_FIGURES) if names is None else [str(n) for n in names]
    bad = [n for n in names if n not in COMPARE_FIGURES]
    if bad or not names:
        raise ValueError(f"figures has {', '.join(map(repr, bad)) or 'no names'}; expected "
                         f"some of {', '.join(COMPARE_FIGURES)}")
    return list(dict.fromkeys(names))


def write_comparison(analyses, out_dir, names=None, labels=None, runs=None, inputs=None,
                     force: bool = False, allow_missing: bool = False) -> pathlib.Path:
    """Draw the comparison figures of several runs (Sect. 6, Figs. 11-16) as PNG into a folder,
    with an ``index.html`` listing the runs (labels, files) and the figures; return its path.

    As in :func:`write_report`, a figure that cannot be drawn does not stop the others: the
    page says why in its place, a warning of this module's logger names it and, unless
    ``allow_missing``, :class:`MissingFiguresError` is raised once everything else is written.
    A figure whose data a run lacks is drawn with panels that say so and is not a failure.

    Parameters
    ----------
    analyses : sequence of xarray.Dataset
        One analysis per run (:func:`flowpost.analyse`, or loaded with
        :func:`flowpost.analysis.pipeline.load_analysis`).
    out_dir : path-like
        The folder; one that exists and is not empty is refused unless ``force`` (its files of
        the same names are then replaced, the others kept).
    names : sequence of str, optional
        Figures to draw, keys of :data:`flowpost.plots.COMPARE_FIGURES` (default all:
        fig11 .. fig16).
    labels : sequence of str, optional
        One per analysis (default :func:`flowpost.plots.runs.run_labels`).
    runs : sequence of flowpost.io.Run or None, optional
        The open run of each analysis, for fig11 (the first) and fig13; default (or None
        entries) the run file each analysis records.
    inputs : sequence of path-like, optional
        The file each analysis was read or made from, for the page (default its run file).
    force : bool
    allow_missing : bool
        Return normally when figures could not be drawn (they are still logged and listed).

    Returns
    -------
    pathlib.Path
        ``out_dir/index.html``.

    Raises
    ------
    MissingFiguresError
        When figures could not be drawn and not ``allow_missing`` (after the page is written).
    """
    from flowpost.plots import COMPARE_FIGURES, DPI
    from flowpost.plots.runs import as_analyses, run_labels

    analyses = as_analyses(analyses)
    names = _check_names(names)
    labels = run_labels(analyses, labels)
    if runs is not None and len(runs) != len(analyses):
        raise ValueError(f"runs has {len(runs)} runs for {len(analyses)} analyses; expected one "
                         "per analysis")
    inputs = ([ds.attrs.get("run_path", "") for ds in analyses] if inputs is None
              else [str(p) for p in inputs])
    if len(inputs) != len(analyses):
        raise ValueError(f"inputs has {len(inputs)} files for {len(analyses)} analyses; "
                         "expected one per analysis")
    out_dir = pathlib.Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise FileExistsError(f"{out_dir} exists and is not a folder; expected a folder for the "
                              "figures")
    if out_dir.exists() and any(out_dir.iterdir()) and not force:
        raise FileExistsError(Worded(f"{out_dir} exists and is not empty; pass `force=` to "
                                     "write into it", ["force"]))
    out_dir.mkdir(parents=True, exist_ok=True)
    figures, failures = [], {}
    for name in names:
        kwargs = {}
        if name == "fig11" and runs is not None:
            kwargs["run"] = runs[0]
        elif name == "fig13" and runs is not None:
            kwargs["runs"] = list(runs)
        try:
            fig = COMPARE_FIGURES[name](analyses, labels=labels, **kwargs)
            fig.savefig(out_dir / f"{name}.png", dpi=DPI)
            figures.append(name)
        except Exception as exc:  # one broken figure must not lose the others
            failures[name] = _reason(exc)
            logger.warning("%s could not be drawn: %s", name, failures[name],
                           exc_info=logger.isEnabledFor(logging.DEBUG))
    index = out_dir / "index.html"
    index.write_text(_comparison_html(analyses, labels, inputs, names, figures, failures))
    if failures and not allow_missing:
        raise MissingFiguresError(index, failures)
    return index


def _comparison_html(analyses, labels, inputs, names, figures, failures) -> str:
    e = html.escape
    title = "Comparison of " + ", ".join(labels)
    parts = ["<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>",
             f"<title>flowpost: {e(title)}</title>", _STYLE, f"<h1>{e(title)}</h1>",
             "<p>Figures of Mollon et al. (2012), Sect. 6, drawn by <code>flowpost compare "
             "--figures</code> from one analysis per run.</p>",
             "<h2>Runs</h2>", "<table><tr><th>label</th><th>input</th><th>run file</th>"
                              "<th>frames</th><th>particles</th><th>slope (deg)</th></tr>"]
    for ds, label, given in zip(analyses, labels, inputs, strict=True):
        theta = ds.attrs.get("slope_angle_deg")
        parts.append(f"<tr><td>{e(label)}</td><td>{e(str(given))}</td>"
                     f"<td>{e(str(ds.attrs.get('run_path', '')))}</td>"
                     f"<td>{e(_fmt(ds.attrs.get('run_n_frames', ds.sizes.get('time'))))}</td>"
                     f"<td>{e(_fmt(ds.attrs.get('run_n_particles')))}</td>"
                     f"<td>{e(_fmt(None if theta is None else float(theta)))}</td></tr>")
    parts.append("</table><h2>Figures</h2>")
    if failures:
        parts.append(f"<p class='err'>{len(failures)} figure(s) could not be drawn: "
                     f"{e(', '.join(failures))} (the reason is in each one's place below).</p>")
    for name in names:
        if name in figures:
            parts.append(f"<figure><img src='{name}.png' alt='{name}'><figcaption><b>{name}</b>: "
                         f"{e(COMPARE_CAPTIONS[name])}</figcaption></figure>")
        else:
            parts.append(f"<p class='err'><b>{name}</b> could not be drawn: "
                         f"{e(failures.get(name, ''))}</p>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
