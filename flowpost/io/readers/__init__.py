"""The readers, one module per kind of run file, all giving a :class:`flowpost.io.Run`.

- :mod:`flowpost.io.readers.flowpost` — flowpost's own run files (docs/schema.md).
- :mod:`flowpost.io.readers.lammps` — LAMMPS / LIGGGHTS ``dump custom`` text files.
- :mod:`flowpost.io.readers.h5md` — H5MD files from other codes (e.g. LAMMPS ``dump h5md``).
- :mod:`flowpost.io.readers.series` — a run from a series of files (one a frame): LIGGGHTS'
  ``post/dump*.liggghts`` and every format with a :class:`~flowpost.io.readers.source.Source`
  (the LAMMPS dump's, and those of the modules in :data:`SOURCE_MODULES`, loaded lazily).

Each returns a :class:`flowpost.io.Run` that behaves like one from flowpost's own files for every
analysis its data allows (docs/interop.md). :func:`flowpost.io.open_run` chooses among them by
content (:func:`detect`).
"""

from __future__ import annotations

from flowpost.io.readers.common import check_options, species_of_spheres, sphere_shape
from flowpost.io.readers.flowpost import FlowpostRun
from flowpost.io.readers.h5md import H5mdRun
from flowpost.io.readers.lammps import LammpsDumpRun
from flowpost.io.readers.series import SOURCE_MODULES, SeriesRun, available_sources, resolve_series

__all__ = ["SOURCE_MODULES", "FlowpostRun", "H5mdRun", "LammpsDumpRun", "SeriesRun",
           "available_sources", "check_options", "detect", "open_h5md", "open_lammps_dump",
           "resolve_series", "species_of_spheres", "sphere_shape"]


def __getattr__(name):
    # detect stands above the readers (it asks the series' sources): loaded when asked for
    if name == "detect":
        from flowpost.io.detect import detect

        return detect
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def open_lammps_dump(path, **kw) -> LammpsDumpRun:
    """A LAMMPS/LIGGGHTS ``dump custom`` text file as a run; see :class:`LammpsDumpRun`."""
    return LammpsDumpRun(path, **kw)


def open_h5md(path, **kw) -> H5mdRun:
    """An H5MD file from another code as a run; see :class:`H5mdRun`."""
    return H5mdRun(path, **kw)
