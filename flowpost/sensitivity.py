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

This module computes a run's row (:func:`run_row`, which a sweep's rows name by its place here,
``flowpost.sensitivity.run_row``). The rows are read in :mod:`flowpost.sensitivity_rows`, the
readings of R and W taken in :mod:`flowpost.sensitivity_readings` and the seed statistics in
:mod:`flowpost.sensitivity_effects`; their public names are importable from here too.
"""

from __future__ import annotations

import math

import numpy as np

from flowpost.sensitivity_effects import (
    TABLE_QUANTITIES,
    Cell,
    case_effects,
    cell_table,
    cells,
    scatter,
    scatter_source,
    seed_sd,
    slope_effects,
)
from flowpost.sensitivity_readings import (
    READING_ALPHA,
    READING_EVICT,
    READING_SEGMENT,
    READING_THRESHOLD,
    READINGS,
    deposit_readings,
    reading_keys,
    rows_for_reading,
)
from flowpost.sensitivity_rows import (
    ANGLES,
    DIMENSIONS,
    FIG10_QUANTITIES,
    PARAMETERS,
    SHARE_KEYS,
    SLOPES,
    by_scale,
    case_number,
    finite,
    identity_from_sweep,
    read_rows,
    scale_of,
    scale_words,
    slope_of,
)

__all__ = ["run_row", "deposit_readings", "reading_keys", "rows_for_reading", "scale_of",
           "scale_words", "by_scale", "scatter", "scatter_source", "READINGS", "read_rows",
           "slope_of", "case_number", "cells", "seed_sd",
           "case_effects", "slope_effects", "cell_table", "identity_from_sweep", "Cell",
           "FIG10_QUANTITIES", "DIMENSIONS", "ANGLES", "PARAMETERS", "SHARE_KEYS", "SLOPES",
           "TABLE_QUANTITIES", "READING_EVICT", "READING_ALPHA", "READING_SEGMENT",
           "READING_THRESHOLD"]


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
        row = {"slope_deg": finite(run.scene.get("slope_angle_deg")), **metrics, **readings,
               **{k: shares.get(k[len("share_"):], math.nan) for k in SHARE_KEYS},
               "stop_time": stop, "t_end": float(run.time[-1]), "n_frames": int(run.n_frames),
               "n_particles": int(run.n_particles), "dt": finite(time.get("dt")),
               "t_max": finite(time.get("t_max")),
               "engine_version": str(run.creator[1]) if run.creator[1] else None}
    return {k: _plain(v) for k, v in row.items()}
