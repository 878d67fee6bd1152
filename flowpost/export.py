"""Exports for the viewers and spreadsheets DEM users already have.

- :func:`export_vtk`: a ParaView time series of a run: ``bricks.pvd`` (one ``.vtp`` per frame: each
  particle's polyhedron with its velocity, angular velocity, speed, whether the eviction kept it
  and, optionally, solid fraction as cell data), ``envelope.pvd`` (the alpha envelope of each
  frame's kept particles as a surface, defined as :func:`flowpost.analyse` defines its
  ``volume``: the same eviction first, the same alpha) and ``substrate.vtp``.
- :func:`export_csv`: an analysis file's time series and deposit metrics as CSV.
"""

from __future__ import annotations

import pathlib
from xml.sax.saxutils import quoteattr

import numpy as np

from flowpost.core.checks import as_nonnegative, as_positive

__all__ = ["export_vtk", "export_csv"]


def _display_vertices(shape) -> np.ndarray:
    """Body-frame vertices to draw: a box-like core (8 vertices at +-a, +-b, +-c) is inflated by
    its sweep radius to the solid's outer box; other cores are drawn as they are."""
    v = shape.vertices
    r = shape.sweep_radius
    if len(v) == 8 and r > 0 and np.allclose(np.abs(v), np.abs(v[0])):
        return v + r * np.sign(v)
    return v


def _faces(shape) -> list[list[int]]:
    faces = [[int(i) for i in f if i >= 0] for f in shape.faces]
    return [f for f in faces if len(f) >= 3]


def _write_pvd(path: pathlib.Path, entries: list[tuple[float, str]]) -> None:
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    lines += [f'    <DataSet timestep="{t:.9g}" group="" part="0" file={quoteattr(name)}/>'
              for t, name in entries]
    lines += ["  </Collection>", "</VTKFile>", ""]
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("\n".join(lines))
    tmp.replace(path)


def bricks_polydata(run, i: int, solid_fraction=None, kept=None):
    """The particles of frame ``i`` as a ``pyvista.PolyData``: polyhedra (or, for spheres, points
    with a ``radius`` array), with per-particle cell data (``kept``, an (N,) bool array, as a
    0/1 ``kept`` array: 1 where the eviction kept the particle)."""
    import pyvista as pv

    from flowpost.core.quaternion import rotate

    fr = run.frame(i)
    keep = np.ones(run.n_particles, bool) if fr.present is None else fr.present
    spheres = all(len(s.vertices) == 1 for s in run.shapes)
    data = {"particle": np.arange(run.n_particles)[keep]}
    if fr.velocity is not None:
        data["velocity"] = fr.velocity[keep]
        data["speed"] = np.linalg.norm(fr.velocity[keep], axis=1)
    if fr.angular_velocity is not None:
        data["angular_velocity"] = fr.angular_velocity[keep]
    if solid_fraction is not None:
        data["solid_fraction"] = np.asarray(solid_fraction)[keep]
    if kept is not None:
        data["kept"] = np.asarray(kept, dtype=np.uint8)[keep]
    if spheres:
        mesh = pv.PolyData(fr.position[keep])
        radius = np.array([s.sweep_radius for s in run.shapes])[run.species[keep]]
        for k, v in {**data, "radius": radius}.items():
            mesh.point_data[k] = v
        return mesh
    if fr.orientation is None:
        raise ValueError(f"{run.path}: the run has no orientations, so its particles cannot be "
                         "drawn as oriented bodies")
    points, faces, owner = [], [], []
    offset = 0
    idx = np.flatnonzero(keep)
    for k, shape in enumerate(run.shapes):
        members = idx[run.species[idx] == k]
        if not len(members):
            continue
        v = _display_vertices(shape)
        fcs = _faces(shape)
        lab = fr.position[members, None, :] + rotate(fr.orientation[members, None, :], v)
        points.append(lab.reshape(-1, 3))
        for m in range(len(members)):
            base = offset + m * len(v)
            for f in fcs:
                faces.append([len(f), *(base + j for j in f)])
                owner.append(members[m])
        offset += len(members) * len(v)
    mesh = pv.PolyData(np.vstack(points), faces=np.concatenate(faces))
    owner = np.asarray(owner)
    position_of = np.full(run.n_particles, -1)
    position_of[idx] = np.arange(len(idx))
    for k, v in data.items():
        mesh.cell_data[k] = v[position_of[owner]]
    return mesh


def export_vtk(run, directory, alpha: float = 0.05, frames=None, solid_fraction: bool = False,
               n_neighbors: int = 50, progress: bool | None = None, force: bool = False,
               evict_radius: float = 0.03) -> pathlib.Path:
    """Write a ParaView time series of a run.

    The envelope of a frame is the one :func:`flowpost.analyse` measures with the same ``alpha``
    and ``evict_radius`` (its defaults are these): the isolated particles are evicted first
    (Appendix A1), then the alpha shape of the kept particles' corners (of their centres for a
    run without them) is drawn, and its volume is the analysis' ``volume`` at that frame. Each
    envelope file records ``volume`` (m^3), ``alpha`` (m), ``evict_radius`` (m) and ``n_kept`` as
    field data; the bricks carry ``kept`` (1: kept, 0: evicted).

    Parameters
    ----------
    run : Run or path-like
        The run (opened with :func:`flowpost.open_run` when a path).
    directory : path-like
        Output folder; refused if it holds a previous export unless ``force``.
    alpha : float, m
        Alpha of the envelope (a Delaunay tetrahedron of the corners is kept when its circumradius
        is < alpha; see docs/algorithms.md).
    evict_radius : float, m
        Isolation distance of the eviction before the envelope (Appendix A1; the analysis'
        default). 0 evicts nothing: the envelope of every particle, larger than the analysis'
        once bricks fly off.
    frames : sequence of int, optional
        Frames to export (default all).
    solid_fraction : bool
        Also compute each particle's solid fraction (Appendix A3) per frame (costly: seconds per
        frame for thousands of particles).
    n_neighbors : int
        Neighbours of the solid fraction.
    progress : bool, optional
        Show a progress bar (default: when on a terminal).
    force : bool
        Replace a previous export in ``directory``.

    Returns
    -------
    pathlib.Path
        The ``bricks.pvd`` file; ``envelope.pvd`` and ``substrate.vtp`` lie beside it.
    """
    import pyvista as pv
    from tqdm.auto import tqdm

    from flowpost.fronts.eviction import evict_isolated
    from flowpost.geometry.alpha import alpha_shape
    from flowpost.io import open_run

    alpha = as_positive(alpha, "alpha")
    evict_radius = as_nonnegative(evict_radius, "evict_radius")
    own = not hasattr(run, "frame")
    run = open_run(run) if own else run
    try:
        out = pathlib.Path(directory)
        if (out / "bricks.pvd").exists() and not force:
            from flowpost.io.wording import Worded

            raise FileExistsError(Worded(f"{out / 'bricks.pvd'} exists; pass `force=` to replace "
                                         "the export", ["force"]))
        out.mkdir(parents=True, exist_ok=True)
        frames = range(run.n_frames) if frames is None else [run._index(i) for i in frames]
        bricks, envelopes = [], []
        bar = tqdm(frames, desc="export", unit="frame", disable=not progress if progress is not None
                   else None)
        counts = run.particles_per_frame
        for j in bar:
            if counts[j] == 0:
                # an empty frame (before a LIGGGHTS insertion) stays a frame: nothing to show
                for kind, entries in (("bricks", bricks), ("envelope", envelopes)):
                    name = f"{kind}_{j:05d}.vtp"
                    empty = pv.PolyData()
                    if kind == "envelope":
                        empty.field_data["volume"] = [0.0]
                        empty.field_data["alpha"] = [alpha]
                        empty.field_data["evict_radius"] = [evict_radius]
                        empty.field_data["n_kept"] = [0]
                    empty.save(out / name)
                    entries.append((float(run.time[j]), name))
                continue
            fr = run.frame(j)
            sf = None
            if solid_fraction:
                from flowpost.geometry.fraction import solid_fraction as _sf

                sf = _sf(run.corners(j), fr.position, run.particle_volume, n_neighbors=n_neighbors,
                         alpha=alpha)
            # the analysis' envelope (flowpost.analysis.frame_analysis.analyse_frame): the
            # present particles, the isolated ones evicted, the alpha shape of the rest's corners
            kept = np.ones(run.n_particles, bool) if fr.present is None else fr.present.copy()
            if evict_radius > 0:
                kept[kept] = evict_isolated(fr.position[kept], evict_radius)
            name = f"bricks_{j:05d}.vtp"
            bricks_polydata(run, j, sf, kept=kept).save(out / name)
            bricks.append((float(run.time[j]), name))
            points = run.corners(j) if run.has_corners else fr.position[:, None, :]
            shape = alpha_shape(points[kept].reshape(-1, 3), alpha)
            surface = shape.surface() if shape.n_components else pv.PolyData()
            ename = f"envelope_{j:05d}.vtp"
            surface.field_data["volume"] = [shape.volume]
            surface.field_data["alpha"] = [alpha]
            surface.field_data["evict_radius"] = [evict_radius]
            surface.field_data["n_kept"] = [int(kept.sum())]
            surface.save(out / ename)
            envelopes.append((float(run.time[j]), ename))
        _write_pvd(out / "bricks.pvd", bricks)
        _write_pvd(out / "envelope.pvd", envelopes)
        verts = run.scene.get("substrate_vertices")
        tris = run.scene.get("substrate_triangles")
        if verts is not None and tris is not None:
            tris = np.asarray(tris, dtype=np.int64)
            faces = np.hstack([np.full((len(tris), 1), 3), tris]).ravel()
            pv.PolyData(np.asarray(verts, dtype=np.float64), faces=faces).save(out / "substrate.vtp")
        return out / "bricks.pvd"
    finally:
        if own:
            run.close()


def _open_analysis(path):
    """The analysis file at ``path``, or one line naming it when it is missing, truncated or not
    an analysis (rather than NetCDF's bare "HDF error")."""
    import xarray as xr

    from flowpost.io.hdf5 import check_hdf5_file, read_superblock

    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such analysis file")
    if read_superblock(path) is not None:
        check_hdf5_file(path)             # truncated or damaged: RunFileError naming the file
    try:
        ds = xr.open_dataset(path)
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path} is not an analysis file written by flowpost analyse "
                         f"({type(exc).__name__}); expected its NetCDF or .h5 output") from None
    if not ds.data_vars:
        # a run file opens as an empty root group: its data lie in H5MD's groups
        ds.close()
        raise ValueError(f"{path} holds no analysis variables (a run file?); expected the "
                         "output of flowpost analyse (flowpost analyse RUN -o OUT.nc)")
    return ds


def export_csv(analysis, directory, force: bool = False) -> list[pathlib.Path]:
    """Write an analysis's time series and scalar results as CSV files for spreadsheets.

    Parameters
    ----------
    analysis : xarray.Dataset or path-like
        The output of :func:`flowpost.analyse` (or the file ``flowpost analyse`` wrote).
    directory : path-like
        Output folder.
    force : bool
        Replace existing CSV files.

    Returns
    -------
    list of pathlib.Path
        ``timeseries.csv`` (every variable over ``time`` alone, a column each, headed
        ``name [unit]``), ``metrics.csv`` (every scalar: name, value, unit) and one long-format
        ``<name>.csv`` for each other variable (e.g. the x-density surface).
    """
    import xarray as xr

    ds = analysis if isinstance(analysis, xr.Dataset) else _open_analysis(analysis)
    out = pathlib.Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    written = []

    def target(name):
        path = out / name
        if path.exists() and not force:
            from flowpost.io.wording import Worded

            raise FileExistsError(Worded(f"{path} exists; pass `force=` to replace it", ["force"]))
        written.append(path)
        return path

    def label(name):
        unit = ds[name].attrs.get("units", "")
        return f"{name} [{unit}]" if unit else name

    series = [k for k, v in ds.data_vars.items() if v.dims == ("time",)]
    if series:
        frame = ds[series].to_dataframe()
        frame.columns = [label(k) for k in frame.columns]
        frame.index.name = label("time") if "time" in ds.coords else "time"
        frame.to_csv(target("timeseries.csv"))
    scalars = [k for k, v in ds.data_vars.items() if v.ndim == 0]
    rows = ["name,value,unit"] + [f"{k},{float(ds[k].values)!r},{ds[k].attrs.get('units', '')}"
                                  for k in scalars]
    target("metrics.csv").write_text("\n".join(rows) + "\n")
    for k, v in ds.data_vars.items():
        if v.ndim >= 1 and v.dims != ("time",):
            v.to_dataframe(name=k).to_csv(target(f"{k}.csv"))
    return written
