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
is the one rule by which the figures and the report find an analysis or make one.
"""

from __future__ import annotations

import hashlib
import logging
import math
import os
import pathlib
import sys
from dataclasses import dataclass

import numpy as np
import xarray as xr

from flowpost.analysis._frames import OPEN_RUNS, OpenRuns, map_frames
from flowpost.analysis.frame_analysis import FIELD_NAMES, FrameTask
from flowpost.core.checks import as_int, as_positive

__all__ = ["analyse", "run_fingerprint", "check_matches", "save_analysis", "load_analysis",
           "load_or_analyse", "default_field_frames", "from_first_particles", "nominal_volume",
           "FIELD_SPACING", "AnalysisParameters", "OpenRuns", "OPEN_RUNS"]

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


def _field_frames(run, field_times) -> np.ndarray:
    if field_times is None:
        return default_field_frames(run.n_frames)
    times = np.atleast_1d(np.asarray(field_times, dtype=np.float64))
    if times.ndim != 1 or not np.all(np.isfinite(times)):
        raise ValueError(f"field_times is {field_times!r}; expected finite times in s")
    lo, hi = run.time[0], run.time[-1]
    if np.any(times < lo - 1e-12) or np.any(times > hi + 1e-12):
        raise ValueError(f"field_times has values outside the run's {lo:.4g} .. {hi:.4g} s")
    return np.unique(np.abs(run.time[None, :] - times[:, None]).argmin(axis=1))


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


def analyse(run, alpha: float = 0.05, evict_radius: float = 0.03, bin_width: float = 0.01,
            threshold: float = 5.0, field_times=None, workers: int | None = None,
            scheduler=None, progress: bool | None = None,
            field_spacing: float = FIELD_SPACING, smooth=None) -> xr.Dataset:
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
        Processes of the pool (default :func:`flowpost.core.cpus.available_cpus`); 1 runs in this
        process.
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

    Returns
    -------
    xarray.Dataset
        Variables and units in docs/analysis.md. Over ``time``: ``n_kept``, ``n_evicted``,
        ``volume`` (m^3), ``volume_ratio`` (V/V0), ``solid_fraction``, ``n_components``, ``x_min``,
        ``x_max`` (m), ``v_tail``, ``v_front`` (m/s) and the energies (J). Over ``(time, x)``:
        ``x_density`` and ``x_density_smooth``. Over ``(field_time, map_y, map_x)``: ``speed``
        (m/s), ``angular_speed`` (rad/s), ``particle_solid_fraction``. Scalars: the deposit
        metrics and dissipation shares. ``attrs``: the parameters and :func:`run_fingerprint`.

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
    if workers is None:
        from flowpost.core.cpus import available_cpus

        workers = available_cpus()
    workers = as_int(workers, "workers", minimum=1)
    if progress is None:
        progress = sys.stderr.isatty()
    if isinstance(run, str | os.PathLike):
        with open_run(run) as opened:
            return _analyse(opened, params, workers, scheduler, progress)
    return _analyse(run, params, workers, scheduler, progress)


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


def _prepare(run, params: AnalysisParameters):
    """Check the run, pick the field frames and their grid; the per-frame task and the field
    frames."""
    if run.n_frames < 1:
        raise ValueError(f"{run.path} has no complete frame; expected at least one")
    n_frames = run.n_frames
    empty = run.empty_frames
    if len(empty) == n_frames:
        raise ValueError(f"{run.path}: every frame is empty (no particles); nothing to analyse")
    mass = np.asarray(run.mass, dtype=np.float64)
    if run.has("velocity") and not np.all(np.isfinite(mass)) and not len(run.energy.data_vars):
        raise ValueError(f"{run.path}: records no mass for {int((~np.isfinite(mass)).sum())} of "
                         f"{len(mass)} particles, and the energies need masses; pass the "
                         "particles' density, --density KG/M3")
    fields_at = _field_frames(run, params.field_times)
    fields_at = fields_at[~np.isin(fields_at, empty)]
    grid = (_grid(run, fields_at, params.evict_radius, params.field_spacing) if len(fields_at)
            else None)
    task = FrameTask(path=str(pathlib.Path(run.path).resolve()),
                     options=dict(getattr(run, "open_options", {}) or {}),
                     alpha=params.alpha, evict_radius=params.evict_radius, grid=grid,
                     field_frames=frozenset(fields_at.tolist()),
                     surface_frames=frozenset({n_frames - 1}))
    return task, fields_at


def _analyse(run, params: AnalysisParameters, workers, scheduler, progress) -> xr.Dataset:
    task, fields_at = _prepare(run, params)
    results = map_frames(task, range(run.n_frames), workers=workers, scheduler=scheduler,
                         progress=progress, desc="analyse")
    return _conclude(run, params, results, fields_at, task.grid)


def _conclude(run, params: AnalysisParameters, results, fields_at, grid) -> xr.Dataset:
    """The Dataset from the per-frame results and what needs every frame."""
    from flowpost.core.version import __version__
    from flowpost.deposit import METRIC_UNITS, run_deposit_metrics
    from flowpost.energy import dissipation_shares, segment_dissipation
    from flowpost.layering import layering_correlation

    alpha, evict_radius = params.alpha, params.evict_radius
    n_frames = run.n_frames
    time = run.time
    coords = {"time": ("time", time, {"units": "s"})}
    ds = xr.Dataset(coords=coords)
    kept = np.array([r.kept for r in results])                       # (F, N)
    n_kept = kept.sum(axis=1)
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

    _add_fronts(ds, run, kept, params.bin_width, params.threshold, params.smooth)
    _add_slope_flow(ds, results)
    energy = _energy(run, results)
    for name, var in energy.data_vars.items():
        ds[name] = ("time", var.values, dict(var.attrs))
    shares = dissipation_shares(energy)
    for name, value in shares.items():
        unit = "J" if name == "dissipated" else "1"
        ds[f"share_{name}" if name != "dissipated" else "dissipated_final"] = (
            (), value, {"units": unit})
    seg = segment_dissipation(run.dissipation_by_segment)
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

    metrics = run_deposit_metrics(run, radius=evict_radius)
    for name, value in metrics.as_dict().items():
        ds[name] = ((), value, {"units": METRIC_UNITS[name]})
    ds["layering_correlation"] = ((), layering_correlation(run), {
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
    return ds


def _add_fronts(ds, run, kept, bin_width, threshold, smooth):
    """x-density of the kept centres, its LOWESS smoothing and the tail and front (A1)."""
    from flowpost.fronts.density import x_density
    from flowpost.fronts.front import particle_front
    from flowpost.fronts.lowess import default_bandwidth, lowess_2d

    x = run.trajectory("position")[:, :, 0]
    if not kept.any():
        return
    # absent particles (NaN) are never kept; any finite stand-in is masked out by `kept`
    x = np.where(kept, x, 0.0)
    # empty frames are left out of the density, its smoothing and the fronts, and get NaN rows
    full = run.particles_per_frame > 0
    x, time, kept = x[full], run.time[full], kept[full]
    density = x_density(x, time, bin_width=bin_width, kept=kept)
    dx, dt = default_bandwidth(density) if smooth is None else smooth
    smooth = lowess_2d(density, bandwidth=(dx, dt))
    # the front and tail from the particles, not from the smoothed surface, whose threshold
    # crossing runs ahead of a step-like front by about half its neighbourhood (issue 14)
    front = particle_front(x, time, threshold=threshold, width=bin_width, kept=kept,
                           smooth_bandwidth=dt)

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


def _energy(run, results) -> xr.Dataset:
    from flowpost.energy import with_budget

    file_energy = run.energy
    if len(file_energy.data_vars):
        file_energy.attrs["energy_source"] = "file"
        return with_budget(file_energy)
    rows = [r.energy for r in results if not r.empty]
    if any(r is None for r in rows):
        return xr.Dataset(coords={"time": run.time}, attrs={"energy_source": "none"})
    nan = dict.fromkeys(rows[0], np.nan)     # an empty frame's row
    rows = [nan if r.empty else r.energy for r in results]
    data = {k: ("time", np.array([r[k] for r in rows]), {"units": "J"}) for k in nan}
    ds = xr.Dataset(data, coords={"time": ("time", run.time, {"units": "s"})},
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
