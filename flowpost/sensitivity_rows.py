"""A sweep's rows (``DIR/results.json``, one per run, :func:`flowpost.sensitivity.run_row` computing
each): reading them (:func:`read_rows`), what a row says of its slope, case and scale
(:func:`slope_of`, :func:`case_number`, :func:`scale_of`, :func:`by_scale`) and of its run in the
sweep (:func:`identity_from_sweep`); and the quantities and parameters of the study (Sect. 5,
Table 2, Fig. 10) the rows are read for.
"""

from __future__ import annotations

import json
import math
import pathlib
import re

__all__ = ["finite", "read_rows", "slope_of", "case_number", "scale_of", "scale_words",
           "by_scale", "identity_from_sweep", "FIG10_QUANTITIES", "DIMENSIONS", "ANGLES",
           "PARAMETERS", "SHARE_KEYS", "SLOPES"]

FIG10_QUANTITIES = ("runout", "width", "travel_angle_deg", "fahrboeschung_deg")
"""The four panels of Fig. 10: R, W (m), phi_CM, phi_ap (degrees)."""
DIMENSIONS = ("runout", "width")
"""The deposit's dimensions of Fig. 10: R and W, m."""
ANGLES = ("travel_angle_deg", "fahrboeschung_deg")
"""The two propagation angles of Fig. 10, degrees."""
PARAMETERS = {"en2_BB": (1, 2), "mu_BB": (3, 4), "en2_BS": (5, 6), "mu_BS": (7, 8)}
"""Table 2: the parameter each pair of cases changes (case 0: the reference)."""
SHARE_KEYS = ("share_bs_tangential", "share_bs_normal", "share_bb_tangential",
              "share_bb_normal")
"""The four dissipation shares of a row (Fig. 9a), fractions of all dissipated."""
SLOPES = (37.5, 45.0, 65.0)
"""The study's slope angles, degrees (Sect. 5)."""


def finite(v) -> float:
    """``v`` as a float; NaN for what is not a finite number (None, other text, inf).

    Examples
    --------
    >>> finite("1.5"), finite(None), finite(float("inf"))
    (1.5, nan, nan)
    """
    try:
        v = float(v)
    except (TypeError, ValueError):
        return math.nan
    return v if math.isfinite(v) else math.nan


def read_rows(path) -> list[dict]:
    """The rows of a sweep's results file (``DIR/results.json``, or a copy such as
    ``examples/results/sensitivity.json``): a JSON object with ``rows``, or a list of rows.

    Raises
    ------
    FileNotFoundError, ValueError
        The file is missing, is not JSON, or holds no rows with a case and a slope.
    """
    path = pathlib.Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such results file")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path} is not JSON: {exc}") from None
    rows = data.get("rows") if isinstance(data, dict) else data
    if not isinstance(rows, list) or not rows or not all(isinstance(r, dict) for r in rows):
        raise ValueError(f"{path} holds no rows; expected a sweep's results (a JSON object "
                         "with a list 'rows', one per run, as flowpost sweep writes)")
    for k, r in enumerate(rows):
        if "case" not in r or math.isnan(slope_of(r)):
            raise ValueError(f"{path}: row {k} ({r.get('name', 'unnamed')}) has no "
                             f"{'case' if 'case' not in r else 'slope_deg'}; expected each row "
                             "to name its case and slope angle")
    return rows


def slope_of(row: dict) -> float:
    """A row's slope angle, degrees: ``slope_deg`` (a sweep's rows) or ``slope_angle_deg``
    (:func:`flowpost.run_metrics.compare_table`'s); NaN when neither.

    Examples
    --------
    >>> slope_of({"slope_deg": 45}), slope_of({"slope_angle_deg": 37.5}), slope_of({})
    (45.0, 37.5, nan)
    """
    for key in ("slope_deg", "slope_angle_deg"):
        if row.get(key) is not None:
            return finite(row[key])
    return math.nan


def case_number(case) -> int | None:
    """The number a case's name ends with (``case7`` -> 7, ``"3"`` -> 3); None when none.

    Examples
    --------
    >>> case_number("case7"), case_number(0), case_number("ref")
    (7, 0, None)
    """
    m = re.search(r"(\d+)$", str(case))
    return int(m.group(1)) if m else None


def scale_of(row: dict) -> tuple:
    """A row's scale: ``(n_particles, dt)``, the bricks of the run and its time step (s); None
    for what the row does not record (rows made before ``dt`` was recorded).

    Examples
    --------
    >>> scale_of({"n_particles": 6300, "dt": 5e-6}), scale_of({"n_particles": 600})
    ((6300, 5e-06), (600, None))
    """
    n = row.get("n_particles")
    dt = finite(row.get("dt"))
    return (int(n) if n is not None else None, None if math.isnan(dt) else dt)


def scale_words(scale: tuple) -> str:
    """A scale of :func:`scale_of` in words.

    Examples
    --------
    >>> scale_words((6300, 5e-6)), scale_words((600, None))
    ('6300 bricks, dt = 5e-06 s', '600 bricks, dt not recorded')
    """
    n, dt = scale
    bricks = f"{n} bricks" if n is not None else "bricks not recorded"
    return f"{bricks}, " + (f"dt = {dt:g} s" if dt is not None else "dt not recorded")


def by_scale(rows) -> dict:
    """The rows grouped by :func:`scale_of`, largest scale first (never pooled: a reduced and a
    full-size run of one cell are two studies)."""
    out: dict = {}
    for r in rows:
        out.setdefault(scale_of(r), []).append(r)
    return dict(sorted(out.items(), key=lambda kv: (-(kv[0][0] or 0), kv[0][1] or 0.0)))


def identity_from_sweep(path) -> dict:
    """A sweep run file's ``case``, ``base``, ``seed`` and ``name``, from the ``sweep.json``
    beside it (``flowpost sweep``'s index); ``{}`` when there is none or it does not list the
    file.

    Examples
    --------
    >>> identity_from_sweep("/nonexistent/run.h5")
    {}
    """
    path = pathlib.Path(path)
    index = path.parent / "sweep.json"
    try:
        runs = json.loads(index.read_text()).get("runs", {})
    except (OSError, json.JSONDecodeError, AttributeError):
        return {}
    for rec in runs.values() if isinstance(runs, dict) else ():
        if isinstance(rec, dict) and rec.get("output") == path.name:
            return {k: rec.get(k) for k in ("name", "case", "base", "seed")}
    return {}
