"""Which kind of run file a path holds, by its content (never by its name).

Below the readers: :func:`flowpost.io.open_run` asks :func:`detect` and hands the path to the
reader of that kind.
"""

from __future__ import annotations

import pathlib

from flowpost.io.hdf5 import hdf5_errors, open_hdf5, read_superblock
from flowpost.io.schema import RunFileError

__all__ = ["DUMP_MAGIC", "detect"]

# how a LAMMPS/LIGGGHTS ``dump custom`` text file starts
DUMP_MAGIC = (b"ITEM: TIMESTEP", b"ITEM: TIME", b"ITEM: UNITS")


def detect(path) -> str:
    """``"flowpost"``, ``"h5md"`` or ``"lammps"``: the kind of run file at ``path``, by content.

    Raises
    ------
    RunFileError
        The path is missing, a directory, or neither an HDF5 file nor a text dump.
    """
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
    if head.startswith(DUMP_MAGIC):
        return "lammps"
    raise RunFileError(path, "", "is neither an HDF5 run file nor a LAMMPS/LIGGGHTS text dump; "
                                 "expected a flowpost or H5MD file (docs/schema.md) or a "
                                 "'dump custom' file starting with 'ITEM: TIMESTEP'")
