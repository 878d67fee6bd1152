"""The reader of flowpost's own run files (the H5MD 1.1 profile of docs/schema.md).

Everything small (shapes, masses, parameters, times) is read when the file is opened and checked
against the schema; per-frame arrays are read on demand. A file that does not follow the schema
raises :class:`RunFileError` naming the file, the path inside it and what was expected.
"""

from __future__ import annotations

import contextlib
import pathlib

import h5py
import numpy as np

from flowpost.io.hdf5 import count_frames, hdf5_errors, open_hdf5, read_attrs, require
from flowpost.io.run import Run
from flowpost.io.schema import (
    ENERGY_NAMES,
    PARTICLE_GROUP,
    SCHEMA_VERSION,
    TRAJECTORY_ELEMENTS,
    RunFileError,
    ShapeRecord,
)

__all__ = ["FlowpostRun"]


class FlowpostRun(Run):
    """A flowpost run file (docs/schema.md) opened for reading; see :class:`flowpost.io.Run`."""

    format = "flowpost"

    def __init__(self, path, *, axes=None):
        self.path = pathlib.Path(path)
        self._configure(axes)
        self._file = open_hdf5(self.path)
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
        require(f, path, PARTICLE_GROUP, group=True)
        self.n_frames = count_frames(f, path)
        species = require(f, path, f"{PARTICLE_GROUP}/species")
        if species.ndim != 1:
            raise RunFileError(path, species.name, f"has shape {species.shape}; expected (N,)")
        self.species = species[()].astype(np.int64)
        self.n_particles = n = len(self.species)
        mass = require(f, path, f"{PARTICLE_GROUP}/mass")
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
            value = require(f, path, f"{where}/value")
            if value.ndim != 3 or value.shape[1:] != (n, *tail):
                expected = ", ".join(["F", str(n), *map(str, tail)])
                raise RunFileError(path, value.name, f"has shape {value.shape}; expected "
                                                     f"({expected})")
            self._elements[name] = value
        time = require(f, path, f"{PARTICLE_GROUP}/position/time")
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
        self.creator = (read_attrs(creator).get("name", ""), read_attrs(creator).get("version", "")) \
            if creator is not None else ("", "")

        self.shapes = self._read_shapes()
        if self.species.size and (self.species.min() < 0 or
                                  self.species.max() >= len(self.shapes)):
            raise RunFileError(path, species.name, f"has values outside 0..{len(self.shapes) - 1} "
                                                   "(the shapes in /parameters/shapes)")
        params = f.get("/parameters")
        contact = params.get("contact") if params is not None else None
        self.parameters = {"contact": {k: read_attrs(g) for k, g in contact.items()}
                           if contact is not None else {}}
        scene = params.get("scene") if params is not None else None
        self.scene = {}
        if scene is not None:
            self.scene.update(read_attrs(scene))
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
        group = require(f, path, "/parameters/shapes", group=True)
        shapes = []
        for k in range(len(group)):
            where = f"/parameters/shapes/{k}"
            g = require(f, path, where, group=True)
            try:
                a = read_attrs(g)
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
            a = read_attrs(g)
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
