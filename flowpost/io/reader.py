"""Reading run files lazily: :func:`open_run` and the reader of flowpost's own files.

Everything small (shapes, masses, parameters, times) is read when the file is opened and checked
against the schema; per-frame arrays are read on demand. A file that does not follow the schema
raises :class:`RunFileError` naming the file, the path inside it and what was expected.
:func:`open_run` also opens H5MD files from other codes and LAMMPS/LIGGGHTS text dumps
(:mod:`flowpost.io.readers`), chosen by content.
"""

from __future__ import annotations

import contextlib
import pathlib

import h5py
import numpy as np

from flowpost.io.hdf5 import check_stored, hdf5_errors, open_hdf5
from flowpost.io.run import Frame, Run, parse_axes
from flowpost.io.schema import (
    ENERGY_NAMES,
    PARTICLE_GROUP,
    SCHEMA_VERSION,
    TRAJECTORY_ELEMENTS,
    RunFileError,
    ShapeRecord,
)

__all__ = ["open_run", "FlowpostRun", "Run", "Frame", "count_frames"]


def count_frames(f: h5py.File, path, check: bool = True) -> int:
    """Complete frames in an open run file: the shortest ``time`` (and ``value``) dataset of the
    time-dependent elements (the writer writes ``time`` last in each frame)."""
    lengths = []
    elements = []

    def visit(name, obj):
        if isinstance(obj, h5py.Group) and "time" in obj and "value" in obj:
            lengths.append(min(obj["time"].shape[0], obj["value"].shape[0]))
            elements.append(obj)

    with hdf5_errors(path, "", "cannot be read"):
        f.visititems(visit)
    if not lengths:
        raise RunFileError(path, PARTICLE_GROUP, "no time-dependent element (step/time/value)")
    n = min(lengths)
    if check:
        for g in elements:
            for key in ("step", "time", "value"):
                if key in g:
                    check_stored(path, g[key], n)
    return n


def _require(f, path, where, kind=h5py.Dataset):
    if where not in f:
        raise RunFileError(path, where, "missing; expected by the flowpost run-file schema")
    node = f[where]
    if not isinstance(node, kind):
        expected = "a dataset" if kind is h5py.Dataset else "a group"
        raise RunFileError(path, where, f"is not {expected}")
    return node


def _attrs(node) -> dict:
    out = {}
    for k, v in node.attrs.items():
        if isinstance(v, bytes):
            v = v.decode()
        elif isinstance(v, np.ndarray) and v.dtype.kind in "SO":
            v = [x.decode() if isinstance(x, bytes) else x for x in v.tolist()]
        elif isinstance(v, np.generic):
            v = v.item()
        out[k] = v
    return out


class FlowpostRun(Run):
    """A flowpost run file (docs/schema.md) opened for reading; see :class:`flowpost.io.Run`."""

    format = "flowpost"

    def __init__(self, path, _file: h5py.File):
        self.path = pathlib.Path(path)
        self._file = _file
        try:
            with hdf5_errors(self.path, "", "cannot be read"):
                self._load()
        except BaseException:
            self.close()
            raise

    def _load(self):
        f, path = self._file, self.path
        schema = f.attrs.get("flowpost_schema")
        if isinstance(schema, bytes):
            schema = schema.decode()
        if PARTICLE_GROUP.split("/")[1] not in f:
            raise RunFileError(path, "/particles", "missing; expected the particles group of an "
                                                   "H5MD run file")
        if schema is None:
            raise RunFileError(path, "/", f"has no 'flowpost_schema' attribute; expected "
                                          f"flowpost_schema = {SCHEMA_VERSION!r}")
        if str(schema).split(".")[0] != SCHEMA_VERSION.split(".")[0]:
            raise RunFileError(path, "/", f"flowpost_schema is {schema!r}; expected "
                                          f"{SCHEMA_VERSION!r} (this version of flowpost)")
        _require(f, path, PARTICLE_GROUP, h5py.Group)
        self.n_frames = count_frames(f, path)
        species = _require(f, path, f"{PARTICLE_GROUP}/species")
        if species.ndim != 1:
            raise RunFileError(path, species.name, f"has shape {species.shape}; expected (N,)")
        self.species = species[()].astype(np.int64)
        self.n_particles = n = len(self.species)
        mass = _require(f, path, f"{PARTICLE_GROUP}/mass")
        if mass.shape != (n,):
            raise RunFileError(path, mass.name, f"has shape {mass.shape}; expected ({n},)")
        self.mass = mass[()].astype(np.float64)

        self._elements = {}
        for name, (tail, _unit) in TRAJECTORY_ELEMENTS.items():
            where = f"{PARTICLE_GROUP}/{name}"
            if where not in f:
                if name == "position":
                    raise RunFileError(path, where, "missing; expected (F, N, 3) positions")
                continue
            value = _require(f, path, f"{where}/value")
            if value.ndim != 3 or value.shape[1:] != (n, *tail):
                expected = ", ".join(["F", str(n), *map(str, tail)])
                raise RunFileError(path, value.name, f"has shape {value.shape}; expected "
                                                     f"({expected})")
            self._elements[name] = value
        time = _require(f, path, f"{PARTICLE_GROUP}/position/time")
        self.time = time[: self.n_frames].astype(np.float64)
        step = f.get(f"{PARTICLE_GROUP}/position/step")
        self.step = (step[: self.n_frames].astype(np.int64) if step is not None
                     else np.arange(self.n_frames))
        if self.n_frames > 1 and np.any(np.diff(self.time) <= 0):
            raise RunFileError(path, time.name, "is not strictly increasing")
        self._check_finite()
        self.schema_version = str(schema)
        h5md = f.get("/h5md")
        self.h5md_version = tuple(int(v) for v in h5md.attrs.get("version", ())) if h5md else ()
        creator = f.get("/h5md/creator")
        self.creator = (_attrs(creator).get("name", ""), _attrs(creator).get("version", "")) \
            if creator is not None else ("", "")

        self.shapes = self._read_shapes()
        if self.species.size and (self.species.min() < 0 or
                                  self.species.max() >= len(self.shapes)):
            raise RunFileError(path, species.name, f"has values outside 0..{len(self.shapes) - 1} "
                                                   "(the shapes in /parameters/shapes)")
        params = f.get("/parameters")
        contact = params.get("contact") if params is not None else None
        self.parameters = {"contact": {k: _attrs(g) for k, g in contact.items()}
                           if contact is not None else {}}
        scene = params.get("scene") if params is not None else None
        self.scene = {}
        if scene is not None:
            self.scene.update(_attrs(scene))
            self.scene.update({k: d[()] for k, d in scene.items()
                               if isinstance(d, h5py.Dataset)})
        scenario = params.get("scenario") if params is not None else None
        text = scenario.attrs.get("toml", "") if scenario is not None else ""
        self.scenario = text.decode() if isinstance(text, bytes) else str(text)

    def _check_finite(self, block: int = 64):
        """Positions must be finite in every complete frame (NaN means a broken run)."""
        value = self._elements["position"]
        for start in range(0, self.n_frames, block):
            chunk = value[start:min(start + block, self.n_frames)]
            bad = ~np.isfinite(chunk)
            if bad.any():
                fr, p, _ = np.argwhere(bad)[0]
                raise RunFileError(self.path, value.name,
                                   f"frame {start + fr}, particle {p} is not finite; expected "
                                   "finite positions in m")

    def _read_shapes(self) -> list[ShapeRecord]:
        f, path = self._file, self.path
        group = _require(f, path, "/parameters/shapes", h5py.Group)
        shapes = []
        for k in range(len(group)):
            where = f"/parameters/shapes/{k}"
            g = _require(f, path, where, h5py.Group)
            try:
                a = _attrs(g)
                faces = g["faces"][()] if "faces" in g else np.zeros((0, 3), np.int64)
                edges = g["edges"][()] if "edges" in g else np.zeros((0, 2), np.int64)
                shapes.append(ShapeRecord(
                    name=str(a.get("name", f"shape{k}")), vertices=g["vertices"][()],
                    edges=edges, faces=faces, sweep_radius=float(a.get("sweep_radius", 0.0)),
                    volume=float(a["volume"]),
                    principal_inertia=np.asarray(a.get("principal_inertia", np.zeros(3)))))
            except (KeyError, ValueError) as exc:
                raise RunFileError(path, where, f"is not a valid shape: {exc}") from None
        if not shapes:
            raise RunFileError(path, "/parameters/shapes", "is empty; expected at least one shape")
        return shapes

    # -- frames -------------------------------------------------------------------------------

    def has(self, name: str) -> bool:
        return name in self._elements

    def _read_element(self, name: str, j: int):
        value = self._elements.get(name)
        if value is None:
            return None
        with hdf5_errors(self.path, value.name, f"frame {j} cannot be read"):
            return np.asarray(value[j], dtype=np.float64)

    def trajectory(self, name: str = "position", frames: slice | None = None) -> np.ndarray:
        if self._axes is not None or name not in self._elements:
            return super().trajectory(name, frames)
        start, stop, stride = (slice(None) if frames is None else frames).indices(self.n_frames)
        value = self._elements[name]
        with hdf5_errors(self.path, value.name, f"frames {start}..{stop - 1} cannot be read"):
            return np.asarray(value[start:stop:stride], dtype=np.float64)

    @property
    def energy_names(self) -> list[str]:
        g = self._file.get("/observables/energy")
        if g is None:
            return []
        known = [n for n in ENERGY_NAMES if n in g]
        return known + sorted(set(g) - set(known))

    @property
    def energy(self):
        """xarray.Dataset over ``time`` of the cumulative energies in ``/observables/energy``, J.

        Empty (no data variables) when the file has none."""
        import xarray as xr

        g = self._file.get("/observables/energy")
        data = {}
        for name in self.energy_names:
            with hdf5_errors(self.path, f"/observables/energy/{name}", "cannot be read"):
                v = g[name]["value"]
                data[name] = ("time", v[: self.n_frames].astype(np.float64), {"units": "J"})
        return xr.Dataset(data, coords={"time": ("time", self.time, {"units": "s"})})

    @property
    def segment_edges(self):
        """(S + 1,) edges of the dissipation segments along X, m; ``None`` when the file has none."""
        g = self._file.get("/observables/dissipation_by_segment")
        return None if g is None else np.asarray(g.attrs["segment_edges"], dtype=np.float64)

    @property
    def dissipation_by_segment(self):
        """xarray.DataArray (time, x, mechanism) of cumulative dissipation per X segment, J;
        ``None`` when the file has none. ``x`` is the segment centre; edges are in ``attrs``."""
        import xarray as xr

        g = self._file.get("/observables/dissipation_by_segment")
        if g is None:
            return None
        with hdf5_errors(self.path, g.name, "cannot be read"):
            a = _attrs(g)
            edges = np.asarray(a["segment_edges"], dtype=np.float64)
            value = g["value"][: self.n_frames].astype(np.float64)
        return xr.DataArray(
            value, dims=("time", "x", "mechanism"),
            coords={"time": ("time", self.time, {"units": "s"}),
                    "x": ("x", (edges[1:] + edges[:-1]) / 2, {"units": "m"}),
                    "mechanism": list(a["columns"])},
            attrs={"units": "J", "segment_edges": edges}, name="dissipation_by_segment")

    def close(self):
        if getattr(self, "_file", None) is not None:
            with contextlib.suppress(Exception):
                self._file.close()
            self._file = None


def open_run(path, *, axes=None, dt: float | None = None, shape=None, radius: float | None = None,
             density: float | None = None, require_time: bool = True) -> Run:
    """Open a run for reading (lazily: frames are read on demand).

    The reader is chosen by the file's content, not its name: a flowpost run file
    (docs/schema.md), an H5MD file from another code (e.g. LAMMPS ``dump h5md``), or a
    LAMMPS/LIGGGHTS ``dump custom`` text file (docs/interop.md).

    Parameters
    ----------
    path : str or path-like
    axes : str, optional
        Which input axis is the flow direction, which points up and which is lateral, signed, e.g.
        ``"x,z,y"`` (gravity along -z); see :func:`flowpost.io.run.parse_axes`. Default: the
        input already uses flowpost's frame (X flow, Y up, Z lateral).
    dt : float, s, optional
        Time step of a LAMMPS dump without time information (time = timestep x dt).
    shape : ShapeRecord, optional
        Shape of every particle of another code's run (e.g. ``flowpost.io.box_shape(L, H, W)``
        for oriented bricks). Default: spheres of the dump's ``radius`` column or ``radius``.
    radius : float, m, optional
        Sphere radius for another code's run that records none.
    density : float, kg/m^3, optional
        Density to compute masses from volumes when another code's run records no mass.
    require_time : bool
        Refuse a dump whose times cannot be known (no recorded time, no ``dt``, no log or input
        script stating the timestep beside it). ``False`` opens it with NaN times and the
        timesteps alone (``flowpost info`` does this).

    Returns
    -------
    Run

    Raises
    ------
    RunFileError
        The file is missing, of no known kind, or does not follow its format; the message names
        the file, the place inside it (path or line number) and what was expected.

    Examples
    --------
    >>> import tempfile, os
    >>> from flowpost.data import make_run_file
    >>> path = make_run_file(os.path.join(tempfile.mkdtemp(), "run.h5"), n_frames=3,
    ...                      n_particles=10, seed=1)
    >>> with open_run(path) as run:
    ...     print(run.n_frames, run.n_particles, run.corners(0).shape)
    3 10 (10, 8, 3)
    """
    from flowpost.io import readers

    kind = readers.detect(path)
    m = parse_axes(axes)
    if kind == "flowpost":
        extras = {k: v for k, v in dict(dt=dt, shape=shape, radius=radius, density=density).items()
                  if v is not None}
        if extras:
            options = ", ".join(f"--{k}" for k in sorted(extras))
            raise RunFileError(path, "", f"{options} apply only to other codes' runs; a flowpost "
                                         "run file records them: leave them out")
        run = FlowpostRun(path, open_hdf5(path))
    elif kind == "h5md":
        run = readers.open_h5md(path, shape=shape, radius=radius, density=density, dt=dt)
    else:
        run = readers.open_lammps_dump(path, dt=dt, shape=shape, radius=radius, density=density,
                                       require_time=require_time)
    run._axes = m
    # what it takes to open the same run again (worker processes do)
    run.open_options = {k: v for k, v in dict(axes=axes, dt=dt, shape=shape, radius=radius,
                                              density=density).items() if v is not None}
    return run
