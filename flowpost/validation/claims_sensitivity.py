"""The paper's Sect. 5 claims (the sensitivity study, Table 2 and Fig. 10), each a rule on a
sweep's rows (:func:`flowpost.sensitivity.read_rows`): how far a case, or the slope, moves the
quantities of Fig. 10, in units of the seed scatter and as a share of the largest case effect
(:mod:`flowpost.sensitivity`). Its words "little", "limited", "strong", "considerable" and
"slightly" are the thresholds below, fixed in docs/validation.md ("Section 5") before the
study's numbers existed. :func:`flowpost.validation.claims.check_claims` (``section="5"``) runs them with
the paper's words from ``paper_claims.toml``; Sect. 6's rules, on several runs' records, are in
:mod:`flowpost.validation.claims`.
"""

from __future__ import annotations

import math

from flowpost import sensitivity as sens
from flowpost.sensitivity_rows import finite

__all__ = ["CHECKS", "TABLE_2", "PARTIAL", "partial_verdict", "LITTLE_SD",
           "LITTLE_SHARE", "LIMITED_SHARE", "STRONG_SD", "CONSIDERABLE_SD", "CONSIDERABLE_SHARE",
           "SLIGHT_SHARE"]

# Sect. 5: effects in units of the pooled seed sd (z) and as a share of the largest case effect
LITTLE_SD = 2.0
"""An effect is within the seed scatter when |z| <= this (with 3 seeds a cell, 2.4 standard
errors of a difference of two cell means)."""
LITTLE_SHARE = 0.25
"""*Little* (minor, not great): within the seed scatter, or at most this share of the largest
case effect on the quantity."""
LIMITED_SHARE = 0.5
"""*Limited*: within the seed scatter, or at most this share of the largest case effect."""
STRONG_SD = 3.0
"""*Strong*: |z| at least this, and the largest case effect on the quantity (share 1)."""
CONSIDERABLE_SD = 3.0
"""*Considerable* (a slope effect): z at least this ..."""
CONSIDERABLE_SHARE = 0.5
"""... and at least this share of the largest case effect on the quantity."""
SLIGHT_SHARE = 0.5
"""*Slightly* larger: larger in every case, by at most this share of the largest case effect."""


CHECKS: dict = {}
"""Sect. 5's rules by claim id (``paper_claims.toml``): each takes the study's rows and returns
what :func:`flowpost.validation.claims.check_claims` tabulates."""


def _claim5(fn):
    CHECKS[fn.__name__.lstrip("_")] = fn
    return fn


_SHORT = {"runout": "R", "width": "W", "length": "L", "travel_angle_deg": "phi_CM",
          "fahrboeschung_deg": "phi_ap"}
_NO_SCATTER = "the seed scatter is not known (one run a cell)"


def _sd_units(z) -> str:
    if z is None or math.isnan(z):
        return "-"
    return f"{z:+.1f} sd" if math.isfinite(z) else ("+inf sd" if z > 0 else "-inf sd")


def _absent(rows, numbers, slopes, quantities) -> str:
    """The cells (case number, slope) a claim needs that have no done run with a value of
    every one of ``quantities``; "" when none is missing."""
    have = None
    for q in quantities:
        got = {(sens.case_number(c), round(s, 1)) for c, s in sens.cells(rows, q)}
        have = got if have is None else have & got
    gone = [f"case {k} at {s:g} deg" for s in slopes for k in numbers
            if (k, round(s, 1)) not in have]
    more = f" and {len(gone) - 4} more" if len(gone) > 4 else ""
    return "no run for " + ", ".join(gone[:4]) + more if gone else ""


TABLE_2 = (0, *sorted(k for pair in sens.PARAMETERS.values() for k in pair))
"""The study's cases (Table 2): every one on every slope is a cell the slope claims need."""
PARTIAL = "on the cells present: "
"""How the note of a claim with missing cells begins when the cells present decide it: then
``pass`` or ``FAIL`` (:func:`partial_verdict`)."""


def partial_verdict(row) -> str | None:
    """The verdict of an ``n/a`` claim on the cells present (``pass`` or ``FAIL``), None when
    the claim has a verdict of its own or the cells present decide nothing.

    Examples
    --------
    >>> from types import SimpleNamespace as R
    >>> partial_verdict(R(verdict="n/a", note=PARTIAL + "FAIL; no run for case 1 at 45 deg"))
    'FAIL'
    >>> partial_verdict(R(verdict="pass", note=""))
    """
    note = getattr(row, "note", "") or ""
    if row.verdict != "n/a" or not note.startswith(PARTIAL):
        return None
    return note[len(PARTIAL):].split(";")[0].split(" ")[0]


def _decide(rows, missing, items, judge):
    """A claim on the items its cells give: ``judge(items)`` (:func:`_verdict`'s tuple) when
    every cell is there; ``n/a`` with the verdict of the cells present in the note when some
    are missing (:data:`PARTIAL`); ``n/a`` naming what is missing when no item exists. A seed
    scatter borrowed from other slopes (:func:`flowpost.sensitivity.scatter`) is said."""
    if not items:
        return ("-",), "", "n/a", missing or "no cell of the claim has a run"
    values, text, verdict, note = judge(items)
    borrowed = sens.scatter_source(rows)
    if borrowed and verdict != "n/a":
        note = f"{note}; {borrowed}" if note else borrowed
    if missing and verdict != "n/a":
        note = (f"{PARTIAL}{verdict} ({len(items)} items; shares over the cases present); "
                f"{missing}" + (f"; {note}" if note else ""))
        verdict = "n/a"
    elif missing:
        note = f"{missing}; {note}" if note else missing
    return values, text, verdict, note


def _verdict(items, ok, pick, what, rule) -> tuple:
    """A claim judged item by item: ``items`` (dicts with ``label``, ``z``, ``share``) each
    ``ok(item)``. The value shown is the deciding item's z, ``pick``: ``"largest |z|"``,
    ``"smallest |z|"`` or ``"smallest z"``."""
    bad = [it for it in items if not ok(it)]
    signed, largest = pick == "smallest z", pick.startswith("largest")

    def size(it):
        z = it["z"] if signed else abs(it["z"])
        return z if not math.isnan(z) else (-1.0 if largest else math.inf)

    deciding = (max if largest else min)(items, key=size)
    shown = _sd_units(deciding["z"]) if signed else _sd_units(abs(deciding["z"])).lstrip("+")
    text = (f"{pick} {shown} ({deciding['label']}, share {deciding['share']:.2f}) of "
            f"{len(items)} {what}; {rule}")
    if bad:
        text += "; not so: " + ", ".join(
            f"{it['label']} ({_sd_units(it['z'])}, share {it['share']:.2f})" for it in bad[:3])
        text += f" and {len(bad) - 3} more" if len(bad) > 3 else ""
    note = (_NO_SCATTER + ": judged on the shares alone"
            if any(math.isnan(it["z"]) for it in items) else "")
    return (shown,), text, "FAIL" if bad else "pass", note


def _little(it, share) -> bool:
    return abs(it["z"]) <= LITTLE_SD or it["share"] <= share


def _case_items(rows, numbers, quantities) -> list:
    return [dict(e, label=f"{e['case']} {_SHORT[e['quantity']]} at {e['slope_deg']:g} deg")
            for e in sens.case_effects(rows, quantities)
            if sens.case_number(e["case"]) in numbers]


def _slope_items(rows, quantity, low, high) -> list:
    return [dict(e, label=f"{e['case']} {_SHORT[quantity]} {low:g}->{high:g} deg")
            for e in sens.slope_effects(rows, quantity, low, high)]


def _complete(rows, quantities) -> list:
    """The rows with a finite value of every one of ``quantities``: a claim is decided on the
    same runs for all its quantities, so a cell is there or missing for all of them."""
    return [r for r in rows if all(math.isfinite(finite(r.get(q))) for q in quantities)]


def _case_claim(rows, numbers, quantities, share, word):
    rows = _complete(rows, quantities)
    missing = _absent(rows, (0, *numbers), sens.SLOPES, quantities)
    return _decide(rows, missing, _case_items(rows, numbers, quantities),
                   lambda items: _verdict(items, lambda it: _little(it, share), "largest |z|",
                                          "case effects",
                                          f"{word}: |z| <= {LITTLE_SD:g} or share <= "
                                          f"{share:g}"))


def _needs_z(judge):
    """``judge`` unless an item has no z (no seed scatter at all): then ``n/a``."""
    def run(items):
        if any(math.isnan(it["z"]) for it in items):
            return ("-",), "", "n/a", _NO_SCATTER
        return judge(items)
    return run


@_claim5
def _slope_raises_both_angles(rows):
    rows = _complete(rows, sens.ANGLES)
    missing = _absent(rows, TABLE_2, sens.SLOPES, sens.ANGLES)
    items = []
    for q in sens.ANGLES:
        steps = [{e["case"]: e["effect"] for e in _slope_items(rows, q, a, b)}
                 for a, b in ((37.5, 45.0), (45.0, 65.0))]
        for it in _slope_items(rows, q, 37.5, 65.0):
            if all(it["case"] in step for step in steps):
                items.append(dict(it, rising=all(step[it["case"]] > 0 for step in steps)))
    return _decide(rows, missing, items, _needs_z(lambda items: _verdict(
        items, lambda it: it["rising"] and it["z"] >= CONSIDERABLE_SD
        and it["share"] >= CONSIDERABLE_SHARE, "smallest z", "cases x angles",
        "considerable, larger on steeper slopes: rising from 37.5 to 45 to 65 deg, "
        f"and 37.5 -> 65 deg z >= {CONSIDERABLE_SD:g}, share >= {CONSIDERABLE_SHARE:g}")))


@_claim5
def _slope_little_on_dimensions(rows):
    rows = _complete(rows, sens.DIMENSIONS)
    missing = _absent(rows, TABLE_2, (37.5, 45.0), sens.DIMENSIONS)
    items = [it for q in sens.DIMENSIONS for it in _slope_items(rows, q, 37.5, 45.0)]
    return _decide(rows, missing, items, lambda items: _verdict(
        items, lambda it: _little(it, LITTLE_SHARE), "largest |z|", "cases x R, W",
        f"minor: |z| <= {LITTLE_SD:g} or share <= {LITTLE_SHARE:g}"))


@_claim5
def _steep_slope_slightly_wider_longer(rows):
    rows = _complete(rows, sens.DIMENSIONS)
    missing = _absent(rows, TABLE_2, sens.SLOPES, sens.DIMENSIONS)
    items = []
    for q in sens.DIMENSIONS:
        from_gentle = {e["case"]: e for e in _slope_items(rows, q, 37.5, 65.0)}
        for it in _slope_items(rows, q, 45.0, 65.0):
            if it["case"] in from_gentle:
                # the increase over the nearer of the two gentler slopes
                items.append(min(it, from_gentle[it["case"]], key=lambda e: e["effect"]))
    return _decide(rows, missing, items, lambda items: _verdict(
        items, lambda it: it["effect"] > 0 and it["share"] <= SLIGHT_SHARE, "smallest z",
        "cases x R, W", "slightly larger: the 65 deg mean above both gentler slopes' in every "
        f"case, by at most share {SLIGHT_SHARE:g}"))


@_claim5
def _damping_little_on_dimensions(rows):
    numbers = sens.PARAMETERS["en2_BB"] + sens.PARAMETERS["en2_BS"]
    return _case_claim(rows, numbers, sens.DIMENSIONS, LITTLE_SHARE, "not great (little)")


@_claim5
def _mu_bb_limited(rows):
    return _case_claim(rows, sens.PARAMETERS["mu_BB"], sens.FIG10_QUANTITIES, LIMITED_SHARE,
                       "rather limited")


@_claim5
def _mu_bs_strong(rows):
    numbers = sens.PARAMETERS["mu_BS"]
    rows = _complete(rows, sens.FIG10_QUANTITIES)
    missing = _absent(rows, (0, *numbers), sens.SLOPES, sens.FIG10_QUANTITIES)
    items = []
    for q in sens.FIG10_QUANTITIES:
        for slope in sens.SLOPES:
            # the larger of the two cases' effects on q at this slope
            here = [e for e in _case_items(rows, numbers, [q])
                    if abs(e["slope_deg"] - slope) < 0.05]
            if here:
                items.append(max(here, key=lambda e: abs(e["effect"])))
    return _decide(rows, missing, items, _needs_z(lambda items: _verdict(
        items, lambda it: abs(it["z"]) >= STRONG_SD and it["share"] >= 1 - 1e-9,
        "smallest |z|", "quantities x slopes",
        f"strong: the larger of cases 7, 8 has |z| >= {STRONG_SD:g} and is the largest case "
        "effect (share 1) on R, W, phi_CM and phi_ap at every slope")))

