"""The paper's Sect. 6 claims (the influence of the brick-substrate interface: the reference run
and cases A and B), each a rule on the three runs' measures
(:func:`flowpost.validation.records.record_measures`): :data:`CHECKS`, by claim id. The words
"similar", "the same", "greater", "slightly", "much", "a large part" and "most" are the
thresholds below, fixed in docs/validation.md before the runs were made.
:func:`flowpost.validation.claims.check_claims` runs them with the paper's words from
``paper_claims.toml``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["CHECKS", "SIMILAR", "SAME_DENSITY", "MARGIN", "MUCH", "LARGE_PART", "MOST",
           "SURVIVES"]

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


CHECKS: dict = {}
"""Sect. 6's rules by claim id (``paper_claims.toml``): each takes the measures of the reference,
A and B and returns what :func:`flowpost.validation.claims.check_claims` tabulates."""


def _claim(fn):
    CHECKS[fn.__name__.lstrip("_")] = fn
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
