"""The analysis pipeline: everything ``flowpost analyse`` computes from a run file, as one
``xarray.Dataset`` (Mollon et al. 2012, Sects. 3.3-4, Figs. 5-9, Appendix A).

In the spirit of MDAnalysis's ``AnalysisBase``, :func:`analyse` runs in three steps:

1. *prepare* (here): check the parameters, pick the field frames and their grid, and build the
   per-frame settings, a :class:`flowpost.analysis.frame_analysis.FrameTask`;
2. *single frame* (:mod:`flowpost.analysis.frame_analysis`): isolated-particle eviction (A1), the alpha
   envelope and its volume (A2, Fig. 7), the particle volume, the kinetic energies and, on a few
   frames, the symmetry-plane maps (A3-A4, Fig. 8), mapped over the frames serially, in a process
   pool or on a Dask cluster by :func:`flowpost.analysis._frames.map_frames`;
3. *conclude* (here): assemble the Dataset, adding what needs every frame: the x-density surface,
   raw and LOWESS-smoothed, and the tail and front (A1, Fig. 5b), the deposit metrics (Fig. 3),
   the energy budget and the dissipation per X segment (Fig. 9).

The Dataset's attrs identify the run it was computed from (:func:`run_fingerprint`), so that a
report refuses an analysis file of another run (:func:`check_matches`); :func:`load_or_analyse`
is the one rule by which the figures and the report find an analysis or make one, and
:func:`input_kind` the one by which every command tells an analysis file from a run.
"""

from __future__ import annotations

import hashlib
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
from flowpost.analysis.frame_analysis import FIELD_NAMES, FrameTask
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


# -- identity of a run ------------------------------------------------------------------------


def run_fingerprint(run) -> dict:
    """What identifies a run file: its path, size, frame and particle counts and a SHA-256 of its
    scenario, frame times, masses and first-frame positions.

    Examples
    --------
    >>> import tempfile, os
    >>> from flowpost.data import make_run_file
    >>> from flowpost.io import open_run
    >>> p = make_run_file(os.path.join(tempfile.mkdtemp(), "r.h5"), n_frames=2, n_particles=5)
    >>> with open_run(p) as run:
    ...     sorted(run_fingerprint(run))
    ['run_hash', 'run_n_frames', 'run_n_particles', 'run_path', 'run_size']
    """
    h = hashlib.sha256()
    h.update(run.scenario.encode())
    h.update(np.ascontiguousarray(run.time, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(run.mass, dtype=np.float64).tobytes())
    if run.n_frames:
        h.update(np.ascontiguousarray(run.frame(0).position, dtype=np.float64).tobytes())
    return {"run_path": str(pathlib.Path(run.path).resolve()), "run_size": int(run.file_size),
            "run_n_frames": int(run.n_frames), "run_n_particles": int(run.n_particles),
            "run_hash": h.hexdigest()}


def check_matches(analysis: xr.Dataset, run) -> None:
    """Raise ValueError when ``analysis`` was not computed from ``run`` (hash, frame count or
    particle count differ). The path may differ: a run file may be moved."""
    mine = run_fingerprint(run)
    theirs = {k: analysis.attrs.get(k) for k in mine}
    if theirs["run_hash"] is None:
        raise ValueError("the analysis has no run fingerprint (attr run_hash); expected a file "
                         "written by flowpost analyse")
    for key in ("run_hash", "run_n_frames", "run_n_particles"):
        if str(theirs[key]) != str(mine[key]):
            raise ValueError(
                f"the analysis was computed from another run ({theirs['run_path']}: {key} "
                f"{theirs[key]!r}, expected {mine[key]!r} for {run.path}); rerun flowpost analyse "
                "or pass --force")


def nominal_volume(run) -> tuple[float, str] | None:
    """The nominal volume of the released material and where it comes from, or None.

    The run's ``/parameters/scene`` attribute ``nominal_volume`` (m^3; the engine writes the
    packing's bulk volume, particle volume / its bulk solid fraction, or the fill box's volume),
    else the volume of the release box ``release_box_min`` .. ``release_box_max`` when the scene
    records one; None when it records neither (another code's run). This is the paper's
    "forty liters of small clay bricks" (Sect. 3.1), where V0 (the first frame's envelope, Fig. 7)
    is what the envelope method measures of it.

    Returns
    -------
    (float, str) or None
        Volume, m^3, and a few words naming its source.

    Examples
    --------
    >>> class R: scene = {"release_box_min": [0, 0, 0], "release_box_max": [0.4, 0.2, 0.6]}
    >>> v, how = nominal_volume(R())
    >>> round(v * 1e3, 6), how
    (48.0, 'release box of the scene')
    """
    scene = getattr(run, "scene", None) or {}
    value = scene.get("nominal_volume")
    if value is not None:
        value = float(np.asarray(value))
        if math.isfinite(value) and value > 0:
            return value, str(scene.get("nominal_volume_source", "nominal_volume of the scene"))
    lo, hi = scene.get("release_box_min"), scene.get("release_box_max")
    if lo is not None and hi is not None:
        size = np.asarray(hi, dtype=np.float64) - np.asarray(lo, dtype=np.float64)
        if size.shape == (3,) and np.all(np.isfinite(size)) and np.all(size > 0):
            return float(np.prod(size)), "release box of the scene"
    return None


# -- the pipeline -------------------------------------------------------------------------------


def default_field_frames(n_frames: int, count: int = 6) -> np.ndarray:
    """``count`` evenly spaced frame indices from the first to the last (fewer if the run is
    shorter).

    Examples
    --------
    >>> default_field_frames(11).tolist()
    [0, 2, 4, 6, 8, 10]
    >>> default_field_frames(2).tolist()
    [0, 1]
    """
    if n_frames <= 0:
        return np.zeros(0, dtype=np.int64)
    return np.unique(np.round(np.linspace(0, n_frames - 1, count)).astype(np.int64))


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


def parse_frames(text: str, name: str = "--frames") -> slice:
    """``START:STOP:STEP`` (MDAnalysis' and Python's slice convention: STOP excluded, negative
    values count from the end, each part optional, STEP >= 1) as a slice; a single integer ``I``
    is the frame I alone.

    Examples
    --------
    >>> parse_frames("10:100:5"), parse_frames("::2"), parse_frames("-1")
    (slice(10, 100, 5), slice(None, None, 2), slice(-1, None, None))
    """
    text = str(text).strip()
    parts = text.split(":")
    try:
        if len(parts) > 3 or not text:
            raise ValueError
        values = [int(v) if v.strip() else None for v in parts]
    except ValueError:
        raise ValueError(f"{name} is {text!r}; expected START:STOP:STEP (integers, each "
                         "optional, e.g. 0:100:5)") from None
    if len(values) == 1:
        i = values[0]
        return slice(i, None if i == -1 else i + 1)
    start, stop, step = (values + [None])[:3]
    if step is not None and step < 1:
        raise ValueError(f"{name} is {text!r}; expected a STEP >= 1 (the frames are analysed "
                         "in the order of time)")
    return slice(start, stop, step)


def select_frames(frames, n_frames: int) -> np.ndarray:
    """The increasing frame indices that ``frames`` selects of a run's ``n_frames``: None (all),
    a slice or ``"START:STOP:STEP"`` text (:func:`parse_frames`), or increasing indices.

    Examples
    --------
    >>> select_frames("2::3", 10).tolist(), select_frames(None, 3).tolist()
    ([2, 5, 8], [0, 1, 2])
    """
    if frames is None:
        return np.arange(n_frames)
    if isinstance(frames, str):
        frames = parse_frames(frames, "frames")
    if isinstance(frames, slice):
        if frames.step is not None and frames.step < 1:
            raise ValueError(f"frames is {frames}; expected a step >= 1")
        sel = np.arange(n_frames)[frames]
        what = ":".join("" if v is None else str(v) for v in (frames.start, frames.stop))
        what += "" if frames.step is None else f":{frames.step}"
    else:
        sel = np.asarray(frames)
        if sel.ndim != 1 or not np.issubdtype(sel.dtype, np.integer):
            raise ValueError(f"frames is {frames!r}; expected a slice, START:STOP:STEP or frame "
                             "indices")
        sel = sel.astype(np.int64)
        if len(sel) and (sel.min() < 0 or sel.max() >= n_frames or np.any(np.diff(sel) <= 0)):
            raise ValueError(f"frames is {sel.tolist()}; expected increasing indices of the "
                             f"run's {n_frames} frames (0 .. {n_frames - 1})")
        what = str(sel.tolist())
    if not len(sel):
        raise ValueError(f"frames {what} selects none of the run's {n_frames} frames")
    return sel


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


#: resident memory of a worker before its frames (Python, NumPy, SciPy, Numba, xarray, h5py and
#: the kernels: 270 MiB measured with Numba's cache warm, 160-220 MiB more while they compile, as
#: on a first run), bytes
WORKER_BYTES = 512 * 2**20
#: peak memory of a frame's analysis per point of its envelope's cloud (the envelope's Delaunay
#: triangulation and shape) and per particle (the frame's arrays), bytes: 1,262 bytes a point
#: measured on bricks (8 points each), about a fifth more here
POINT_BYTES = 1300
PARTICLE_BYTES = 2000


def frame_memory(run, frames=None) -> tuple[int, int]:
    """The estimated peak memory of one worker of :func:`analyse`, from the run's largest frame:
    ``(bytes, points)``, ``points`` the largest frame's envelope cloud (particles present times
    the vertices of a particle).

    The estimate is ``WORKER_BYTES + POINT_BYTES * points + PARTICLE_BYTES * particles``, the
    constants measured on synthetic runs of 25,200 and 100,800 bricks (docs/analysis.md, "What
    a frame of N particles costs"), rounded up.

    Examples
    --------
    >>> import tempfile, os
    >>> from flowpost.data import make_run_file
    >>> from flowpost.io import open_run
    >>> p = make_run_file(os.path.join(tempfile.mkdtemp(), "r.h5"), n_frames=2, n_particles=100)
    >>> with open_run(p) as run:
    ...     frame_memory(run)[1]
    800
    """
    frames = np.arange(run.n_frames) if frames is None else np.asarray(frames, np.int64)
    counts = run.particles_per_frame[frames]
    particles = int(counts.max()) if len(counts) else 0
    if particles and run.has_corners:
        per = int(run.corners(int(frames[np.argmax(counts)])).shape[1])
    else:
        per = 1
    points = particles * per
    return WORKER_BYTES + POINT_BYTES * points + PARTICLE_BYTES * particles, points


def available_memory() -> int:
    """Memory this process may still take, bytes: the system's available memory
    (``psutil.virtual_memory().available``), less where a cgroup (a container, a batch job)
    grants less (``memory.max - memory.current`` of cgroup v2)."""
    import psutil

    free = int(psutil.virtual_memory().available)
    base = pathlib.Path("/sys/fs/cgroup")
    try:
        limit = (base / "memory.max").read_text().strip()
        if limit != "max":
            used = int((base / "memory.current").read_text().strip())
            free = min(free, int(limit) - used)
    except (OSError, ValueError):
        pass
    return max(free, 0)


def workers_that_fit(run, frames, workers: int, explicit: bool = True) -> int:
    """``workers``, checked against the available memory before the analysis starts.

    Each worker needs :func:`frame_memory` at its peak. When ``workers`` of them would not fit
    in :func:`available_memory` (this process's own share counted in), a ValueError says in one
    line how much they need and how many fit; when ``workers`` was not ``explicit`` (the
    default, one per CPU), the number that fits is used instead (at least one; a frame that does
    not fit even alone is refused). The maps' frames need no more: their alpha shape of the
    centres and solid fractions come after the envelope is released.
    """
    per, points = frame_memory(run, frames)
    free = available_memory()
    # one worker is this process, already loaded; more are a pool of new processes
    serial = per - WORKER_BYTES <= free
    fit = int(free // per)
    if fit < 1 and serial:
        fit = 1
    if workers <= fit:
        return workers
    gib = 2.0**30
    what = "the largest frame"
    if fit < 1:
        raise ValueError(
            f"analyse needs about {per / gib:.1f} GiB for {what}, {points:,} points, and "
            f"{free / gib:.1f} GiB is available: not enough even for --workers 1")
    if not explicit:
        logger.info("analyse: %d workers would need about %.1f GiB (%.1f GiB each for %s, %d "
                    "points) and %.1f GiB is available: using %d", workers, workers * per / gib,
                    per / gib, what, points, free / gib, fit)
        return fit
    raise ValueError(
        f"analyse with --workers {workers} needs about {workers * per / gib:.1f} GiB "
        f"({per / gib:.1f} GiB a worker for {what}, {points:,} points) and "
        f"{free / gib:.1f} GiB is available: --workers {fit} fits")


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
        raise ValueError(f"{run.path}: records no mass for {int((~np.isfinite(mass)).sum())} of "
                         f"{len(mass)} particles, and the energies need masses; pass the "
                         "particles' density, --density KG/M3")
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
    return _conclude(run, params, results, fields_at, task.grid, frames)


def _conclude(run, params: AnalysisParameters, results, fields_at, grid,
              frames) -> xr.Dataset:
    """The Dataset from the per-frame results and what needs every frame."""
    from flowpost.core.version import __version__
    from flowpost.deposit import METRIC_UNITS, run_deposit_metrics
    from flowpost.energy import dissipation_shares, segment_dissipation
    from flowpost.layering import layering_correlation

    alpha, evict_radius = params.alpha, params.evict_radius
    n_frames = len(frames)
    time = run.time[frames]
    coords = {"time": ("time", time, {"units": "s"})}
    ds = xr.Dataset(coords=coords)
    n_kept = np.array([r.n_kept for r in results])
    ds["n_kept"] = ("time", n_kept, {"units": "1", "long_name": "particles kept (A1)"})
    n_present = np.array([r.n_present for r in results])
    ds["n_evicted"] = ("time", n_present - n_kept,
                       {"units": "1", "long_name": "isolated particles evicted (A1)"})
    volume = np.array([r.volume for r in results])
    ds["volume"] = ("time", volume, {"units": "m^3",
                                     "long_name": f"alpha envelope volume (alpha = {alpha} m)"})
    v0 = volume[np.isfinite(volume)][0]      # the first non-empty frame
    ds["volume_ratio"] = ("time", volume / v0 if v0 > 0 else np.full(n_frames, np.nan),
                          {"units": "1", "long_name": "V/V0"})
    nominal = nominal_volume(run)
    if nominal is not None:
        ds["volume_nominal"] = ((), nominal[0], {"units": "m^3", "source": nominal[1],
                                                 "long_name": "nominal volume of the release"})
        ds["volume_ratio_nominal"] = ("time", volume / nominal[0],
                                      {"units": "1", "long_name": "V / nominal volume"})
    pv = np.array([r.particle_volume for r in results])
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.where(volume > 0, pv / volume, np.nan)
    ds["solid_fraction"] = ("time", phi, {"units": "1",
                                          "long_name": "particle volume / envelope volume"})
    ds["n_components"] = ("time", np.array([r.n_components for r in results]),
                          {"units": "1", "long_name": "connected regions of the envelope"})

    _add_fronts(ds, run, results, frames, params.bin_width, params.threshold, params.smooth)
    _add_slope_flow(ds, results)
    energy = _energy(run, results, frames)
    for name, var in energy.data_vars.items():
        ds[name] = ("time", var.values, dict(var.attrs))
    shares = dissipation_shares(energy)
    for name, value in shares.items():
        unit = "J" if name == "dissipated" else "1"
        ds[f"share_{name}" if name != "dissipated" else "dissipated_final"] = (
            (), value, {"units": unit})
    by_segment = run.dissipation_by_segment
    seg = segment_dissipation(None if by_segment is None else by_segment.isel(time=frames))
    if seg is not None:
        ds["segment_dissipation"] = seg
        ds = ds.assign_coords(segment_edge=("segment_edge", seg.attrs["segment_edges"],
                                            {"units": "m"}))
        ds["segment_dissipation"].attrs.pop("segment_edges", None)

    if grid is not None:
        _add_fields(ds, results, fields_at, time, grid)
    surf_points, surf_faces = results[-1].surface
    ds["deposit_surface_points"] = (("surface_point", "xyz"), surf_points,
                                    {"units": "m", "long_name": "final envelope vertices"})
    ds["deposit_surface_faces"] = (("surface_face", "corner"), surf_faces.astype(np.int64),
                                   {"units": "1", "long_name": "final envelope triangles"})

    metrics = run_deposit_metrics(run, radius=evict_radius, frames=frames)
    for name, value in metrics.as_dict().items():
        ds[name] = ((), value, {"units": METRIC_UNITS[name]})
    layering = layering_correlation(run, frame=int(frames[-1]), frames=frames)
    ds["layering_correlation"] = ((), layering, {
        "units": "1", "long_name": "Spearman correlation of the initial height above the slope "
                                   "with the height above the substrate at the last frame"})

    scene = run.scene
    ds.attrs.update(run_fingerprint(run))
    ds.attrs.update(
        flowpost_version=__version__, alpha=alpha, evict_radius=evict_radius,
        bin_width=params.bin_width, threshold=params.threshold,
        field_spacing=params.field_spacing,
        energy_source=energy.attrs.get("energy_source", "none"),
        slope_angle_deg=float(scene.get("slope_angle_deg", np.nan)),
        transition_x=float(scene.get("transition_x", 0.0)),
        scenario=run.scenario)
    if n_frames != run.n_frames:
        # a subset (--frames): which, as the frames' indices in the run
        ds.attrs["frames"] = np.asarray(frames, dtype=np.int64)
    return ds


def _add_fronts(ds, run, results, frames, bin_width, threshold, smooth):
    """x-density of the kept centres, its LOWESS smoothing and the tail and front (A1).

    Streamed: the frames' tasks gave each frame's x range and sliding-segment crossings
    (:class:`flowpost.analysis.frame_analysis.FrameResult`); the segments then follow from the
    ranges of all frames, and each frame's positions are read once more, alone, to count its
    kept centres in them. Nothing holds every frame's positions.
    """
    from flowpost.fronts.density import (
        bin_edges,
        default_x_range,
        density_array,
        segment_counts,
    )
    from flowpost.fronts.front import front_from_crossings
    from flowpost.fronts.lowess import default_bandwidth, lowess_2d

    if not any(r.n_kept for r in results):
        return
    # empty frames are left out of the density, its smoothing and the fronts, and get NaN rows
    full = run.particles_per_frame[frames] > 0
    rows_of = [r for r, f in zip(results, full, strict=True) if f]
    time = run.time[frames][full]
    ranges = np.array([r.x_range for r in rows_of if r.n_kept], dtype=np.float64)
    x_range = default_x_range(ranges[:, 0].min(), ranges[:, 1].max(), bin_width)
    edges = bin_edges(x_range, bin_width)
    counts = np.zeros((len(rows_of), len(edges) - 1))
    for k, r in enumerate(rows_of):
        if r.n_kept:
            x = run.trajectory("position", slice(r.i, r.i + 1))[0, :, 0]
            counts[k] = segment_counts(x[r.kept], edges)
    density = density_array(counts, time, edges, bin_width)
    dx, dt = default_bandwidth(density) if smooth is None else smooth
    smooth = lowess_2d(density, bandwidth=(dx, dt))
    # the front and tail from the particles, not from the smoothed surface, whose threshold
    # crossing runs ahead of a step-like front by about half its neighbourhood (issue 14)
    crossings = np.array([r.crossings for r in rows_of], dtype=np.float64).reshape(-1, 2)
    front = front_from_crossings(time, crossings[:, 0], crossings[:, 1], threshold=threshold,
                                 width=bin_width, smooth_bandwidth=dt)

    def rows(values):
        out = np.full((len(full), *values.shape[1:]), np.nan)
        out[full] = values
        return out

    ds.coords["x"] = ("x", density.x.values)
    ds["x_density"] = (("time", "x"), rows(density.values),
                       {"units": "1", "long_name": "kept particles per x segment"})
    ds["x_density_smooth"] = (("time", "x"), rows(smooth.values),
                              {"units": "1", "long_name": "LOWESS-smoothed x-density",
                               "lowess_bandwidth": [dx, dt]})
    ds["x"].attrs.update(units="m", long_name="segment centre")
    for name in ("x_min", "x_max", "v_tail", "v_front", "x_min_raw", "x_max_raw"):
        ds[name] = ("time", rows(front[name].values), dict(front[name].attrs))
    ds.attrs.update(smooth_dx=dx, smooth_dt=dt)


def _add_slope_flow(ds, results):
    """The per-frame means of :mod:`flowpost.slope_flow` (NaN rows for frames without
    velocities)."""
    if not any(r.slope is not None for r in results):
        return
    nan = (np.nan, np.nan, np.nan, 0)
    rows = np.array([nan if r.slope is None else tuple(r.slope) for r in results],
                    dtype=np.float64)
    for k, (name, unit, text) in enumerate((
            ("angular_speed_mean", "rad/s", "mean angular speed of the kept particles"),
            ("angular_speed_slope", "rad/s",
             "mean angular speed of the kept particles on the slope, away from the break"),
            ("velocity_gradient", "1/s",
             "vertical gradient of the along-slope velocity on the slope (flowing particles)"))):
        ds[name] = ("time", rows[:, k], {"units": unit, "long_name": text})
    ds["n_flowing_slope"] = ("time", rows[:, 3].astype(np.int64),
                             {"units": "1", "long_name": "flowing particles on the slope"})


def _energy(run, results, frames) -> xr.Dataset:
    from flowpost.energy import with_budget

    file_energy = run.energy
    if len(file_energy.data_vars):
        file_energy = file_energy.isel(time=frames)
        file_energy.attrs["energy_source"] = "file"
        return with_budget(file_energy)
    time = run.time[frames]
    rows = [r.energy for r in results if not r.empty]
    if any(r is None for r in rows):
        return xr.Dataset(coords={"time": time}, attrs={"energy_source": "none"})
    nan = dict.fromkeys(rows[0], np.nan)     # an empty frame's row
    rows = [nan if r.empty else r.energy for r in results]
    data = {k: ("time", np.array([r[k] for r in rows]), {"units": "J"}) for k in nan}
    ds = xr.Dataset(data, coords={"time": ("time", time, {"units": "s"})},
                    attrs={"energy_source": "recomputed"})
    return with_budget(ds)


def _add_fields(ds, results, fields_at, time, grid):
    gx, gy = grid
    ds.coords["field_time"] = ("field_time", time[fields_at], {"units": "s"})
    ds.coords["map_x"] = ("map_x", gx, {"units": "m", "long_name": "X on the plane z = 0"})
    ds.coords["map_y"] = ("map_y", gy, {"units": "m", "long_name": "Y on the plane z = 0"})
    units = {"speed": ("m/s", "velocity magnitude"),
             "angular_speed": ("rad/s", "angular velocity magnitude"),
             "particle_solid_fraction": ("1", "solid fraction (A3)")}
    for name in FIELD_NAMES:
        stack = np.array([results[int(i)].fields[name] for i in fields_at])
        ds[name] = (("field_time", "map_y", "map_x"), stack,
                    {"units": units[name][0], "long_name": units[name][1]})


# -- an analysis found or made -----------------------------------------------------------------


def input_kind(path, missing: str = "no such run or analysis file") -> str:
    """Whether ``path`` is an analysis or a run: the one rule by which every command that takes
    either tells them apart (before :func:`load_analysis` or :func:`flowpost.io.open_run`).

    An analysis is what :func:`save_analysis` writes: a ``.nc`` file (NetCDF), or its ``.h5``
    form, an HDF5 file whose root carries the run fingerprint ``run_hash`` and not a run file's
    ``flowpost_schema``. Anything else that exists (another HDF5 or text file, the folder or a
    glob pattern of a series) is a run; :func:`flowpost.io.open_run` then says what it is not.

    Parameters
    ----------
    path : path-like
        A file, a series' folder, or a glob pattern of a series' files.
    missing : str
        What the error says a missing ``path`` is not (``"no such analysis file"``, ...).

    Returns
    -------
    str
        ``"analysis"`` or ``"run"``.

    Raises
    ------
    FileNotFoundError
        ``path`` is no file or folder and no glob pattern that matches one:
        ``"<path>: <missing>"``.
    flowpost.io.RunFileError
        A ``.nc`` file in HDF5 form (NetCDF-4, as ``flowpost analyse`` writes) that is truncated
        or damaged, in one line naming it (:func:`flowpost.io.hdf5.check_hdf5_file`), before
        NetCDF would say only "HDF error".

    Examples
    --------
    >>> input_kind("no_such_run.h5")
    Traceback (most recent call last):
    ...
    FileNotFoundError: no_such_run.h5: no such run or analysis file
    """
    import glob

    text = os.fspath(path)
    if not (os.path.exists(text) or (any(c in text for c in "*?[") and glob.glob(text))):
        raise FileNotFoundError(f"{text}: {missing}")
    path = pathlib.Path(path)
    if path.suffix == ".nc":
        if path.is_file():
            from flowpost.io.hdf5 import check_hdf5_file, read_superblock

            if read_superblock(path) is not None:
                check_hdf5_file(path)
        return "analysis"
    try:
        import h5py

        with h5py.File(path, "r") as f:
            if "run_hash" in f.attrs and "flowpost_schema" not in f.attrs:
                return "analysis"
    except OSError:
        pass            # not HDF5: a LAMMPS dump, a folder, a pattern (open_run says which)
    return "run"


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
        An analysis of another run, given or in ``cache`` without ``force``.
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
                raise ValueError(f"{cache}: {exc}") from None
            logger.warning("%s is an analysis of another run; analysing %s anew", cache, run.path)
    ds = analyse(run, workers=workers, progress=progress)
    if save and cache is not None:
        save_analysis(ds, cache, force=True)
    return ds, "computed"


# -- files --------------------------------------------------------------------------------------


def from_first_particles(ds: xr.Dataset) -> xr.Dataset:
    """The analysis from its first frame with particles on: figures start there (a LIGGGHTS
    run's first frames, before insertion, are empty and have NaN rows).

    Examples
    --------
    >>> ds = xr.Dataset({"volume": ("time", [np.nan, 1.0, 2.0])}, coords={"time": [0, 1, 2]})
    >>> from_first_particles(ds).time.values.tolist()
    [1, 2]
    """
    if "volume" not in ds or "time" not in ds.volume.dims:
        return ds
    filled = np.flatnonzero(np.isfinite(ds.volume.values))
    if not len(filled) or filled[0] == 0:
        return ds
    return ds.isel(time=slice(int(filled[0]), None))


def save_analysis(ds: xr.Dataset, path, force: bool = False) -> pathlib.Path:
    """Write an analysis to NetCDF-4 (``.nc``) or HDF5 (``.h5``; the same NetCDF-4/HDF5 file,
    readable with h5py). Refuses an existing path unless ``force``."""
    path = pathlib.Path(path)
    if path.suffix not in (".nc", ".h5", ".hdf5"):
        raise ValueError(f"output is {path}; expected a .nc or .h5 file")
    if path.exists() and not force:
        raise FileExistsError(f"{path} exists; pass --force (force=True) to overwrite it")
    tmp = path.with_name(path.name + ".tmp")
    ds.to_netcdf(tmp, engine="netcdf4")
    os.replace(tmp, path)
    return path


def load_analysis(path) -> xr.Dataset:
    """Read an analysis written by :func:`save_analysis` (into memory)."""
    path = pathlib.Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such analysis file")
    try:
        return xr.load_dataset(path, engine="netcdf4")
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path} is not an analysis file written by flowpost analyse: "
                         f"{exc}") from None
