"""The Dataset of an analysis: assembled from the frames' results by :func:`conclude`, the last
step of :func:`flowpost.analysis.pipeline.analyse`, which adds what needs every frame (the
x-density surface, raw and LOWESS-smoothed, the tail and front, the energy budget and the
dissipation per X segment, the deposit metrics); the nominal volume of the release it sets V
beside (:func:`nominal_volume`); and the analysis from its first frame with particles on
(:func:`from_first_particles`), where the figures start.
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from flowpost.analysis.frame_analysis import FIELD_NAMES
from flowpost.analysis.identity import run_fingerprint

__all__ = ["conclude", "nominal_volume", "from_first_particles"]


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


def conclude(run, params, results, fields_at, grid, frames) -> xr.Dataset:
    """The Dataset from the per-frame results and what needs every frame.

    Parameters
    ----------
    run : flowpost.io.Run
        The open run.
    params : flowpost.analysis.pipeline.AnalysisParameters
        The checked parameters of the analysis.
    results : sequence of flowpost.analysis.frame_analysis.FrameResult
        One per analysed frame, in order.
    fields_at : (M,) ndarray of int
        The frames of the symmetry-plane maps (indices into the run).
    grid : (ndarray, ndarray) or None
        The maps' (x, y) grid; None when there is no map.
    frames : (F,) ndarray of int
        The analysed frames' indices in the run.
    """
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
