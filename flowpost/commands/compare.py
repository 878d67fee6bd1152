"""``flowpost compare RUN.h5 ... [-o FILE] [--band]``: Figure 10 across runs, or seed bands;
``flowpost compare RESULTS.json [-o FILE] [--band]``: Fig. 10 of a sweep's rows with the seeds'
error bars, or each case's effect in units of the seed scatter; ``flowpost compare
RUN_OR_ANALYSIS ... --figures fig12,... -o DIR``: Sect. 6's comparison figures (Figs. 11-16)
and an index.html."""

from __future__ import annotations

import contextlib
import pathlib

from flowpost.commands._input import add_input_options, open_input

_READ_OPTIONS = ("dt", "frame_interval", "axes", "radius", "box", "density")


def figure_names(text: str) -> list[str]:
    """The figures of ``--figures``: ``all`` (fig11 .. fig16) or a comma-separated list.

    Examples
    --------
    >>> figure_names("fig12, fig14"), len(figure_names("all"))
    (['fig12', 'fig14'], 6)
    """
    from flowpost.plots import COMPARE_FIGURES

    parts = [p.strip() for p in str(text).split(",") if p.strip()]
    if parts == ["all"]:
        return list(COMPARE_FIGURES)
    bad = [p for p in parts if p not in COMPARE_FIGURES]
    if bad or not parts:
        what = (f"names an unknown figure {', '.join(map(repr, bad))}" if bad
                else "names no figure")
        raise ValueError(f"--figures {what}; expected 'all' or a comma-separated list of "
                         f"{', '.join(COMPARE_FIGURES)}")
    return list(dict.fromkeys(parts))


def _open(args, path):
    """A run file, read with the reading options when it is another code's (a flowpost run
    file records what they say, and refuses them)."""
    from flowpost.io import open_run
    from flowpost.io.detect import detect

    if pathlib.Path(path).is_file() and detect(path) == "flowpost":
        return open_run(path)
    return open_input(args, path)


def _figures(args) -> int:
    from flowpost.analysis.pipeline import (
        analyse,
        check_matches,
        from_first_particles,
        input_kind,
        load_analysis,
    )
    from flowpost.plots import COMPARE_NEEDS_RUN
    from flowpost.report import write_comparison

    if args.band:
        raise ValueError("--band and --figures are two forms of compare; expected one of them")
    names = figure_names(args.figures)
    out = pathlib.Path(args.output or "compare")
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"{out} exists and is not a folder; with --figures, -o names the "
                              "folder of the figures")
    if out.exists() and any(out.iterdir()) and not args.force:
        raise FileExistsError(f"{out} exists and is not empty; pass --force to write into it")
    labels = None
    if args.labels is not None:
        labels = [v.strip() for v in args.labels.split(",")]
        if len(labels) != len(args.runs) or not all(labels):
            raise ValueError(f"--labels is {args.labels!r}: {len(labels)} names for "
                             f"{len(args.runs)} inputs; expected one non-empty name per input")
    needing = [n for n in names if n in COMPARE_NEEDS_RUN]
    analyses, runs = [], []
    with contextlib.ExitStack() as stack:
        for path in map(pathlib.Path, args.runs):
            run = None
            if input_kind(path) == "analysis":
                ds = load_analysis(path)
                if needing:
                    run_path = ds.attrs.get("run_path")
                    if not run_path or not pathlib.Path(run_path).exists():
                        raise FileNotFoundError(
                            f"{path}: its run file {run_path or '(none recorded)'} is missing; "
                            f"{' and '.join(needing)} {'draw' if len(needing) > 1 else 'draws'}"
                            " the run's particles (give the run file, or leave "
                            f"{'those figures' if len(needing) > 1 else 'it'} out)")
                    run = stack.enter_context(_open(args, run_path))
                    try:
                        check_matches(ds, run)
                    except ValueError as exc:
                        raise ValueError(f"{path}: {exc}") from None
            else:
                run = stack.enter_context(_open(args, path))
                # maps only for Fig. 15 (they are the slow part of an analysis)
                ds = analyse(run, evict_radius=args.evict_radius, workers=args.workers,
                             progress=None, field_times=None if "fig15" in names else [])
            analyses.append(from_first_particles(ds))
            runs.append(run)
        index = write_comparison(analyses, out, names=names, labels=labels,
                                 runs=runs if needing else None, inputs=args.runs,
                                 force=args.force, allow_missing=args.allow_missing)
    print(f"comparison: {index}")
    return 0


def _band(args, out, table) -> int:
    import csv

    from flowpost.analysis.pipeline import analyse, input_kind, load_analysis
    from flowpost.io import open_run
    from flowpost.plots import DPI
    from flowpost.plots.compare import fig_band
    from flowpost.validation.validate import BAND_METRICS, band_table

    analyses = []
    for path in map(pathlib.Path, args.runs):
        if input_kind(path) == "analysis":
            analyses.append(load_analysis(path))
        else:
            with open_run(path) as run:
                analyses.append(analyse(run, workers=args.workers, field_times=[],
                                        progress=None))
    rows = band_table(analyses, labels=[str(p) for p in args.runs])
    fig_band(analyses).savefig(out, dpi=DPI)
    with open(table, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["run", *BAND_METRICS])
        w.writeheader()
        w.writerows(rows)
    mean, sd = rows[-2], rows[-1]
    print(f"{'metric':<24}{'mean':>10}{'sd':>10}  over {len(analyses)} runs")
    for k in BAND_METRICS:
        fm = "-" if mean[k] is None else f"{mean[k]:.4g}"
        fs = "-" if sd[k] is None else f"{sd[k]:.3g}"
        print(f"{k:<24}{fm:>10}{fs:>10}")
    print(f"wrote {out} and {table}")
    return 0


def sweep_results(inputs) -> pathlib.Path | None:
    """The results file of a sweep when the inputs are one: a ``.json`` file, or a sweep's
    folder holding ``results.json``; None otherwise (run files).

    Examples
    --------
    >>> sweep_results(["s/results.json"]), sweep_results(["a.h5", "b.h5"])
    (PosixPath('s/results.json'), None)
    """
    if len(inputs) != 1:
        return None
    path = pathlib.Path(inputs[0])
    if path.is_dir() and (path / "results.json").exists():
        return path / "results.json"
    return path if path.suffix == ".json" else None


def _write_csv(path, rows, keys) -> None:
    import csv
    import math

    def cell(v):
        return "" if isinstance(v, float) and not math.isfinite(v) else v

    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        w.writerows({k: cell(v) for k, v in r.items()} for r in rows)


def _f(v, spec) -> str:
    import math

    return "-" if v is None or not math.isfinite(v) else format(v, spec)


def _results(args, path, out, table) -> int:
    """Fig. 10 (or, with --band, the case effects) of a sweep's rows."""
    from flowpost.plots import DPI, fig_10
    from flowpost.plots.compare import fig_10_band
    from flowpost.sensitivity import case_effects, cell_table, read_rows
    from flowpost.validation.claims_sensitivity import LITTLE_SD

    rows = read_rows(path)
    done = [r for r in rows if r.get("status", "done") == "done"]
    print(f"{path}: {len(rows)} rows, {len(done)} done")
    if args.band:
        effects = case_effects(done)
        fig_10_band(done, limit=LITTLE_SD).savefig(out, dpi=DPI)
        _write_csv(table, effects, ["quantity", "slope_deg", "case", "n", "mean", "sd",
                                    "reference_mean", "effect", "seed_sd", "z", "share"])
        print(f"{'quantity':<20}{'slope':>7}{'case':>8}{'effect':>10}{'seed sd':>10}"
              f"{'z (sd)':>9}{'share':>7}")
        for e in effects:
            print(f"{e['quantity']:<20}{e['slope_deg']:>7.4g}{e['case']:>8}"
                  f"{_f(e['effect'], '.4g'):>10}{_f(e['seed_sd'], '.3g'):>10}"
                  f"{_f(e['z'], '+.1f'):>9}{_f(e['share'], '.2f'):>7}")
    else:
        cells = cell_table(done)
        fig_10(done).savefig(out, dpi=DPI)
        keys = ["case", "slope_deg", "n", *[k for k in cells[0] if k.endswith(("_mean", "_sd"))]] \
            if cells else ["case", "slope_deg", "n"]
        _write_csv(table, cells, keys)
        print(f"{'case':<12}{'slope':>7}{'n':>4}{'R (m)':>16}{'W (m)':>16}{'phi_CM':>14}"
              f"{'phi_ap':>14}")
        for c in cells:
            pm = [f"{_f(c[q + '_mean'], fmt)} +- {_f(c[q + '_sd'], fmt)}"
                  for q, fmt in (("runout", ".3f"), ("width", ".3f"),
                                 ("travel_angle_deg", ".1f"), ("fahrboeschung_deg", ".1f"))]
            print(f"{c['case']:<12}{c['slope_deg']:>7.4g}{c['n']:>4}{pm[0]:>16}{pm[1]:>16}"
                  f"{pm[2]:>14}{pm[3]:>14}")
    print(f"wrote {out} and {table}")
    return 0


def _cmd_compare(args) -> int:
    from flowpost.plots import DPI, fig_10
    from flowpost.run_metrics import compare_table

    if args.figures is not None:
        return _figures(args)
    given = [f"--{k.replace('_', '-')}" for k in _READ_OPTIONS if getattr(args, k, None) is not None]
    given += ["--labels"] * (args.labels is not None) + ["--allow-missing"] * args.allow_missing
    if given:
        raise ValueError(f"{', '.join(given)} apply only with --figures; expected them with "
                         "--figures FIG,... -o DIR")

    out = pathlib.Path(args.output or ("band.png" if args.band else "fig10.png"))
    table = out.with_suffix(".csv")
    for path in (out, table):
        if path.exists() and not args.force:
            raise FileExistsError(f"{path} exists; pass --force to overwrite it")
    results = sweep_results(args.runs)
    if results is not None:
        return _results(args, results, out, table)
    if args.band:
        return _band(args, out, table)
    rows = compare_table(args.runs, radius=args.evict_radius)
    fig_10(rows).savefig(out, dpi=DPI)
    keys = ["case", "base", "seed", "slope_angle_deg", "runout", "length", "width", "height",
            "x_cm", "travel_angle_deg", "fahrboeschung_deg", "n_deposit", "path"]
    _write_csv(table, rows, keys)
    print(f"{'case':<12}{'slope':>7}{'R (m)':>9}{'W (m)':>9}{'phi_CM':>9}{'phi_ap':>9}")
    for r in rows:
        print(f"{str(r['case']):<12}{r['slope_angle_deg']:>7.4g}{r['runout']:>9.3f}"
              f"{r['width']:>9.3f}{r['travel_angle_deg']:>9.2f}{r['fahrboeschung_deg']:>9.2f}")
    print(f"wrote {out} and {table}")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("compare", help="compare several runs (Fig. 10, seed bands, Figs. 11-16)",
                       description="Deposit runout, width, travel angle and fahrboeschung of "
                                   "several runs, grouped by case (from each run's scenario, or "
                                   "the sweep.json beside a sweep's runs) and slope angle, or "
                                   "of a sweep's results.json: the mean +- sd over each case's "
                                   "seeds; writes the figure and a CSV beside it. "
                                   "With --band: the spread of several runs of one case (e.g. "
                                   "the seeds of a sweep). With --figures: the comparison "
                                   "figures of Sect. 6 (fig11 .. fig16) of runs or analyses "
                                   "into a folder with an index.html; a figure that cannot be "
                                   "drawn is named with its reason on stderr and in the page, "
                                   "and the exit status is then 1 unless --allow-missing.")
    p.add_argument("runs", nargs="+", metavar="RUN_OR_ANALYSIS",
                   help="runs, each a file, the folder of a series or a quoted glob pattern "
                        "of its files (with --band and --figures also analyses from flowpost "
                        "analyse; a run file is analysed with the defaults), or one sweep's "
                        "results (DIR/results.json from flowpost sweep, or DIR)")
    p.add_argument("-o", "--output", metavar="OUT", default=None,
                   help="the figure (default fig10.png, band.png with --band; the table goes "
                        "to OUT with .csv); with --figures the folder (default compare)")
    p.add_argument("--band", action="store_true",
                   help="seed bands instead of Fig. 10: mean +- sd across the runs of V/V0(t), "
                        "the tail and front and the dissipation shares, and each headline "
                        "number's mean and sd (runs are analysed with the defaults); of a "
                        "sweep's results: how far each case moves R, W, phi_CM and phi_ap from "
                        "case 0, in units of the pooled seed sd of each slope")
    p.add_argument("--figures", metavar="FIG,...", default=None,
                   help="Sect. 6's comparison figures instead of Fig. 10: 'all' or some of "
                        "fig11 (substrate relief and side views of the first run), fig12 "
                        "(deposit envelopes), fig13 (layering of release and deposit), fig14 "
                        "(solid fraction over time), fig15 (symmetry-plane maps), fig16 "
                        "(energies and dissipation); fig11 and fig13 read the run files that "
                        "analyses record")
    p.add_argument("--labels", metavar="NAME,...", default=None,
                   help="labels of the inputs in the figures, one per input, comma-separated "
                        "(--figures; default each run's scenario name, else its file name)")
    p.add_argument("--allow-missing", action="store_true",
                   help="exit with status 0 even when figures could not be drawn (--figures)")
    p.add_argument("--workers", type=int, default=None,
                   help="processes of the analysis of each run (--band, --figures)")
    p.add_argument("--evict-radius", type=float, default=0.03,
                   help="link distance of the deposit's main mass, m (0.03)")
    p.add_argument("--force", action="store_true",
                   help="overwrite OUT if it exists; with --figures write into a folder that "
                        "is not empty")
    add_input_options(p)
    p.set_defaults(handler=_cmd_compare)
