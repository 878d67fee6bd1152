"""Readers for other codes' output, and the choice of reader by content.

- :mod:`flowpost.io.readers.lammps` — LAMMPS / LIGGGHTS ``dump custom`` text files.
- :mod:`flowpost.io.readers.h5md` — H5MD files from other codes (e.g. LAMMPS ``dump h5md``).

Each returns a :class:`flowpost.io.Run` that behaves like one from flowpost's own files for every
analysis its data allows (docs/interop.md).
"""

from __future__ import annotations

import pathlib

import numpy as np

from flowpost.io.hdf5 import hdf5_errors, open_hdf5, read_superblock
from flowpost.io.schema import RunFileError, ShapeRecord

__all__ = ["check_options", "detect", "open_h5md", "open_lammps_dump", "sphere_shape"]

_DUMP_MAGIC = (b"ITEM: TIMESTEP", b"ITEM: TIME", b"ITEM: UNITS")


def detect(path) -> str:
    """``"flowpost"``, ``"h5md"`` or ``"lammps"``: the kind of run file at ``path``, by content."""
    path = pathlib.Path(path)
    if not path.exists():
        raise RunFileError(path, "", "no such file")
    if path.is_dir():
        raise RunFileError(path, "", "is a directory; expected a run file")
    if read_superblock(path) is not None:
        with open_hdf5(path) as f, hdf5_errors(path, "/", "cannot be read"):
            if "flowpost_schema" in f.attrs:
                return "flowpost"
            creator = f.get("/h5md/creator")
            name = creator.attrs.get("name", b"") if creator is not None else b""
            name = name.decode() if isinstance(name, bytes) else str(name)
            if "h5md" in f and "particles" in f and name != "flowpost":
                return "h5md"
        return "flowpost"
    with open(path, "rb") as fh:
        head = fh.read(4096).lstrip()
    if head.startswith(_DUMP_MAGIC):
        return "lammps"
    raise RunFileError(path, "", "is neither an HDF5 run file nor a LAMMPS/LIGGGHTS text dump; "
                                 "expected a flowpost or H5MD file (docs/schema.md) or a "
                                 "'dump custom' file starting with 'ITEM: TIMESTEP'")


def check_options(**options) -> None:
    """Refuse a non-positive ``radius`` (m), ``density`` (kg/m^3) or ``dt`` (s), naming the
    command-line option."""
    units = {"radius": "m", "density": "kg/m^3", "dt": "s"}
    for name, value in options.items():
        if value is not None and not float(value) > 0:
            raise ValueError(f"--{name} is {value}; expected a value > 0 in {units[name]}")


def sphere_shape(radius: float, mass: float, name: str = "sphere") -> ShapeRecord:
    """A sphere as a :class:`ShapeRecord`: one vertex at the centre swept by ``radius`` (m).

    Examples
    --------
    >>> s = sphere_shape(0.01, 1.0)
    >>> round(s.volume * 1e6, 4), s.principal_inertia[0]
    (4.1888, np.float64(4e-05))
    """
    volume = 4.0 / 3.0 * np.pi * radius**3
    inertia = np.full(3, 0.4 * mass * radius**2)
    return ShapeRecord(name, np.zeros((1, 3)), np.zeros((0, 2), np.int64),
                       np.zeros((0, 3), np.int64), radius, volume, inertia)


def species_of_spheres(radius: np.ndarray, mass: np.ndarray):
    """Group particles by radius into sphere shapes: (species (N,), shapes)."""
    r = np.round(radius, 12)
    unique, species = np.unique(r, return_inverse=True)
    shapes = []
    for k, rk in enumerate(unique):
        if not rk > 0:
            raise ValueError(f"a particle radius is {rk}; expected > 0")
        m = mass[species == k]
        shapes.append(sphere_shape(float(rk), float(np.nanmean(m)) if np.any(np.isfinite(m))
                                   else np.nan, name=f"sphere r={rk:g}"))
    return species.astype(np.int64), shapes


def open_lammps_dump(path, **kw):
    from flowpost.io.readers.lammps import LammpsDumpRun

    return LammpsDumpRun(path, **kw)


def open_h5md(path, **kw):
    from flowpost.io.readers.h5md import H5mdRun

    return H5mdRun(path, **kw)
