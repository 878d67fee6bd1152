"""H5MD files written by other codes (LAMMPS ``dump h5md``, ESPResSo, MDAnalysis ...).

Reads what is there: ``/particles/<group>/position`` is required; ``velocity``, ``orientation``
(w, x, y, z) and ``angular_velocity`` are used when present, ``species`` and ``mass`` when present
(as time-independent datasets, or the first frame of an element). ``step`` and ``time`` may be
datasets (F,) or, as H5MD allows for regular sampling, scalars giving the interval (with an
optional ``offset`` attribute). ``unit`` attributes (``nm``, ``Å``, ``ps``, ``nm ps-1``, ...; see
:mod:`flowpost.io.units`) are converted to SI; an element without one is taken as SI. Without
orientations an analysis has no corners for non-spherical particles; spheres are given a radius
(``radius=``) and envelopes then wrap their surfaces.
"""

from __future__ import annotations

import pathlib

import h5py
import numpy as np

from flowpost.io.hdf5 import check_stored, hdf5_errors, open_hdf5
from flowpost.io.readers.common import check_options, species_of_spheres
from flowpost.io.run import Run
from flowpost.io.schema import TRAJECTORY_ELEMENTS, RunFileError, ShapeRecord
from flowpost.io.units import si_factor

__all__ = ["H5mdRun"]


def _sampling(node, n_frames, path) -> np.ndarray:
    if node is None:
        return None
    if node.ndim == 0:
        offset = float(node.attrs.get("offset", 0.0))
        return offset + np.arange(n_frames) * float(node[()])
    if node.shape[0] < n_frames:
        raise RunFileError(path, node.name, f"has {node.shape[0]} entries; expected {n_frames}")
    check_stored(path, node, n_frames)
    return node[:n_frames]


_QUANTITY = {"position": "length", "velocity": "velocity", "orientation": "dimensionless",
             "angular_velocity": "angular velocity"}


def _unit_text(unit) -> str:
    if isinstance(unit, np.ndarray):
        return " ".join(_unit_text(x) for x in unit.ravel())
    return unit.decode("utf-8", "replace") if isinstance(unit, bytes) else str(unit)


def _quantity(node, elements) -> str:
    for name, v in elements.items():
        if v == node:
            return _QUANTITY[name]
    return "time"


def unit_factor(path, node, quantity: str) -> float:
    """SI factor of ``node``'s ``unit`` attribute (1 when it has none: SI is assumed)."""
    unit = node.attrs.get("unit")
    if unit is None:
        return 1.0
    unit = _unit_text(unit)
    try:
        return si_factor(unit, quantity)
    except ValueError as exc:
        raise RunFileError(path, node.name, f"{exc}; expected a unit of {quantity} "
                                            "(docs/interop.md lists the units read)") from None


class H5mdRun(Run):
    """An H5MD file from another code; see the module docstring and :class:`Run`."""

    format = "h5md"

    def __init__(self, path, shape: ShapeRecord | None = None, radius: float | None = None,
                 density: float | None = None, dt: float | None = None, axes=None):
        self.path = pathlib.Path(path)
        # options first: an error inside the file's reading below is the file's
        check_options(radius=radius, density=density, dt=dt)
        self._configure(axes, shape=shape, radius=radius, density=density, dt=dt)
        self._file = open_hdf5(path)
        try:
            with hdf5_errors(self.path, "", "cannot be read"):
                self._load(shape, radius, density, dt)
        except BaseException:
            self.close()
            raise

    def _load(self, shape, radius, density, dt):
        f, path = self._file, self.path
        groups = [g for g in f["particles"].values()
                  if isinstance(g, h5py.Group) and "position" in g]
        if not groups:
            raise RunFileError(path, "/particles", "has no group with a 'position' element")
        g = groups[0]
        self.group = g.name
        value = g["position/value"]
        if value.ndim != 3 or value.shape[2] != 3:
            raise RunFileError(path, value.name, f"has shape {value.shape}; expected (F, N, 3)")
        self.n_frames, self.n_particles = value.shape[:2]
        n = self.n_particles
        self._elements = {}
        self._scale = {}
        for name, (tail, _u) in TRAJECTORY_ELEMENTS.items():
            if name in g and "value" in g[name]:
                v = g[name]["value"]
                if v.shape[1:] != (n, *tail):
                    raise RunFileError(path, v.name, f"has shape {v.shape}; expected "
                                                     f"(F, {n}, {', '.join(map(str, tail))})")
                self.n_frames = min(self.n_frames, v.shape[0])
                self._elements[name] = v
                self._scale[name] = unit_factor(path, v, _QUANTITY[name])
        for v in self._elements.values():
            check_stored(path, v, self.n_frames)
        self.step = np.asarray(_sampling(g["position"].get("step"), self.n_frames, path),
                               dtype=np.int64) if "step" in g["position"] else np.arange(self.n_frames)
        node = g["position"].get("time")
        time = _sampling(node, self.n_frames, path)
        if time is None:
            if dt is None:
                raise RunFileError(path, f"{g.name}/position", "has no time; pass the time step: "
                                                               "`dt=`", params=("dt",))
            time = self.step * float(dt)
        elif dt is not None:
            raise RunFileError(path, node.name, "records the times; `dt` would replace them: "
                                                "leave `dt` out", params=("dt",))
        else:
            time = np.asarray(time, dtype=np.float64) * unit_factor(path, node, "time")
        self.time = np.asarray(time, dtype=np.float64)
        converted = sorted({_unit_text(n.attrs["unit"]) for n in
                            (*self._elements.values(), node) if n is not None and "unit" in n.attrs
                            and unit_factor(path, n, _quantity(n, self._elements)) != 1.0})
        self.units_note = f"{', '.join(converted)} converted to SI" if converted else ""
        if self.n_frames > 1 and np.any(np.diff(self.time) <= 0):
            raise RunFileError(path, f"{g.name}/position/time", "is not strictly increasing")

        mass = self._static(g, "mass", np.float64)
        if mass is not None:
            node = g["mass"]
            mass = mass * unit_factor(path, node["value"] if isinstance(node, h5py.Group)
                                      else node, "mass")
        species = self._static(g, "species", np.int64)
        if shape is not None:
            self.species = np.zeros(n, np.int64)
            self.shapes = [shape]
            volume = np.full(n, shape.volume)
        else:
            if radius is None:
                raise RunFileError(path, g.name, "records no particle size; pass the sphere "
                                                 "radius, `radius=`, or a shape, `shape=`",
                                   params=("radius", "shape"))
            volume = np.full(n, 4.0 / 3.0 * np.pi * float(radius) ** 3)
        if mass is None:
            mass = float(density) * volume if density is not None else np.full(n, np.nan)
        self.mass = mass
        if shape is None:
            self.species, self.shapes = species_of_spheres(np.full(n, float(radius)), mass)
        self.h5md_species = species
        self.parameters = {"contact": {}}
        self.scene = {}
        self.scenario = ""
        h5md = f.get("/h5md")
        self.h5md_version = tuple(int(v) for v in h5md.attrs.get("version", ())) if h5md else ()
        creator = f.get("/h5md/creator")
        if creator is not None:
            name, version = (creator.attrs.get(k, b"") for k in ("name", "version"))
            self.creator = tuple(x.decode() if isinstance(x, bytes) else str(x)
                                 for x in (name, version))
        self.schema_version = "H5MD"

    def _static(self, g, name, dtype):
        node = g.get(name)
        if node is None:
            return None
        data = node["value"][0] if isinstance(node, h5py.Group) else node[()]
        data = np.asarray(data, dtype=dtype)
        if data.shape != (self.n_particles,):
            raise RunFileError(self.path, node.name, f"has shape {data.shape}; expected "
                                                     f"({self.n_particles},)")
        return data

    def has(self, name: str) -> bool:
        return name in self._elements

    def _read_element(self, name: str, j: int):
        v = self._elements.get(name)
        if v is None:
            return None
        with hdf5_errors(self.path, v.name, f"frame {j} cannot be read"):
            out = np.asarray(v[j], dtype=np.float64)
        scale = self._scale.get(name, 1.0)
        return out * scale if scale != 1.0 else out

    def close(self):
        if getattr(self, "_file", None) is not None:
            self._file.close()
            self._file = None
