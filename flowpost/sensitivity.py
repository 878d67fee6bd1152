"""The sensitivity study of Sect. 5 (Table 2, Fig. 10) as a table of runs: one metrics row per
run, the seed scatter of each (case, slope) cell, and how far each case moves each quantity in
units of that scatter.

A *row* is one run of a sweep (``DIR/results.json``, written by ``flowpost sweep`` as each run
finishes, :func:`run_row` computing its metrics): ``case``, ``base``, ``slope_deg``, ``seed``,
``status`` and the run's deposit metrics (Fig. 3: ``runout``, ``width``, ``length``,
``height``, m; ``travel_angle_deg``, ``fahrboeschung_deg``), dissipation shares and stop time.

Definitions (docs/validation.md, "Section 5"), for a quantity Q of Fig. 10 at a slope s:

- a *cell* is the runs of one case on one slope (its seeds): mean m(c, s) and sample standard
  deviation (ddof = 1);
- the *seed sd* sigma(s) pools the cells of the slope: sqrt(sum (n_i - 1) sd_i^2 / sum (n_i - 1))
  over the cells with two seeds or more; where the slope has none, the same pool over the
  cells of every slope (a study of one run a cell beside the seeds of one cell, the full-size
  study's case 0 at 45 degrees: :func:`scatter`); NaN when no cell has two;
- a *case effect* is E(c, s) = m(c, s) - m(case 0, s); its size in seed units z = E / sigma(s);
  its *share* |E| / max over the cases of |E(c', s)| (1 for the case that moves Q most there);
- a *slope effect* of case c from slope a to slope b is m(c, b) - m(c, a), over
  sqrt((sigma(a)^2 + sigma(b)^2) / 2); its share is over the largest case effect on Q at a or b.

Cases are told by the number their name ends with (``case7``, ``7``): 0 is the reference,
:data:`PARAMETERS` the others of Table 2.

R and W are read four ways (:data:`READINGS`, :func:`deposit_readings`; the reading of record
and why in docs/validation.md): :func:`rows_for_reading` puts a reading's values in ``runout``
and ``width``. A row's scale (:func:`scale_of`: bricks and dt) keeps reduced and full-size rows
apart (:func:`by_scale`).
"""

from __future__ import annotations

import json
import math
import pathlib
import re
from typing import NamedTuple

import numpy as np

__all__ = ["run_row", "deposit_readings", "reading_keys", "rows_for_reading", "scale_of",
           "scale_words", "by_scale", "scatter", "scatter_source", "READINGS", "read_rows",
           "slope_of", "case_number", "cells", "seed_sd",
           "case_effects", "slope_effects", "cell_table", "identity_from_sweep", "Cell",
           "FIG10_QUANTITIES", "DIMENSIONS", "ANGLES", "PARAMETERS", "SHARE_KEYS", "SLOPES",
           "TABLE_QUANTITIES"]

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
READINGS = {
    "main03": ("a", "runout", "width", "n_deposit",
               "the main mass linked at 0.03 m (flowpost.deposit.main_mass)"),
    "main05": ("b", "runout_main05", "width_main05", "n_deposit_main05",
               "the main mass linked at 0.05 m (the paper's alpha)"),
    "front": ("c", "runout_front", "width_front", "n_front",
              "the x-density front of Appendix A1 at the last frame (threshold 5 per 0.01 m "
              "segment, after eviction at 0.03 m; along Z the same for W)"),
    "envelope": ("d", "runout_envelope", "width_envelope", "n_envelope",
                 "the alpha = 0.05 m envelope of the deposit (Appendix A2): its largest "
                 "region's extent along X and Z"),
}
"""The four readings of the deposit's R and W (docs/validation.md, "Section 5"): name ->
(letter, key of R, key of W, key of the particles counted, words). ``main03`` is the reading of
the rows before the readings existed (``runout``, ``width``); the angles phi_CM and phi_ap are
read one way in every reading (``travel_angle_deg``, ``fahrboeschung_deg``: the main mass at
0.03 m)."""
READING_EVICT = 0.03
"""Eviction radius of the readings ``front`` and ``envelope``, m (Appendix A1: 30 mm)."""
READING_ALPHA = 0.05
"""Alpha of the envelope reading and link distance of ``main05``, m (Appendix A2: 0.05 m)."""
READING_SEGMENT = 0.01
"""Segment length of the ``front`` reading, m (the x-density's of flowpost analyse)."""
READING_THRESHOLD = 5.0
"""Particles per segment that delimit the ``front`` reading (Appendix A1: 5)."""
_SLOPE_TOLERANCE = 0.05


def _finite(v) -> float:
    try:
        v = float(v)
    except (TypeError, ValueError):
        return math.nan
    return v if math.isfinite(v) else math.nan


def _plain(v):
    """JSON-ready: NaN and inf become None, NumPy scalars Python numbers."""
    if isinstance(v, bool | str) or v is None:
        return v
    if isinstance(v, int | np.integer):
        return int(v)
    v = float(v)
    return v if math.isfinite(v) else None


def run_row(path, radius: float = 0.03, readings: bool = True) -> dict:
    """The metrics of one run file, for the row of a sweep's results.

    The function ``flowpost sweep`` hands the engine's sweep (``run_sweep(metrics=...)``), which
    calls it on the worker as soon as the run is written.

    Parameters
    ----------
    path : path-like
        A run file.
    radius : float, m
        Link distance of the deposit's main mass (:func:`flowpost.deposit.main_mass`).
    readings : bool
        Also the other readings of R and W (:func:`deposit_readings`, :data:`READINGS`).

    Returns
    -------
    dict
        ``slope_deg`` (the scene's), the :class:`flowpost.DepositMetrics` fields (R and W of
        the reading ``main03``), the keys of :func:`deposit_readings`, the four
        :data:`SHARE_KEYS`, ``stop_time`` (s, :func:`flowpost.energy.stop_time`; None when the
        run ends in motion), ``t_end`` (s, the last frame), ``n_frames``, ``n_particles``,
        ``dt`` and ``t_max`` (s, the scenario's ``time.dt`` and ``time.t_max``: the row's scale
        with ``n_particles``) and ``engine_version`` (the file's creator version); None for a
        value not known.

    Examples
    --------
    >>> import tempfile, os
    >>> from flowpost.data import make_run_file
    >>> p = make_run_file(os.path.join(tempfile.mkdtemp(), "r.h5"), n_frames=3, n_particles=40)
    >>> row = run_row(p, radius=0.1)
    >>> row["slope_deg"], row["n_deposit"]
    (45.0, 40)
    """
    from flowpost.deposit import run_deposit_metrics
    from flowpost.energy import KINETIC_NAMES, dissipation_shares, stop_time
    from flowpost.io import open_run

    with open_run(path) as run:
        metrics = run_deposit_metrics(run, radius=radius).as_dict()
        readings = deposit_readings(run) if readings else {}
        energy = run.energy
        shares = dissipation_shares(energy)
        stop = (stop_time(energy) if all(k in energy for k in KINETIC_NAMES)
                else math.nan)
        time = run.scenario_dict.get("time", {})
        row = {"slope_deg": _finite(run.scene.get("slope_angle_deg")), **metrics, **readings,
               **{k: shares.get(k[len("share_"):], math.nan) for k in SHARE_KEYS},
               "stop_time": stop, "t_end": float(run.time[-1]), "n_frames": int(run.n_frames),
               "n_particles": int(run.n_particles), "dt": _finite(time.get("dt")),
               "t_max": _finite(time.get("t_max")),
               "engine_version": str(run.creator[1]) if run.creator[1] else None}
    return {k: _plain(v) for k, v in row.items()}


def reading_keys(reading: str) -> tuple[str, str, str, str]:
    """A reading's name and the row keys of its R, W and particle count.

    Parameters
    ----------
    reading : str
        A name of :data:`READINGS` (``main03``, ``main05``, ``front``, ``envelope``) or its
        letter (``a`` to ``d``).

    Examples
    --------
    >>> reading_keys("b")
    ('main05', 'runout_main05', 'width_main05', 'n_deposit_main05')
    >>> reading_keys("main03")[1:3]
    ('runout', 'width')
    """
    for name, (letter, r, w, n, _) in READINGS.items():
        if str(reading).strip().lower() in (name, letter):
            return name, r, w, n
    raise ValueError(f"reading is {reading!r}; expected one of "
                     + ", ".join(f"{v[0]} ({k})" for k, v in READINGS.items()))


def _largest_region(shape) -> np.ndarray:
    """The kept tetrahedra (rows of ``shape.simplices``) of the alpha shape's largest region by
    volume, regions connected through shared faces; empty when the shape is."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    tets = shape.simplices
    if len(tets) == 0:
        return tets
    faces = np.sort(tets[:, [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]], axis=2).reshape(-1, 3)
    n = np.int64(len(shape.points))
    if n < 2 ** 21:       # one int64 key a face (n^3 < 2^63): a sort of integers
        key = (faces[:, 0] * n + faces[:, 1]) * n + faces[:, 2]
    else:
        key = np.unique(faces, axis=0, return_inverse=True)[1].ravel()
    owner = np.repeat(np.arange(len(tets)), 4)
    order = np.argsort(key, kind="stable")
    fid, own = key[order], owner[order]
    twin = np.flatnonzero(fid[1:] == fid[:-1])       # a face is shared by at most two
    graph = coo_matrix((np.ones(len(twin)), (own[twin], own[twin + 1])),
                       shape=(len(tets), len(tets)))
    _, labels = connected_components(graph, directed=False)
    p = shape.points[tets]
    six_v = np.abs(np.einsum("ij,ij->i", p[:, 1] - p[:, 0],
                             np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0])))
    return tets[labels == np.argmax(np.bincount(labels, weights=six_v))]


def deposit_readings(run) -> dict:
    """The deposit's R and W at the last frame by the readings ``main05``, ``front`` and
    ``envelope`` of :data:`READINGS` (``main03`` is :func:`flowpost.deposit.run_deposit_metrics`
    at 0.03 m, the row's ``runout`` and ``width``).

    Definitions (docs/validation.md, "Section 5"), X_t the transition line:

    - ``main05``: :func:`flowpost.deposit.run_deposit_metrics` with a link distance of
      :data:`READING_ALPHA` (R to the main mass's farthest vertex, W its extent along Z);
    - ``front``: the particles kept by the eviction of Appendix A1
      (:func:`flowpost.evict_isolated`, :data:`READING_EVICT`); R = X_max - X_t, X_max the
      front of :func:`flowpost.fronts.front.window_crossings` (the largest centre x with
      :data:`READING_THRESHOLD` centres in the :data:`READING_SEGMENT` behind it, the per-frame
      front of ``flowpost analyse``); W = Z_max - Z_min, the same crossings along Z;
    - ``envelope``: the alpha shape (:data:`READING_ALPHA`) of the kept particles' corners; its
      largest region by volume (tetrahedra connected through shared faces); R = its largest x
      - X_t, W its extent along Z.

    Returns
    -------
    dict
        ``runout_main05``, ``width_main05``, ``n_deposit_main05``, ``runout_front``,
        ``width_front``, ``n_front`` (particles kept), ``runout_envelope``, ``width_envelope``,
        ``n_envelope`` (particles with a corner in the region); lengths in m, NaN where a
        reading finds no deposit.

    Examples
    --------
    >>> import tempfile, os
    >>> from flowpost.data import make_run_file
    >>> from flowpost.io import open_run
    >>> p = make_run_file(os.path.join(tempfile.mkdtemp(), "r.h5"), n_frames=3, n_particles=60)
    >>> with open_run(p) as run:
    ...     sorted(deposit_readings(run))[:3]
    ['n_deposit_main05', 'n_envelope', 'n_front']
    """
    from flowpost.deposit import run_deposit_metrics
    from flowpost.fronts.eviction import evict_isolated
    from flowpost.fronts.front import window_crossings
    from flowpost.geometry.alpha import alpha_shape

    main = run_deposit_metrics(run, radius=READING_ALPHA)
    out = {"runout_main05": main.runout, "width_main05": main.width,
           "n_deposit_main05": main.n_deposit}
    x_t = float(run.scene.get("transition_x", 0.0))
    last = run.frame(-1)
    here = (np.ones(run.n_particles, bool) if last.present is None
            else np.asarray(last.present, bool))
    centres = last.position[here]
    kept = evict_isolated(centres, READING_EVICT) if len(centres) else np.zeros(0, bool)
    c = centres[kept]
    _, x_max = window_crossings([c[:, 0]], READING_SEGMENT, READING_THRESHOLD)
    z_min, z_max = window_crossings([c[:, 2]], READING_SEGMENT, READING_THRESHOLD)
    out.update(runout_front=float(x_max[0]) - x_t, width_front=float(z_max[0] - z_min[0]),
               n_front=int(kept.sum()))
    corners = (run.corners(-1)[here][kept] if run.has_corners else c[:, None, :])
    region = _largest_region(alpha_shape(corners.reshape(-1, 3), READING_ALPHA))
    if len(region):
        pts = corners.reshape(-1, 3)[np.unique(region)]
        out.update(runout_envelope=float(pts[:, 0].max()) - x_t,
                   width_envelope=float(pts[:, 2].max() - pts[:, 2].min()),
                   n_envelope=int(len(np.unique(np.unique(region) // corners.shape[1]))))
    else:
        out.update(runout_envelope=math.nan, width_envelope=math.nan, n_envelope=0)
    return out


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
            return _finite(row[key])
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
        v = _finite(r.get(quantity))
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
        A sweep's rows (:func:`read_rows`).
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


def rows_for_reading(rows, reading: str) -> list[dict]:
    """The rows with ``runout``, ``width`` and ``n_deposit`` read the way ``reading`` reads
    them (:func:`reading_keys`): copies, the reading's values in those keys, None where a row
    lacks the reading (a row made before the readings existed), so that its cells are missing.

    Examples
    --------
    >>> rows = [{"case": "case0", "slope_deg": 45, "runout": 1.0, "runout_main05": 1.2}]
    >>> [r["runout"] for r in rows_for_reading(rows, "b")], rows_for_reading(rows, "c")[0]["runout"]
    ([1.2], None)
    """
    _, r_key, w_key, n_key = reading_keys(reading)
    return [{**r, "runout": r.get(r_key), "width": r.get(w_key), "n_deposit": r.get(n_key)}
            for r in rows]


def scale_of(row: dict) -> tuple:
    """A row's scale: ``(n_particles, dt)``, the bricks of the run and its time step (s); None
    for what the row does not record (rows made before ``dt`` was recorded).

    Examples
    --------
    >>> scale_of({"n_particles": 6300, "dt": 5e-6}), scale_of({"n_particles": 600})
    ((6300, 5e-06), (600, None))
    """
    n = row.get("n_particles")
    dt = _finite(row.get("dt"))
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
