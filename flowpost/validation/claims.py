"""The paper's claims about several runs, each measured and given a verdict: ``flowpost validate
--section 6 REF A B`` (Mollon et al. 2012, Sect. 6) and ``flowpost validate --section 5
RESULTS.json`` (Sect. 5, the sensitivity study: one file of a sweep's rows).

The claims, in the paper's words with their paragraphs, are package data
(``flowpost/validation/paper_claims.toml``); each has a function here, registered under its id, that reads
the runs' *records* and returns the values it compares and a verdict:

- ``pass`` / ``FAIL``: the rule holds / does not;
- ``n/a``: a value the rule needs is not known (a record written before the value was kept).

A *record* is what a comparison needs of one run: the headline numbers of
:func:`flowpost.run_metrics.report_metrics`, a few more scalars and the per-frame series of
:data:`SERIES` (:func:`comparison_record`). It is made from an analysis, or read back from a
results file (``examples/results/case-A.json``) that holds one, so that a table can be rebuilt
without the run files. The words "similar", "the same", "greater", "slightly", "much", "a large
part" and "most" are the thresholds below, fixed in docs/validation.md before the runs were made.

Sect. 5's claims read a sweep's rows instead; their rules and thresholds (``LITTLE_SD`` and the
others) are in :mod:`flowpost.validation.claims_sensitivity`.
"""

from __future__ import annotations

import functools
import importlib.resources
import json
import math
import pathlib
import tomllib
from typing import NamedTuple

import numpy as np

from flowpost.slope_flow import FLOW_WINDOW
from flowpost.validation.claims_sensitivity import CHECKS as CHECKS_5

__all__ = ["ClaimRow", "comparison_record", "read_record", "record_measures", "check_claims",
           "format_claims", "section_claims", "SECTIONS", "SERIES", "FLOW_WINDOW", "SIMILAR",
           "SAME_DENSITY", "MARGIN", "MUCH", "LARGE_PART", "MOST", "SURVIVES", "reading_tables"]

SIMILAR = 0.15
"""Two values are similar (almost identical) when they differ by at most this fraction of
their mean (of the larger, for curves)."""
SAME_DENSITY = 0.05
"""Solid fractions are the same when the largest and smallest are within this fraction of
their mean."""
MARGIN = 0.05
"""A value is greater (smaller, lower) than another when it differs by more than this fraction
of it in that direction: three standard deviations of the seed scatter of V/V0 at reduced scale
(docs/validation.md)."""
MUCH = 0.20
"""*Much* greater: by more than this fraction; *slightly* greater: by at most it."""
LARGE_PART = 0.20
"""A large part of the mass: at least this fraction of the particles."""
MOST = 0.5
"""Most of the energy: more than this fraction of all dissipated."""
SURVIVES = 0.5
"""The initial layering survives when its rank correlation is at least this."""


SERIES = ("volume_ratio", "solid_fraction", "kinetic", "dissipated", "share_bs_so_far",
          "share_bb_so_far", "angular_speed_mean", "angular_speed_slope", "velocity_gradient",
          "n_flowing_slope")
"""Per-frame series a record keeps (units: docs/analysis.md; shares so far: the mechanism's
dissipation / all dissipation up to the frame)."""


class ClaimRow(NamedTuple):
    """One claim and its verdict.

    Attributes
    ----------
    id, paragraph, figure, words, measure, rule : str
        From ``paper_claims.toml``.
    values : tuple of str
        Each run's value, formatted (``-``: not known, ``.``: not used by the claim).
    comparison : str
        The numbers the rule compares.
    verdict : str
        ``pass``, ``FAIL`` or ``n/a``.
    note : str
        Why a verdict is ``n/a`` ("" otherwise).
    """

    id: str
    paragraph: str
    figure: str
    words: str
    measure: str
    rule: str
    values: tuple
    comparison: str
    verdict: str
    note: str

    def as_dict(self) -> dict:
        return self._asdict() | {"values": list(self.values)}


@functools.cache
def _data() -> dict:
    text = (importlib.resources.files("flowpost.validation") / "paper_claims.toml").read_text()
    return tomllib.loads(text)


def section_claims(section: str) -> dict:
    """The section's entry of ``paper_claims.toml``: ``title``, ``runs``, ``run_words`` and
    ``claims`` (a list of dicts).

    Examples
    --------
    >>> s = section_claims("6")
    >>> s["runs"], s["claims"][0]["paragraph"]
    (['reference', 'A', 'B'], '[37]')
    """
    sections = _data()["sections"]
    if str(section) not in sections:
        raise ValueError(f"section is {section!r}; the paper's claims are kept for sections "
                         f"{sorted(sections)}")
    return sections[str(section)]


# -- records -------------------------------------------------------------------------------------


def _listed(values) -> list:
    return [None if not math.isfinite(float(v)) else round(float(v), 7) for v in values]


def comparison_record(ds) -> dict:
    """What the comparisons need of one analysis, as plain JSON-ready values.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`flowpost.analyse`.

    Returns
    -------
    dict
        The report's metrics (keys of ``metrics.json``); ``share_left_on_slope`` (kept particles
        upslope of the break at the last frame, from the x-density); ``solid_fraction_final``;
        ``layering_correlation`` when the analysis has it; and ``series``: ``time`` (s) and each
        name of :data:`SERIES` the analysis allows, one value per frame (None: NaN).

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> t = np.array([0.0, 0.5, 1.0])
    >>> ds = xr.Dataset({"volume": ("time", [1.0, 2.0, 1.5]),
    ...                  "volume_ratio": ("time", [1.0, 2.0, 1.5]),
    ...                  "solid_fraction": ("time", [0.5, 0.25, 1 / 3]),
    ...                  "n_evicted": ("time", [0, 0, 0])}, coords={"time": t})
    >>> r = comparison_record(ds)
    >>> r["volume_ratio_max"], r["series"]["solid_fraction"], round(r["solid_fraction_final"], 4)
    (2.0, [0.5, 0.25, 0.3333333], 0.3333)
    """
    from flowpost.run_metrics import report_metrics

    out = {name: value for name, value, _unit, _text in report_metrics(ds)}
    xt = float(ds.attrs.get("transition_x", 0.0))
    if "x_density" in ds:
        last = np.asarray(ds.x_density.values[-1], dtype=np.float64)
        total = float(np.nansum(last))
        upslope = float(np.nansum(last[ds.x.values < xt]))
        out["share_left_on_slope"] = upslope / total if total > 0 else None
    if "solid_fraction" in ds:
        phi = float(ds.solid_fraction.values[-1])
        out["solid_fraction_final"] = phi if math.isfinite(phi) else None
    if "layering_correlation" in ds:
        rho = float(ds.layering_correlation)
        out["layering_correlation"] = rho if math.isfinite(rho) else None
    series = {"time": _listed(ds.time.values)}
    for name in ("volume_ratio", "solid_fraction", "kinetic", "dissipated",
                 "angular_speed_mean", "angular_speed_slope", "velocity_gradient",
                 "n_flowing_slope"):
        if name in ds:
            series[name] = _listed(ds[name].values)
    if "dissipated" in ds:
        done = np.asarray(ds.dissipated.values, dtype=np.float64)
        for share, names in (("share_bs_so_far", ("bs_tangential", "bs_normal")),
                             ("share_bb_so_far", ("bb_tangential", "bb_normal"))):
            if all(f"dissipated_{n}" in ds for n in names):
                part = sum(np.asarray(ds[f"dissipated_{n}"].values, dtype=np.float64)
                           for n in names)
                with np.errstate(divide="ignore", invalid="ignore"):
                    series[share] = _listed(np.where(done > 0, part / done, np.nan))
    out["series"] = series
    return out


def read_record(path) -> dict:
    """The record of a results file (``.json``: :func:`comparison_record`'s keys, possibly
    without ``series``) or of an analysis file (``flowpost analyse``'s ``.nc``/``.h5``).

    Raises
    ------
    FileNotFoundError, ValueError
        The file is missing, or is neither.
    """
    path = pathlib.Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such results or analysis file")
    if path.suffix == ".json":
        try:
            record = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path} is not JSON: {exc}") from None
        if not isinstance(record, dict) or "runout" not in record:
            raise ValueError(f"{path} holds no run's headline numbers (no key 'runout'); "
                             "expected a results file such as examples/results/case-A.json")
        return record
    from flowpost.analysis.pipeline import load_analysis

    return comparison_record(load_analysis(path))


def _window_mean(series: dict, name: str, window=FLOW_WINDOW, weights=None):
    """Mean of a series over the frames in ``window`` where it is finite; with ``weights`` (the
    name of another series) each frame weighs as much as that series' value (None if it is
    missing)."""
    t, v = series.get("time"), series.get(name)
    if t is None or v is None:
        return None
    t = np.asarray(t, dtype=np.float64)
    v = np.array([np.nan if x is None else x for x in v], dtype=np.float64)
    w = np.ones_like(v)
    if weights is not None:
        if series.get(weights) is None:
            return None
        w = np.array([np.nan if x is None else x for x in series[weights]], dtype=np.float64)
    inside = ((t >= window[0] - 1e-9) & (t <= window[1] + 1e-9) & np.isfinite(v)
              & np.isfinite(w) & (w > 0))
    return float((w[inside] * v[inside]).sum() / w[inside].sum()) if inside.any() else None


def record_measures(record: dict) -> dict:
    """The numbers the claims compare, from a record (None: unknown).

    Scalars: ``runout``, ``length``, ``width``, ``height`` (m), ``volume_ratio_max``,
    ``solid_fraction_final``, ``share_left_on_slope``, ``share_bs_tangential``, ``share_bb``
    (friction and normal damping), ``layering_correlation``; means over :data:`FLOW_WINDOW`:
    ``solid_fraction_flow``, ``angular_speed_slope_flow`` (rad/s) and, each frame weighted by
    its flowing bricks (``n_flowing_slope``), ``velocity_gradient_flow`` (1/s); curves:
    ``kinetic`` and ``dissipated`` as ``(time, values)``.

    Examples
    --------
    >>> m = record_measures({"runout": 0.8, "share_bb_tangential": 0.5, "share_bb_normal": 0.2,
    ...                      "series": {"time": [0.3, 0.5, 1.0], "solid_fraction": [1, .4, .2]}})
    >>> m["runout"], round(m["share_bb"], 6), round(m["solid_fraction_flow"], 6), m["height"]
    (0.8, 0.7, 0.3, None)
    """
    def scalar(key):
        v = record.get(key)
        return float(v) if isinstance(v, int | float) and math.isfinite(v) else None

    series = record.get("series") or {}
    out = {k: scalar(k) for k in ("runout", "length", "width", "height", "volume_ratio_max",
                                  "solid_fraction_final", "share_left_on_slope",
                                  "share_bs_tangential", "layering_correlation")}
    bb = [scalar("share_bb_tangential"), scalar("share_bb_normal")]
    out["share_bb"] = None if None in bb else bb[0] + bb[1]
    if out["solid_fraction_final"] is None and series.get("solid_fraction"):
        last = series["solid_fraction"][-1]
        out["solid_fraction_final"] = None if last is None else float(last)
    for name in ("solid_fraction", "angular_speed_slope"):
        out[f"{name}_flow"] = _window_mean(series, name)
    # weighted by the frame's flowing bricks: a frame with a few dozen still moving reads a
    # gradient of tens of 1/s (case A at 1.2 s: 36 bricks, 38.7 /s) and would move a plain mean
    out["velocity_gradient_flow"] = _window_mean(series, "velocity_gradient",
                                                 weights="n_flowing_slope")
    for name in ("kinetic", "dissipated"):
        if series.get(name) and series.get("time"):
            out[name] = (np.asarray(series["time"], dtype=np.float64),
                         np.array([np.nan if x is None else x for x in series[name]],
                                  dtype=np.float64))
        else:
            out[name] = None
    return out


# -- the claims of Sect. 6 ------------------------------------------------------------------------


def _f(v, digits=3) -> str:
    return "-" if v is None else f"{v:.{digits}g}"


def _rel(a, b):
    """(a - b) / |b|."""
    return (a - b) / abs(b)


def _missing(runs, names, key) -> str:
    gone = [name for name, m in zip(names, runs, strict=True) if m is None or m.get(key) is None]
    return f"{key} not known for {', '.join(gone)}" if gone else ""


def _each(runs, key, digits=3):
    return tuple("." if m is None else _f(m.get(key), digits) for m in runs)


_CHECKS = {}


def _claim(fn):
    _CHECKS[fn.__name__.lstrip("_")] = fn
    return fn


@_claim
def _deposits_similar(ref, a, b):
    keys = ("runout", "length", "width", "height")
    values = (".",) + tuple(" ".join(f"{k[0].upper()} {_f(m[k])}" for k in keys) for m in (a, b))
    missing = [k for k in keys if a[k] is None or b[k] is None]
    if missing:
        return values, "", "n/a", f"{', '.join(missing)} not known for A or B"
    diffs = {k: abs(a[k] - b[k]) / ((a[k] + b[k]) / 2) for k in keys}
    worst = max(diffs, key=diffs.get)
    text = ", ".join(f"{k[0].upper()} {100 * d:.0f} %" for k, d in diffs.items())
    return (values, f"|A - B| / mean: {text} (limit {100 * SIMILAR:g} %)",
            "pass" if diffs[worst] <= SIMILAR else "FAIL", "")


def _both_below_or_above(ref, a, b, key, sign):
    runs = (ref, a, b)
    values = _each(runs, key)
    note = _missing(runs, ("reference", "A", "B"), key)
    if note:
        return values, "", "n/a", note
    rel = [_rel(m[key], ref[key]) for m in (a, b)]
    ok = all(sign * r > MARGIN for r in rel)
    text = f"A {100 * rel[0]:+.0f} %, B {100 * rel[1]:+.0f} % from the reference"
    return values, text, "pass" if ok else "FAIL", ""


@_claim
def _shorter_than_reference(ref, a, b):
    return _both_below_or_above(ref, a, b, "runout", -1)


@_claim
def _thicker_than_reference(ref, a, b):
    return _both_below_or_above(ref, a, b, "height", +1)


@_claim
def _remains_on_slope(ref, a, b):
    key = "share_left_on_slope"
    values = _each((ref, a, b), key)
    note = _missing((a, b), ("A", "B"), key)
    if note:
        return values, "", "n/a", note
    ok = a[key] >= LARGE_PART and b[key] >= LARGE_PART
    text = f"A {100 * a[key]:.0f} %, B {100 * b[key]:.0f} % (at least {100 * LARGE_PART:g} %)"
    if ref[key] is not None:
        ok = ok and all(_rel(m[key], ref[key]) > MARGIN for m in (a, b))
        text += f"; the reference {100 * ref[key]:.0f} %"
        return values, text, "pass" if ok else "FAIL", ""
    return (values, text, "pass" if ok else "FAIL",
            "the reference's share is not known: judged on A and B alone")


@_claim
def _dilation_A_slightly_greater(ref, a, b):
    key = "volume_ratio_max"
    values = (_f(ref[key]), _f(a[key]), ".")
    note = _missing((ref, a), ("reference", "A"), key)
    if note:
        return values, "", "n/a", note
    r = _rel(a[key], ref[key])
    return (values, f"A {100 * r:+.1f} % from the reference (0 to +{100 * MUCH:g} %)",
            "pass" if 0 < r <= MUCH else "FAIL", "")


@_claim
def _dilation_B_much_greater(ref, a, b):
    key = "volume_ratio_max"
    values = _each((ref, a, b), key)
    note = _missing((ref, a, b), ("reference", "A", "B"), key)
    if note:
        return values, "", "n/a", note
    other = max(ref[key], a[key])
    r = _rel(b[key], other)
    return (values, f"B {100 * r:+.1f} % from the larger of the others (more than "
                    f"+{100 * MUCH:g} %)", "pass" if r > MUCH else "FAIL", "")


@_claim
def _solid_fraction_B_lower_in_flow(ref, a, b):
    key = "solid_fraction_flow"
    values = (".", _f(a[key]), _f(b[key]))
    note = _missing((a, b), ("A", "B"), key)
    if note:
        return values, "", "n/a", note
    r = _rel(b[key], a[key])
    return (values, f"B {100 * r:+.1f} % from A (below -{100 * MARGIN:g} %)",
            "pass" if r < -MARGIN else "FAIL", "")


@_claim
def _same_final_density(ref, a, b):
    key = "solid_fraction_final"
    values = _each((ref, a, b), key)
    known = [m[key] for m in (ref, a, b) if m[key] is not None]
    if len(known) < 3:
        note = _missing((ref, a, b), ("reference", "A", "B"), key)
        if len(known) == 2:
            spread = (max(known) - min(known)) / np.mean(known)
            return (values, f"spread of the two known {100 * spread:.1f} %", "n/a", note)
        return values, "", "n/a", note
    spread = (max(known) - min(known)) / float(np.mean(known))
    return (values, f"(largest - smallest) / mean {100 * spread:.1f} % (at most "
                    f"{100 * SAME_DENSITY:g} %)", "pass" if spread <= SAME_DENSITY else "FAIL",
            "")


@_claim
def _B_velocity_gradient(ref, a, b):
    key = "velocity_gradient_flow"
    values = _each((ref, a, b), key)
    note = _missing((a, b), ("A", "B"), key)
    if note:
        return values, "", "n/a", note
    ok = b[key] > 0 and b[key] > a[key] + MUCH * abs(a[key])
    return (values, f"B {_f(b[key])} /s, A {_f(a[key])} /s (B > 0 and B > A + "
                    f"{100 * MUCH:g} % of |A|)", "pass" if ok else "FAIL", "")


@_claim
def _A_regular_as_reference(ref, a, b):
    key = "velocity_gradient_flow"
    values = (_f(ref[key]), _f(a[key]), ".")
    note = _missing((ref, a), ("reference", "A"), key)
    if note:
        return values, "", "n/a", note
    ok = a[key] <= ref[key] + MUCH * abs(ref[key])
    return (values, f"A {_f(a[key])} /s, the reference {_f(ref[key])} /s (A at most the "
                    f"reference + {100 * MUCH:g} % of it)", "pass" if ok else "FAIL", "")


@_claim
def _B_spins_more_on_slope(ref, a, b):
    key = "angular_speed_slope_flow"
    values = _each((ref, a, b), key)
    note = _missing((a, b), ("A", "B"), key)
    if note:
        return values, "", "n/a", note
    r = _rel(b[key], a[key])
    return (values, f"B {100 * r:+.0f} % from A (more than +{100 * MARGIN:g} %)",
            "pass" if r > MARGIN else "FAIL", "")


def _curve_gap(a, b, scale_final: bool) -> float:
    """Largest |a(t) - b(t)| on the union of the frames (each held at its last value after its
    end), over the larger peak (or final value) of the two."""
    (ta, va), (tb, vb) = a, b
    ta, va = ta[np.isfinite(va)], va[np.isfinite(va)]
    tb, vb = tb[np.isfinite(vb)], vb[np.isfinite(vb)]
    t = np.union1d(ta, tb)
    t = t[(t >= max(ta[0], tb[0])) & (t <= max(ta[-1], tb[-1]))]
    ya, yb = np.interp(t, ta, va), np.interp(t, tb, vb)
    scale = max(va[-1], vb[-1]) if scale_final else max(va.max(), vb.max())
    return float(np.abs(ya - yb).max() / scale) if scale > 0 else math.nan


@_claim
def _energy_envelopes_identical(ref, a, b):
    values = (".", "curve", "curve")
    for name in ("kinetic", "dissipated"):
        if a[name] is None or b[name] is None:
            return values, "", "n/a", f"the {name} energy over time is not known for A or B"
    gk = _curve_gap(a["kinetic"], b["kinetic"], scale_final=False)
    gd = _curve_gap(a["dissipated"], b["dissipated"], scale_final=True)
    ok = gk <= SIMILAR and gd <= SIMILAR
    return (values, f"largest gap: kinetic {100 * gk:.0f} % of the peak, dissipation "
                    f"{100 * gd:.0f} % of the final (at most {100 * SIMILAR:g} %)",
            "pass" if ok else "FAIL", "")


@_claim
def _A_dissipates_by_substrate_friction(ref, a, b):
    key = "share_bs_tangential"
    values = (_f(ref[key]), _f(a[key]), ".")
    if a[key] is None:
        return values, "", "n/a", "no dissipation shares for A"
    ok = a[key] > MOST and (ref[key] is None or ref[key] > MOST)
    text = f"A {100 * a[key]:.0f} %"
    if ref[key] is not None:
        text += f", the reference {100 * ref[key]:.0f} %"
    return values, text + f" (more than {100 * MOST:g} %)", "pass" if ok else "FAIL", ""


@_claim
def _B_dissipates_between_bricks(ref, a, b):
    key = "share_bb"
    values = (".", _f(a[key]), _f(b[key]))
    if b[key] is None:
        return values, "", "n/a", "no dissipation shares for B"
    return (values, f"B {100 * b[key]:.0f} % (more than {100 * MOST:g} %)",
            "pass" if b[key] > MOST else "FAIL", "")


@_claim
def _layering_survives(ref, a, b):
    key = "layering_correlation"
    values = (".", _f(a[key]), _f(b[key]))
    note = _missing((a, b), ("A", "B"), key)
    if note:
        return values, "", "n/a", note
    ok = a[key] >= SURVIVES and b[key] >= SURVIVES
    return (values, f"A {a[key]:.2f}, B {b[key]:.2f} (at least {SURVIVES:g})",
            "pass" if ok else "FAIL", "")


# -- the claims of Sect. 5 (one input: a sweep's rows) --------------------------------------------

SECTIONS = {"5": CHECKS_5, "6": _CHECKS}
"""Section -> claim id -> function of the runs' measures (Sect. 5: of a sweep's rows)."""

_MEASURES = {"5": list, "6": record_measures}


def check_claims(records, section: str = "6") -> list[ClaimRow]:
    """Measure each claim of a section on the runs' records and give its verdict.

    Parameters
    ----------
    records : sequence
        One record per run (:func:`comparison_record` or :func:`read_record`), in the order of
        the section's ``runs`` (Sect. 6: the reference, case A, case B); for Sect. 5 one
        item, a sweep's rows (:func:`flowpost.sensitivity.read_rows`).
    section : str

    Returns
    -------
    list of ClaimRow
        In the order of ``paper_claims.toml``.

    Examples
    --------
    >>> ref = {"runout": 0.85, "length": 0.9, "width": 1.5, "height": 0.1}
    >>> a = {"runout": 0.6, "length": 0.8, "width": 1.3, "height": 0.14}
    >>> b = {"runout": 0.62, "length": 0.82, "width": 1.25, "height": 0.15}
    >>> rows = {r.id: r for r in check_claims([ref, a, b])}
    >>> rows["shorter_than_reference"].verdict, rows["deposits_similar"].verdict
    ('pass', 'pass')
    >>> rows["same_final_density"].verdict      # no solid fractions in these records
    'n/a'
    """
    meta = section_claims(section)
    records = list(records)
    if len(records) != len(meta["runs"]):
        raise ValueError(f"section {section} compares {len(meta['runs'])} runs "
                         f"({', '.join(meta['runs'])}); got {len(records)}")
    measures = [_MEASURES[str(section)](r) for r in records]
    checks = SECTIONS[str(section)]
    rows = []
    for claim in meta["claims"]:
        values, comparison, verdict, note = checks[claim["id"]](*measures)
        rows.append(ClaimRow(claim["id"], claim["paragraph"], claim["figure"], claim["words"],
                             claim["measure"], claim["rule"], tuple(values), comparison,
                             verdict, note))
    return rows


def format_claims(rows, labels) -> str:
    """The rows as text: one line per claim (id, paragraph, each run's value, verdict), then the
    comparison and, for ``n/a``, why.

    Examples
    --------
    >>> r = ClaimRow("x", "[38]", "Fig. 14", "words", "V/V0 peak", "rule", ("1.7", "1.8", "."),
    ...              "A +5.9 %", "pass", "")
    >>> print(format_claims([r], ["ref", "A", "B"]).splitlines()[2])
    x                                  [38]          1.7        1.8          .  pass
    """
    head = (f"{'claim':<34} {'para':<6} " + " ".join(f"{str(x)[:10]:>10}" for x in labels)
            + "  verdict")
    lines = [head, "-" * len(head)]
    for r in rows:
        short = all(len(v) <= 10 for v in r.values)
        cells = " ".join(f"{v:>10}" for v in r.values) if short else " ".join(
            f"{'(below)':>10}" for _ in r.values)
        lines.append(f"{r.id:<34} {r.paragraph:<6} {cells}  {r.verdict}")
        if not short:
            for label, v in zip(labels, r.values, strict=True):
                if v != ".":
                    lines.append(f"    {label}: {v}")
        if r.comparison:
            lines.append(f"    {r.comparison}")
        if r.note:
            lines.append(f"    ({r.note})")
    return "\n".join(lines)


def reading_tables(rows, readings=None) -> list[dict]:
    """Sect. 5's claims on a sweep's rows under each reading of R and W, scale by scale.

    Parameters
    ----------
    rows : sequence of dict
        A sweep's rows (:func:`flowpost.sensitivity.read_rows`).
    readings : sequence of str, optional
        Names or letters of :data:`flowpost.sensitivity.READINGS`; default all four.

    Returns
    -------
    list of dict
        One per scale of the done rows (:func:`flowpost.sensitivity.by_scale`: reduced and
        full-size rows are never pooled), largest first: ``scale`` (bricks, dt), ``words``, ``n_rows`` and
        ``readings``, reading name -> the :class:`ClaimRow` list of :func:`check_claims` on
        :func:`flowpost.sensitivity.rows_for_reading`.
    """
    from flowpost import sensitivity as sens

    names = [sens.reading_keys(r)[0] for r in (readings or sens.READINGS)]
    uses_rw = {c["id"] for c in section_claims("5")["claims"]} - {"slope_raises_both_angles"}
    out = []
    # a failed run's row records no scale and counts in no cell: the done rows are grouped
    done = [r for r in rows if r.get("status", "done") == "done"] or list(rows)
    for scale, group in sens.by_scale(done).items():
        tables = {}
        for name in names:
            letter, r_key, w_key = sens.READINGS[name][:3]
            claims = check_claims([sens.rows_for_reading(group, name)], section="5")
            if not any(r.get(r_key) is not None and r.get(w_key) is not None for r in group):
                why = (f"no row holds R and W of reading {letter} ({name}: {r_key}, {w_key}); "
                       "rows made before the readings existed hold reading a only")
                claims = [c._replace(note=why, values=("-",), comparison="")
                          if c.id in uses_rw else c for c in claims]
            tables[name] = claims
        out.append({"scale": scale, "words": sens.scale_words(scale), "n_rows": len(group),
                    "readings": tables})
    return out
