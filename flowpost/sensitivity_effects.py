"""The seed statistics of a sweep's rows (Sect. 5, Fig. 10; definitions in :mod:`flowpost.sensitivity`
and docs/validation.md, "Section 5"): each (case, slope) cell's mean and sample sd
(:func:`cells`, :class:`Cell`), the pooled seed sd a slope's effects are measured against
(:func:`seed_sd`, :func:`scatter`), the case and slope effects in its units
(:func:`case_effects`, :func:`slope_effects`) and the table of cells (:func:`cell_table`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from flowpost.sensitivity_rows import FIG10_QUANTITIES, SHARE_KEYS, case_number, finite, slope_of

__all__ = ["Cell", "cells", "seed_sd", "scatter", "scatter_source", "case_effects",
           "slope_effects", "cell_table", "TABLE_QUANTITIES"]

_SLOPE_TOLERANCE = 0.05


class Cell(NamedTuple):
    """The runs of one case on one slope: mean, sample sd (ddof = 1; NaN with one run), count
    and the values (in the rows' order)."""

    mean: float
    sd: float
    n: int
    values: tuple


def _done(row) -> bool:
    return row.get("status", "done") == "done"


def _same_slope(a: float, b: float) -> bool:
    return abs(a - b) <= _SLOPE_TOLERANCE


def cells(rows, quantity: str) -> dict:
    """Each (case, slope) cell's :class:`Cell` of ``quantity`` over its seeds.

    Rows whose ``status`` is not ``done``, or whose value is missing or not finite, are left
    out; a slope is rounded to 0.01 degree.

    Returns
    -------
    dict
        ``(case, slope_deg) -> Cell``, ``case`` as the rows name it.

    Examples
    --------
    >>> rows = [{"case": "case0", "slope_deg": 45, "runout": v} for v in (1.0, 1.2, 1.4)]
    >>> c = cells(rows, "runout")[("case0", 45.0)]
    >>> round(c.mean, 6), round(c.sd, 6), c.n
    (1.2, 0.2, 3)
    """
    groups: dict = {}
    for r in rows:
        v = finite(r.get(quantity))
        s = slope_of(r)
        if not _done(r) or math.isnan(v) or math.isnan(s):
            continue
        groups.setdefault((str(r["case"]), round(s, 2)), []).append(v)
    out = {}
    for key, values in groups.items():
        a = np.asarray(values, dtype=np.float64)
        sd = float(np.std(a, ddof=1)) if len(a) > 1 else math.nan
        out[key] = Cell(float(a.mean()), sd, len(a), tuple(values))
    return out


def seed_sd(table: dict, slope: float) -> float:
    """The pooled seed sd of the cells of ``table`` (:func:`cells`) on ``slope``: sqrt(sum (n - 1)
    sd^2 / sum (n - 1)) over the cells with at least two runs; NaN when there is none.

    Examples
    --------
    >>> t = {("0", 45.0): Cell(1.0, 0.1, 3, ()), ("1", 45.0): Cell(2.0, 0.3, 3, ())}
    >>> round(seed_sd(t, 45.0), 6)     # sqrt((2 * 0.01 + 2 * 0.09) / 4)
    0.223607
    """
    num = den = 0.0
    for (_, s), c in table.items():
        if _same_slope(s, slope) and c.n > 1:
            num += (c.n - 1) * c.sd ** 2
            den += c.n - 1
    return math.sqrt(num / den) if den > 0 else math.nan


def scatter(table: dict, slope: float) -> tuple[float, bool]:
    """The seed sd the effects on ``slope`` are measured against, and whether it was borrowed.

    :func:`seed_sd` of the slope's own cells when one of them has two runs or more; else
    (``borrowed`` True) the seed sd pooled the same way over the cells of every slope with two
    runs or more: a study of one run a cell (the paper's) with the seeds of one cell (the
    full-size study's case 0 at 45 degrees) measures every slope against that cell's scatter.
    NaN when no cell anywhere has two runs.

    Examples
    --------
    >>> t = {("0", 45.0): Cell(1.0, 0.1, 3, ()), ("0", 65.0): Cell(2.0, math.nan, 1, ())}
    >>> scatter(t, 45.0), scatter(t, 65.0)
    ((0.1, False), (0.1, True))
    """
    own = seed_sd(table, slope)
    if not math.isnan(own):
        return own, False
    num = den = 0.0
    for c in table.values():
        if c.n > 1:
            num += (c.n - 1) * c.sd ** 2
            den += c.n - 1
    return (math.sqrt(num / den) if den > 0 else math.nan), den > 0


def scatter_source(rows, quantities=FIG10_QUANTITIES) -> str:
    """Where the seed scatter of ``rows`` comes from, in words: the cells with two runs or more
    and the slopes that borrow theirs (:func:`scatter`); "" when every slope with a cell has
    its own.

    Examples
    --------
    >>> rows = [{"case": "case0", "slope_deg": 45, "runout": v} for v in (1.0, 1.2, 1.4)]
    >>> rows.append({"case": "case0", "slope_deg": 65, "runout": 2.0})
    >>> scatter_source(rows, ["runout"])
    'seed sd at 65 deg borrowed from case0 at 45 deg (3 runs), pooled'
    """
    seeded, borrowing = set(), set()
    for q in quantities:
        table = cells(rows, q)
        for (case, slope), c in table.items():
            if c.n > 1:
                seeded.add((case, slope, c.n))
        for slope in {s for _, s in table}:
            if scatter(table, slope)[1]:
                borrowing.add(slope)
    if not borrowing or not seeded:
        return ""
    by_cell = {}
    for case, slope, n in seeded:
        by_cell[(case, slope)] = max(n, by_cell.get((case, slope), 0))
    source = ", ".join(f"{c} at {s:g} deg ({n} runs)" for (c, s), n in sorted(
        by_cell.items(), key=lambda kv: (case_number(kv[0][0]) or 0, kv[0][1])))
    return (f"seed sd at {', '.join(f'{s:g}' for s in sorted(borrowing))} deg borrowed from "
            f"{source}, pooled")


def _ratio(effect: float, sd: float) -> float:
    if math.isnan(effect) or math.isnan(sd):
        return math.nan
    if sd > 0:
        return effect / sd
    return 0.0 if effect == 0 else math.copysign(math.inf, effect)


def _by_number(table: dict, slope: float) -> dict:
    """case number -> (case name, Cell) of the cells on ``slope``."""
    out = {}
    for (case, s), c in table.items():
        k = case_number(case)
        if k is not None and _same_slope(s, slope):
            out[k] = (case, c)
    return out


def _largest_case_effect(table: dict, slope: float) -> float:
    here = _by_number(table, slope)
    if 0 not in here:
        return math.nan
    ref = here[0][1].mean
    effects = [abs(c.mean - ref) for k, (_, c) in here.items() if k != 0]
    return max(effects) if effects else math.nan


def case_effects(rows, quantities=FIG10_QUANTITIES) -> list[dict]:
    """How far each case moves each quantity from case 0 on each slope, in seed sds.

    Parameters
    ----------
    rows : sequence of dict
        A sweep's rows (:func:`flowpost.sensitivity.read_rows`).
    quantities : sequence of str

    Returns
    -------
    list of dict
        One per (quantity, slope, case other than 0) with a cell and a case 0 on that slope:
        ``quantity``, ``slope_deg``, ``case``, ``n`` (runs of the cell), ``mean``, ``sd``,
        ``reference_mean`` (case 0's), ``effect`` (mean - reference_mean, in the quantity's
        unit), ``seed_sd`` (:func:`scatter`: the slope's :func:`seed_sd`, or the other
        slopes' pooled when none of its cells has two runs), ``z`` (effect / seed_sd; +-inf
        when the seed sd is 0, NaN when unknown) and ``share`` (|effect| over the largest
        |effect| of the slope).

    Examples
    --------
    >>> rows = [{"case": c, "slope_deg": 45, "runout": v}
    ...         for c, vs in (("case0", (1.0, 1.2)), ("case7", (2.0, 2.2)),
    ...                       ("case1", (1.1, 1.3))) for v in vs]
    >>> [(e["case"], round(e["z"], 3), round(e["share"], 3))
    ...  for e in case_effects(rows, ["runout"])]
    [('case1', 0.707, 0.1), ('case7', 7.071, 1.0)]
    """
    out = []
    for q in quantities:
        table = cells(rows, q)
        for slope in sorted({s for _, s in table}):
            here = _by_number(table, slope)
            if 0 not in here:
                continue
            ref = here[0][1].mean
            sigma, _ = scatter(table, slope)
            largest = _largest_case_effect(table, slope)
            for k in sorted(here):
                if k == 0:
                    continue
                case, c = here[k]
                effect = c.mean - ref
                share = abs(effect) / largest if largest > 0 else 0.0
                out.append({"quantity": q, "slope_deg": slope, "case": case, "n": c.n,
                            "mean": c.mean, "sd": c.sd, "reference_mean": ref,
                            "effect": effect, "seed_sd": sigma, "z": _ratio(effect, sigma),
                            "share": share})
    return out


def slope_effects(rows, quantity: str, low: float, high: float) -> list[dict]:
    """How far going from slope ``low`` to slope ``high`` moves ``quantity``, case by case.

    Returns
    -------
    list of dict
        One per case with a cell on both slopes, in case order: ``case``, ``low_mean``,
        ``high_mean``, ``effect`` (high - low), ``seed_sd`` (sqrt of the mean of the two slopes'
        squared seed sds, each :func:`scatter`'s), ``z`` (effect / seed_sd) and ``share``
        (|effect| over the largest case effect on the quantity at either slope; NaN when there
        is no case 0 there).

    Examples
    --------
    >>> rows = [{"case": "case0", "slope_deg": s, "travel_angle_deg": v}
    ...         for s, vs in ((37.5, (30.0, 31.0)), (65.0, (40.0, 41.0))) for v in vs]
    >>> e = slope_effects(rows, "travel_angle_deg", 37.5, 65.0)[0]
    >>> e["effect"], round(e["z"], 3)
    (10.0, 14.142)
    """
    table = cells(rows, quantity)
    lo, hi = _by_number(table, low), _by_number(table, high)
    sa, sb = scatter(table, low)[0], scatter(table, high)[0]
    sigma = math.sqrt((sa ** 2 + sb ** 2) / 2)
    largest = max((x for x in (_largest_case_effect(table, low),
                               _largest_case_effect(table, high)) if not math.isnan(x)),
                  default=math.nan)
    named = {}
    for case, _slope in table:
        k = case_number(case)
        if k is not None:
            named.setdefault(k, case)
    out = []
    for k in sorted(set(lo) & set(hi)):
        effect = hi[k][1].mean - lo[k][1].mean
        share = (abs(effect) / largest if largest > 0 else
                 (0.0 if largest == 0 else math.nan))
        out.append({"case": named[k], "low_mean": lo[k][1].mean, "high_mean": hi[k][1].mean,
                    "effect": effect, "seed_sd": sigma, "z": _ratio(effect, sigma),
                    "share": share})
    return out


TABLE_QUANTITIES = ("runout", "width", "length", "height", "travel_angle_deg",
                    "fahrboeschung_deg", "stop_time", *SHARE_KEYS)
"""The quantities of :func:`cell_table`."""


def cell_table(rows, quantities=TABLE_QUANTITIES) -> list[dict]:
    """One line per (case, slope) cell: ``case``, ``slope_deg``, ``n`` (done runs) and each
    quantity's ``<q>_mean`` and ``<q>_sd`` over the cell's seeds (sd: ddof = 1, NaN with one
    run; both NaN where no run has the value), in case then slope order.

    Examples
    --------
    >>> rows = [{"case": "case0", "slope_deg": 45, "runout": v} for v in (1.0, 1.2)]
    >>> line = cell_table(rows, ["runout"])[0]
    >>> line["case"], line["n"], round(line["runout_mean"], 3), round(line["runout_sd"], 4)
    ('case0', 2, 1.1, 0.1414)
    """
    done = [r for r in rows if _done(r) and not math.isnan(slope_of(r))]
    keys = sorted({(str(r["case"]), round(slope_of(r), 2)) for r in done},
                  key=lambda k: (case_number(k[0]) is None, case_number(k[0]) or 0, k[0], k[1]))
    tables = {q: cells(rows, q) for q in quantities}
    out = []
    for case, slope in keys:
        line = {"case": case, "slope_deg": slope,
                "n": sum(1 for r in done if str(r["case"]) == case
                         and _same_slope(slope_of(r), slope))}
        for q in quantities:
            c = tables[q].get((case, slope))
            line[f"{q}_mean"] = c.mean if c else math.nan
            line[f"{q}_sd"] = c.sd if c else math.nan
        out.append(line)
    return out
