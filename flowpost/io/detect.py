"""Which kind of run file a path holds, by its content (never by its name).

Above the readers: :func:`flowpost.io.open_run` asks :func:`detect` and hands the path to the
reader of that kind.
"""

from __future__ import annotations

import pathlib

from flowpost.io.hdf5 import hdf5_errors, open_hdf5, read_superblock
from flowpost.io.readers.lammps import DUMP_MAGIC
from flowpost.io.readers.series import available_sources, source_of
from flowpost.io.schema import RunFileError

__all__ = ["DUMP_MAGIC", "detect"]


def detect(path, sources=None) -> str:
    """The kind of run file at ``path``, by content: ``"flowpost"``, ``"h5md"``, ``"lammps"``,
    or the name of the :class:`~flowpost.io.readers.source.Source` whose format it is in (a VTK
    file, a MercuryDPM ``.data`` file, ...; see :mod:`flowpost.io.readers.series`).

    Parameters
    ----------
    path : path-like
    sources : sequence of Source, optional
        The formats of particle tables to ask after the run files and the dumps (default
        :func:`flowpost.io.readers.series.available_sources`).

    Raises
    ------
    RunFileError
        The path is missing, a directory, or of no known kind.
    """
    path = pathlib.Path(path)
    if not path.exists():
        raise RunFileError(path, "", "no such file")
    if path.is_dir():
        raise RunFileError(path, "", "is a directory; expected a run file")
    if path.stat().st_size == 0:
        raise RunFileError(path, "", "is empty (0 bytes); expected a run file (a copy or a "
                                     "download that did not finish?)")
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
    if head.startswith(DUMP_MAGIC):
        return "lammps"
    pool = [s for s in (available_sources() if sources is None else sources)
            if s.name != "lammps"]
    source = source_of(path, pool)
    if source is not None:
        return source.name
    others = "".join(f", {s.label or s.name}" for s in pool)
    raise RunFileError(path, "", "is neither an HDF5 run file nor a LAMMPS/LIGGGHTS text dump "
                                 f"(nor any other format flowpost reads{others}); expected a "
                                 "flowpost or H5MD file (docs/schema.md), a 'dump custom' file "
                                 "starting with 'ITEM: TIMESTEP' or a file of a format listed "
                                 "in docs/interop.md")
