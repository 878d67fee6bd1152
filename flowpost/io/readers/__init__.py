"""The readers, one module per kind of run file, all giving a :class:`flowpost.io.Run`.

- :mod:`flowpost.io.readers.flowpost` — flowpost's own run files (docs/schema.md).
- :mod:`flowpost.io.readers.lammps` — LAMMPS / LIGGGHTS ``dump custom`` text files.
- :mod:`flowpost.io.readers.h5md` — H5MD files from other codes (e.g. LAMMPS ``dump h5md``).

Each returns a :class:`flowpost.io.Run` that behaves like one from flowpost's own files for every
analysis its data allows (docs/interop.md). :func:`flowpost.io.open_run` chooses among them by
content (:func:`detect`).
"""

from __future__ import annotations

from flowpost.io.detect import detect
from flowpost.io.readers.common import check_options, species_of_spheres, sphere_shape
from flowpost.io.readers.flowpost import FlowpostRun
from flowpost.io.readers.h5md import H5mdRun
from flowpost.io.readers.lammps import LammpsDumpRun

__all__ = ["FlowpostRun", "H5mdRun", "LammpsDumpRun", "check_options", "detect", "open_h5md",
           "open_lammps_dump", "species_of_spheres", "sphere_shape"]


def open_lammps_dump(path, **kw) -> LammpsDumpRun:
    """A LAMMPS/LIGGGHTS ``dump custom`` text file as a run; see :class:`LammpsDumpRun`."""
    return LammpsDumpRun(path, **kw)


def open_h5md(path, **kw) -> H5mdRun:
    """An H5MD file from another code as a run; see :class:`H5mdRun`."""
    return H5mdRun(path, **kw)
