"""The analysis pipeline: everything ``flowpost analyse`` computes from a run file, as one
``xarray.Dataset`` (Mollon et al. 2012, Sects. 3.3-4, Figs. 5-9, Appendix A).

In the spirit of MDAnalysis's ``AnalysisBase``, :func:`analyse` runs in three steps:

1. *prepare* (here): check the parameters, pick the frames (:mod:`flowpost.analysis.selection`),
   the field frames and their grid, check that the workers fit in memory
   (:mod:`flowpost.analysis.memory`), and build the per-frame settings, a
   :class:`flowpost.analysis.frame_analysis.FrameTask`;
2. *single frame* (:mod:`flowpost.analysis.frame_analysis`): isolated-particle eviction (A1), the alpha
   envelope and its volume (A2, Fig. 7), the particle volume, the kinetic energies and, on a few
   frames, the symmetry-plane maps (A3-A4, Fig. 8), mapped over the frames serially, in a process
   pool or on a Dask cluster by :func:`flowpost.analysis._frames.map_frames`;
3. *conclude* (:func:`flowpost.analysis.dataset.conclude`): assemble the Dataset, adding what
   needs every frame: the x-density surface, raw and LOWESS-smoothed, and the tail and front
   (A1, Fig. 5b), the deposit metrics (Fig. 3), the energy budget and the dissipation per X
   segment (Fig. 9).

The Dataset's attrs identify the run it was computed from (:func:`run_fingerprint`,
:mod:`flowpost.analysis.identity`), so that a report refuses an analysis file of another run
(:func:`check_matches`); :func:`load_or_analyse` is the one rule by which the figures and the
report find an analysis or make one, and :func:`input_kind` (:mod:`flowpost.analysis.files`,
with :func:`save_analysis` and :func:`load_analysis`) the one by which every command tells an
analysis file from a run. The public names of those modules are importable from here too.
"""

from __future__ import annotations

import logging
import math
import os
import pathlib
import sys
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike

from flowpost.analysis._frames import OPEN_RUNS, OpenRuns, map_frames
from flowpost.analysis.dataset import conclude, from_first_particles, nominal_volume
from flowpost.analysis.files import input_kind, load_analysis, save_analysis
from flowpost.analysis.frame_analysis import FrameTask
from flowpost.analysis.identity import check_matches, run_fingerprint
from flowpost.analysis.memory import (
    PARTICLE_BYTES,
    POINT_BYTES,
    WORKER_BYTES,
    available_memory,
    frame_memory,
    workers_that_fit,
)
from flowpost.analysis.selection import default_field_frames, parse_frames, select_frames
from flowpost.core.checks import as_int, as_positive

if TYPE_CHECKING:    # the annotations' names only
    from distributed import Client

    from flowpost.io import Run

__all__ = ["analyse", "run_fingerprint", "check_matches", "save_analysis", "load_analysis",
           "load_or_analyse", "input_kind", "default_field_frames", "from_first_particles", "nominal_volume",
           "FIELD_SPACING", "AnalysisParameters", "OpenRuns", "OPEN_RUNS", "parse_frames",
           "select_frames", "frame_memory", "available_memory", "workers_that_fit",
           "WORKER_BYTES", "POINT_BYTES", "PARTICLE_BYTES"]

logger = logging.getLogger(__name__)

FIELD_SPACING = 0.01
"""Grid spacing of the symmetry-plane maps, m."""


def _field_frames(run, field_times, frames) -> np.ndarray:
    """The field frames among the analysed ``frames`` (indices into the run)."""
    if field_times is None:
        return frames[default_field_frames(len(frames))]
    times = np.atleast_1d(np.asarray(field_times, dtype=np.float64))
    if times.ndim != 1 or not np.all(np.isfinite(times)):
        raise ValueError(f"field_times is {field_times!r}; expected finite times in s")
    if not len(times):
        return np.zeros(0, dtype=np.int64)
    t = run.time[frames]
    lo, hi = t[0], t[-1]
    if np.any(times < lo - 1e-12) or np.any(times > hi + 1e-12):
        raise ValueError(f"field_times has values outside the run's {lo:.4g} .. {hi:.4g} s")
    return frames[np.unique(np.abs(t[None, :] - times[:, None]).argmin(axis=1))]


def _grid(run, frames, evict_radius, spacing):
    """A common (x, y) grid over the kept centres of the field frames, one spacing of margin."""
    from flowpost.fronts.eviction import evict_isolated

    lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
    for i in frames:
        c = run.frame(int(i)).position
        c = c[np.all(np.isfinite(c), axis=1)]          # absent particles of another code's run
        c = c[evict_isolated(c, evict_radius)]
        if len(c):
            lo = np.minimum(lo, c[:, :2].min(axis=0))
            hi = np.maximum(hi, c[:, :2].max(axis=0))
    if not np.all(np.isfinite(lo)):
        lo, hi = np.zeros(2), np.full(2, spacing)
    lo = np.floor(lo / spacing) * spacing - spacing
    hi = np.ceil(hi / spacing) * spacing + spacing
    return tuple(np.round(np.arange(a, b + spacing / 2, spacing), 12) for a, b in zip(lo, hi,
                                                                                      strict=True))


def analyse(run: Run | str | os.PathLike, alpha: float = 0.05, evict_radius: float = 0.03,
            bin_width: float = 0.01, threshold: float = 5.0, field_times: ArrayLike | None = None,
            workers: int | None = None, scheduler: str | Client | None = None,
            progress: bool | None = None, field_spacing: float = FIELD_SPACING,
            smooth: tuple[float, float] | None = None,
            frames: slice | str | ArrayLike | None = None) -> xr.Dataset:
    """Analyse a run: envelope volume, fronts, energies, fields and deposit metrics.

    Parameters
    ----------
    run : flowpost.io.Run or path-like
        The run (opened and closed here when a path is given).
    alpha : float, m
        Alpha-shape radius of the envelope (A2; paper 0.05 m).
    evict_radius : float, m
        Isolation distance of the eviction (A1; paper 0.03 m), also the link distance of the
        deposit's main mass.
    bin_width : float, m
        Segment length of the x-density (A1).
    threshold : float
        x-density level (particles per segment) that delimits the flow (A1; paper 5).
    field_times : (T,) array_like of float, s, optional
        Times of the symmetry-plane maps (each snapped to the nearest frame); default 6 evenly
        spaced frames.
    workers : int, optional
        Processes of the pool (default :func:`flowpost.core.cpus.available_cpus`, fewer where
        they would not fit in the available memory); 1 runs in this process. Before it starts,
        the peak memory of a worker is estimated from the largest frame
        (:func:`frame_memory`): workers that would not fit in the available memory are refused
        with a ValueError that says how much they need and how many fit.
    scheduler : str or distributed.Client, optional
        A Dask scheduler address (or client): the frames are computed on that cluster, whose
        workers must be able to read the run file at the same path.
    progress : bool, optional
        Show a progress bar (default: when stderr is a terminal).
    field_spacing : float, m
        Grid spacing of the maps.
    smooth : (float, float), optional
        ``(dx, dt)`` in m and s: half-widths of the LOWESS neighbourhood of the x-density
        surface (:func:`flowpost.lowess_2d`); ``dt`` is also the half-width of the time smoothing
        of X_min(t) and X_max(t) (:func:`flowpost.fronts.front.particle_front`). Default: 3 segments
        and 3 frame intervals (docs/algorithms.md says why).
    frames : slice, str or (F,) array_like of int, optional
        The frames to analyse (:func:`select_frames`: a slice, ``"START:STOP:STEP"`` as
        MDAnalysis writes it, or increasing indices); default all. The first and last frames of
        the analysis (V0, the deposit, the release) are then those of the selection.

    Returns
    -------
    xarray.Dataset
        Variables and units in docs/analysis.md. Over ``time``: ``n_kept``, ``n_evicted``,
        ``volume`` (m^3), ``volume_ratio`` (V/V0), ``solid_fraction``, ``n_components``, ``x_min``,
        ``x_max`` (m), ``v_tail``, ``v_front`` (m/s) and the energies (J). Over ``(time, x)``:
        ``x_density`` and ``x_density_smooth``. Over ``(field_time, map_y, map_x)``: ``speed``
        (m/s), ``angular_speed`` (rad/s), ``particle_solid_fraction``. Scalars: the deposit
        metrics and dissipation shares. ``attrs``: the parameters and :func:`run_fingerprint`
        (and ``frames``, the analysed frames' indices, when they are not all of the run's).

    Examples
    --------
    >>> import tempfile, os
    >>> from flowpost.data import make_run_file
    >>> p = make_run_file(os.path.join(tempfile.mkdtemp(), "r.h5"), n_frames=3, n_particles=40)
    >>> ds = analyse(p, workers=1, field_times=[])
    >>> float(ds.volume_ratio[0]), int(ds.n_kept[0] + ds.n_evicted[0])
    (1.0, 40)
    """
    from flowpost.io import open_run

    params = AnalysisParameters.checked(alpha, evict_radius, bin_width, threshold, field_times,
                                        field_spacing, smooth)
    # before the default is filled in: a default count that does not fit in memory is reduced,
    # an explicit one is refused (workers_that_fit)
    explicit = workers is not None
    if workers is None:
        from flowpost.core.cpus import available_cpus

        workers = available_cpus()
    workers = as_int(workers, "workers", minimum=1)
    if progress is None:
        progress = sys.stderr.isatty()
    if isinstance(run, str | os.PathLike):
        with open_run(run) as opened:
            return _analyse(opened, params, workers, explicit, scheduler, progress, frames)
    return _analyse(run, params, workers, explicit, scheduler, progress, frames)


@dataclass(frozen=True)
class AnalysisParameters:
    """The checked parameters of :func:`analyse` (units there)."""

    alpha: float = 0.05
    evict_radius: float = 0.03
    bin_width: float = 0.01
    threshold: float = 5.0
    field_times: object = None
    field_spacing: float = FIELD_SPACING
    smooth: tuple | None = None

    @classmethod
    def checked(cls, alpha=0.05, evict_radius=0.03, bin_width=0.01, threshold=5.0,
                field_times=None, field_spacing=FIELD_SPACING, smooth=None):
        """The parameters, each checked (a ValueError names the one that is wrong)."""
        threshold = float(threshold)
        if not math.isfinite(threshold):
            raise ValueError(f"threshold is {threshold}; expected a finite number of particles")
        if smooth is not None:
            if np.ndim(smooth) != 1 or len(smooth) != 2:
                raise ValueError(f"smooth is {smooth!r}; expected (dx, dt) in m and s")
            smooth = (as_positive(smooth[0], "smooth[0] (dx)"),
                      as_positive(smooth[1], "smooth[1] (dt)"))
        return cls(alpha=as_positive(alpha, "alpha"),
                   evict_radius=as_positive(evict_radius, "evict_radius"),
                   bin_width=as_positive(bin_width, "bin_width"), threshold=threshold,
                   field_times=field_times,
                   field_spacing=as_positive(field_spacing, "field_spacing"), smooth=smooth)


def _prepare(run, params: AnalysisParameters, frames):
    """Check the run, pick the field frames and their grid; the per-frame task and the field
    frames (``frames``: the analysed frames' indices)."""
    if run.n_frames < 1:
        raise ValueError(f"{run.path} has no complete frame; expected at least one")
    empty = np.intersect1d(run.empty_frames, frames)
    if len(empty) == len(frames):
        raise ValueError(f"{run.path}: every frame is empty (no particles); nothing to analyse")
    mass = np.asarray(run.mass, dtype=np.float64)
    if run.has("velocity") and not np.all(np.isfinite(mass)) and not len(run.energy.data_vars):
        from flowpost.io.wording import ParameterError

        # the reader's parameter: the command line names its flag (--density KG/M3)
        raise ParameterError(f"{run.path}: records no mass for {int((~np.isfinite(mass)).sum())} "
                             f"of {len(mass)} particles, and the energies need masses; pass the "
                             "particles' density, `density=`", ["density"])
    fields_at = _field_frames(run, params.field_times, frames)
    fields_at = fields_at[~np.isin(fields_at, empty)]
    grid = (_grid(run, fields_at, params.evict_radius, params.field_spacing) if len(fields_at)
            else None)
    task = FrameTask(path=str(pathlib.Path(run.path).resolve()),
                     options=dict(getattr(run, "open_options", {}) or {}),
                     alpha=params.alpha, evict_radius=params.evict_radius,
                     bin_width=params.bin_width, threshold=params.threshold, grid=grid,
                     field_frames=frozenset(fields_at.tolist()),
                     surface_frames=frozenset({int(frames[-1])}))
    return task, fields_at


def _analyse(run, params: AnalysisParameters, workers, explicit, scheduler, progress,
             frames) -> xr.Dataset:
    frames = select_frames(frames, run.n_frames)
    task, fields_at = _prepare(run, params, frames)
    if scheduler is None:
        workers = workers_that_fit(run, frames, workers, explicit=explicit)
    results = map_frames(task, frames, workers=workers, scheduler=scheduler,
                         progress=progress, desc="analyse")
    return conclude(run, params, results, fields_at, task.grid, frames)


def load_or_analyse(run, analysis=None, cache=None, force: bool = False, save: bool = False,
                    workers: int | None = None, progress: bool | None = None):
    """The analysis of an open ``run``, by one rule (the figures' and the report's).

    1. ``analysis`` given (a Dataset or a file): used when it is of this run, else refused.
    2. Else ``cache``, when that file exists: reused when it is of this run; a file of another
       run (a stale one: the run was rewritten since) is refused unless ``force``, and then
       replaced by a new analysis (said in a warning of this module's logger).
    3. Else analysed now (and written to ``cache`` when ``save``).

    Parameters
    ----------
    run : flowpost.io.Run
        The open run.
    analysis : xarray.Dataset or path-like, optional
        An analysis of this run (``flowpost analyse``).
    cache : path-like, optional
        Where an earlier analysis of the run may be (``<run>_analysis.nc`` for ``flowpost plot``,
        ``analysis.nc`` of the report folder for ``flowpost report``).
    force : bool
        Analyse anew over a ``cache`` file of another run.
    save : bool
        Write a new analysis to ``cache``.
    workers, progress
        As for :func:`analyse`.

    Returns
    -------
    (xarray.Dataset, str)
        The analysis and how it was found: ``"given"``, ``"reused"`` or ``"computed"``.

    Raises
    ------
    ValueError
        An analysis of another run, given or in ``cache`` without ``force`` (the latter a
        :class:`~flowpost.io.wording.ParameterError` naming ``force``).
    """
    if analysis is not None:
        ds = analysis if isinstance(analysis, xr.Dataset) else load_analysis(analysis)
        check_matches(ds, run)
        return ds, "given"
    cache = None if cache is None else pathlib.Path(cache)
    if cache is not None and cache.exists():
        ds = load_analysis(cache)
        try:
            check_matches(ds, run)
            return ds, "reused"
        except ValueError as exc:
            if not force:
                from flowpost.io.wording import ParameterError

                # the one refusal that force lifts says so (a given analysis' is final)
                raise ParameterError(f"{cache}: {exc}; `force=` analyses the run anew over it",
                                     ["force"]) from None
            logger.warning("%s is an analysis of another run; analysing %s anew", cache, run.path)
    ds = analyse(run, workers=workers, progress=progress)
    if save and cache is not None:
        save_analysis(ds, cache, force=True)
    return ds, "computed"
