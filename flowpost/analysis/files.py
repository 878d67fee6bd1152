"""Analysis files: how every command tells one from a run (:func:`input_kind`), and how an
analysis is written (:func:`save_analysis`: NetCDF-4, or its ``.h5`` form) and read back
(:func:`load_analysis`).
"""

from __future__ import annotations

import os
import pathlib

import xarray as xr

__all__ = ["input_kind", "save_analysis", "load_analysis"]


def input_kind(path, missing: str = "no such run or analysis file") -> str:
    """Whether ``path`` is an analysis or a run: the one rule by which every command that takes
    either tells them apart (before :func:`load_analysis` or :func:`flowpost.io.open_run`).

    An analysis is what :func:`save_analysis` writes: a ``.nc`` file (NetCDF), or its ``.h5``
    form, an HDF5 file whose root carries the run fingerprint ``run_hash`` and not a run file's
    ``flowpost_schema``. Anything else that exists (another HDF5 or text file, the folder or a
    glob pattern of a series) is a run; :func:`flowpost.io.open_run` then says what it is not.

    Parameters
    ----------
    path : path-like
        A file, a series' folder, or a glob pattern of a series' files.
    missing : str
        What the error says a missing ``path`` is not (``"no such analysis file"``, ...).

    Returns
    -------
    str
        ``"analysis"`` or ``"run"``.

    Raises
    ------
    FileNotFoundError
        ``path`` is no file or folder and no glob pattern that matches one:
        ``"<path>: <missing>"``.
    flowpost.io.RunFileError
        A ``.nc`` file in HDF5 form (NetCDF-4, as ``flowpost analyse`` writes) that is truncated
        or damaged, in one line naming it (:func:`flowpost.io.hdf5.check_hdf5_file`), before
        NetCDF would say only "HDF error".

    Examples
    --------
    >>> input_kind("no_such_run.h5")
    Traceback (most recent call last):
    ...
    FileNotFoundError: no_such_run.h5: no such run or analysis file
    """
    import glob

    text = os.fspath(path)
    if not (os.path.exists(text) or (any(c in text for c in "*?[") and glob.glob(text))):
        raise FileNotFoundError(f"{text}: {missing}")
    path = pathlib.Path(path)
    if path.suffix == ".nc":
        if path.is_file():
            from flowpost.io.hdf5 import check_hdf5_file, read_superblock

            if read_superblock(path) is not None:
                check_hdf5_file(path)
        return "analysis"
    try:
        import h5py

        with h5py.File(path, "r") as f:
            if "run_hash" in f.attrs and "flowpost_schema" not in f.attrs:
                return "analysis"
    except OSError:
        pass            # not HDF5: a LAMMPS dump, a folder, a pattern (open_run says which)
    return "run"


def save_analysis(ds: xr.Dataset, path, force: bool = False) -> pathlib.Path:
    """Write an analysis to NetCDF-4 (``.nc``) or HDF5 (``.h5``; the same NetCDF-4/HDF5 file,
    readable with h5py). Refuses an existing path unless ``force``."""
    path = pathlib.Path(path)
    if path.suffix not in (".nc", ".h5", ".hdf5"):
        raise ValueError(f"output is {path}; expected a .nc or .h5 file")
    if path.exists() and not force:
        from flowpost.io.wording import Worded

        raise FileExistsError(Worded(f"{path} exists; pass `force=` to overwrite it", ["force"]))
    tmp = path.with_name(path.name + ".tmp")
    ds.to_netcdf(tmp, engine="netcdf4")
    os.replace(tmp, path)
    return path


def load_analysis(path) -> xr.Dataset:
    """Read an analysis written by :func:`save_analysis` (into memory)."""
    path = pathlib.Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such analysis file")
    try:
        return xr.load_dataset(path, engine="netcdf4")
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path} is not an analysis file written by flowpost analyse: "
                         f"{exc}") from None
