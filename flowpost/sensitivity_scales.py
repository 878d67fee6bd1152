"""What the full size changes in the sensitivity study (Sect. 5): each full-size cell beside the
reduced seeds of the same cell (:func:`scale_comparison`, :func:`format_scale_comparison`).

The reduced study (600 bricks) fails four of the six claims of [34], and docs/validation.md
explains the failures by its scale: on the steep slope and at low basal friction the 600 bricks
break into groups, so that the deposit's main mass (linked at 0.03 m) is a smaller group near
the foot. A full-size run of the same cell tests that explanation: for each cell both scales
have, the deposit's R, W, phi_CM and phi_ap and the *main-mass share* (the bricks in the main
mass at 0.03 m over all bricks: ``n_deposit / n_particles``), and a verdict on the explanation:

- a run *broke into groups* when its main-mass share is below :data:`BROKEN_BELOW` (0.8: between
  the reduced study's case 0 on the gentler slopes, 0.83-0.93 in its six runs, and at 65
  degrees, 0.61-0.69; set when the first full-size row, case 0 at 65 degrees with 0.93, was
  known, and before any other);
- ``holds``: every reduced seed of the cell broke and no full-size run did;
- ``does not hold``: every reduced seed broke and a full-size run broke too;
- ``n/a``: the reduced seeds did not all break (no break-up to explain), or the cell has no
  reduced row.

R and W are those of reading a (the main mass at 0.03 m): the one reading the reduced rows hold
(they were made before the readings b to d existed); the full-size rows' other readings are in
the verdict tables of ``flowpost validate --section 5``.
"""

from __future__ import annotations

import math
import statistics

from flowpost.sensitivity_rows import case_number, finite, scale_of, slope_of

__all__ = ["BROKEN_BELOW", "COMPARED", "main_share", "scale_comparison",
           "format_scale_comparison"]

BROKEN_BELOW = 0.8
"""Main-mass share (bricks in the main mass at 0.03 m over all) below which a run's deposit
broke into groups."""

COMPARED = (("runout", "R", "m"), ("width", "W", "m"), ("travel_angle_deg", "phi_CM", "deg"),
            ("fahrboeschung_deg", "phi_ap", "deg"), ("main_share", "main mass", "share"))
"""The quantities set side by side: row key, symbol, unit."""


def main_share(row: dict) -> float:
    """The bricks in the deposit's main mass (0.03 m) over all the run's bricks; NaN when the
    row lacks either.

    Examples
    --------
    >>> main_share({"n_deposit": 480, "n_particles": 600})
    0.8
    >>> import math; math.isnan(main_share({"n_deposit": 480}))
    True
    """
    n, total = finite(row.get("n_deposit")), finite(row.get("n_particles"))
    return n / total if total > 0 else math.nan


def _value(row: dict, key: str) -> float:
    return main_share(row) if key == "main_share" else finite(row.get(key))


def _cells(rows) -> dict:
    out: dict = {}
    for r in rows:
        if r.get("status", "done") != "done":
            continue
        c, s = case_number(r.get("case")), slope_of(r)
        if c is None or math.isnan(s):
            continue
        out.setdefault((c, round(s, 2)), []).append(r)
    return out


def _explanation(full: list, reduced: list) -> str:
    if not reduced:
        return "n/a"
    red = [main_share(r) for r in reduced]
    if not all(v < BROKEN_BELOW for v in red):
        return "n/a"
    return "does not hold" if any(main_share(r) < BROKEN_BELOW for r in full) else "holds"


def scale_comparison(full_rows, reduced_rows) -> list[dict]:
    """Each full-size cell beside the reduced rows of the same (case, slope).

    Parameters
    ----------
    full_rows, reduced_rows : list of dict
        A sweep's rows at full size and at reduced scale (``flowpost.sensitivity.read_rows``);
        rows not ``done`` are left out.

    Returns
    -------
    list of dict
        One per full-size cell, by slope then case: ``case`` (its number), ``slope_deg``,
        ``full`` and ``reduced`` (the scales, :func:`flowpost.sensitivity.scale_of`), ``n_full``,
        ``n_reduced`` (runs), ``values``: key -> ``{"full": [...], "reduced": [...]}`` for each
        of :data:`COMPARED`, and ``explanation`` (``holds``, ``does not hold``, ``n/a``).

    Raises
    ------
    ValueError
        The two sets of rows share a scale (a study set beside itself).
    """
    full, reduced = _cells(full_rows), _cells(reduced_rows)
    scales_full = {scale_of(r)[0] for rows in full.values() for r in rows}
    scales_red = {scale_of(r)[0] for rows in reduced.values() for r in rows}
    if scales_full & scales_red:
        raise ValueError(f"the full-size rows ({sorted(map(str, scales_full))} bricks) and the "
                         f"reduced rows ({sorted(map(str, scales_red))} bricks) share a scale; "
                         "expected two studies of different sizes")
    out = []
    for (case, slope), rows in sorted(full.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        red = reduced.get((case, slope), [])
        out.append({
            "case": case, "slope_deg": slope,
            "full": scale_of(rows[0]), "reduced": scale_of(red[0]) if red else None,
            "n_full": len(rows), "n_reduced": len(red),
            "values": {key: {"full": [_value(r, key) for r in rows],
                             "reduced": [_value(r, key) for r in red]}
                       for key, _, _ in COMPARED},
            "explanation": _explanation(rows, red),
        })
    return out


def _numbers(values: list, unit: str) -> str:
    digits = 1 if unit == "deg" else (2 if unit == "share" else 3)
    vals = [v for v in values if not math.isnan(v)]
    if not vals:
        return "-"
    text = ", ".join(f"{v:.{digits}f}" for v in vals)
    return text if len(vals) == 1 else f"{statistics.fmean(vals):.{digits}f} ({text})"


def format_scale_comparison(items: list[dict]) -> str:
    """:func:`scale_comparison`'s cells as text: a block per cell, the full-size value(s) beside
    the reduced seeds' mean and values, then the verdict on the reduced-scale explanation."""
    if not items:
        return "no full-size cell"
    lines = []
    for it in items:
        red = (f"{it['n_reduced']} reduced run(s), {it['reduced'][0]} bricks" if it["n_reduced"]
               else "no reduced run")
        lines.append(f"case {it['case']} at {it['slope_deg']:g} deg: {it['n_full']} full-size "
                     f"run(s), {it['full'][0]} bricks; {red}")
        for key, sym, unit in COMPARED:
            v = it["values"][key]
            lines.append(f"  {sym + ' (' + unit + ')':<18} full {_numbers(v['full'], unit):<24}"
                         f" reduced {_numbers(v['reduced'], unit)}")
        lines.append(f"  broke into groups (main-mass share below {BROKEN_BELOW:g}) at reduced "
                     f"scale and not at full size: {it['explanation']}")
    return "\n".join(lines)
