"""Opening any run: :func:`open_run` detects the kind of input and hands it to its reader.

The top of :mod:`flowpost.io`: ``schema`` -> ``hdf5`` -> ``run`` -> ``readers`` -> ``open``.
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Sequence
from typing import TYPE_CHECKING

from flowpost.io.detect import detect
from flowpost.io.readers.flowpost import FlowpostRun
from flowpost.io.readers.h5md import H5mdRun
from flowpost.io.readers.lammps import LammpsDumpRun
from flowpost.io.readers.series import SeriesRun, resolve_series
from flowpost.io.run import Run, parse_axes
from flowpost.io.schema import RunFileError

if TYPE_CHECKING:    # the annotations' names only
    from flowpost.io.readers.source import Source
    from flowpost.io.schema import ShapeRecord

__all__ = ["open_run"]


def _one_file(path_or_paths):
    """The one existing file ``path_or_paths`` names, or a path that is neither a folder nor a
    glob pattern (for :func:`detect` to refuse); ``None`` for a series to resolve."""
    if isinstance(path_or_paths, str | os.PathLike):
        item = path_or_paths
    else:
        items = list(path_or_paths)
        if len(items) != 1:
            return None
        item = items[0]
    path = pathlib.Path(os.fspath(item))
    if path.is_file():
        return path
    if path.is_dir() or any(c in os.fspath(item) for c in "*?["):
        return None
    return path


def open_run(path_or_paths: str | os.PathLike | Sequence[str | os.PathLike], *,
             axes: str | None = None, dt: float | None = None,
             frame_interval: float | None = None, shape: ShapeRecord | None = None,
             radius: float | None = None, density: float | None = None,
             require_time: bool = True, files: Sequence[str | os.PathLike] | None = None,
             sources: Sequence[Source] | None = None) -> Run:
    """Open a run for reading (lazily: frames are read on demand).

    The reader is chosen by the files' content, not their names: a flowpost run file
    (docs/schema.md), an H5MD file from another code (e.g. LAMMPS ``dump h5md``), a
    LAMMPS/LIGGGHTS ``dump custom`` text file, or a series of files of one frame each (or a few
    frames each) in one format: LIGGGHTS ``post/dump*.liggghts``, or any format of
    :func:`flowpost.io.readers.series.available_sources` (docs/interop.md).

    Parameters
    ----------
    path_or_paths : path-like, str, or sequence of them
        One run file; several files of a series (the shell's expansion of ``post/dump*``); a
        folder holding one series (a folder that also holds walls, Yade's ``*facets*`` or
        MercuryDPM's ``*Wall_*``, picks the particles and says so in ``run.series_note``); or a
        glob pattern of the series' files (``"post/dump*.liggghts"``).
    axes : str, optional
        Which input axis is the flow direction, which points up and which is lateral, signed, e.g.
        ``"x,z,y"`` (gravity along -z); see :func:`flowpost.io.run.parse_axes`. Default: the
        input already uses flowpost's frame (X flow, Y up, Z lateral).
    dt : float, s, optional
        Time step of a dump or series that records steps but no time (time = step x dt).
    frame_interval : float, s, optional
        Time between frames of a series that records neither step nor time (Chrono's CSV
        files): time = frame index x frame_interval.
    shape : ShapeRecord, optional
        Shape of every particle of another code's run (e.g. ``flowpost.io.box_shape(L, H, W)``
        for oriented bricks). Default: the files' shapes, else spheres of their radii or
        ``radius``.
    radius : float, m, optional
        Sphere radius for another code's run that records none.
    density : float, kg/m^3, optional
        Density to compute masses from volumes when another code's run records no mass.
    require_time : bool
        Refuse a run whose times cannot be known (no recorded time, no ``dt`` or
        ``frame_interval``, no log or input script stating the timestep). ``False`` opens it
        with NaN times and the steps alone (``flowpost info`` does this).
    files : sequence of path-like, optional
        The files of a series already resolved, ``path_or_paths`` then naming it (its folder):
        what a series run records in ``run.open_options``, so that ``open_run(run.path,
        **run.open_options)`` opens exactly the same files again (worker processes do this).
    sources : sequence of Source, optional
        The formats of particle tables to recognise (default
        :func:`flowpost.io.readers.series.available_sources`).

    Returns
    -------
    Run

    Raises
    ------
    RunFileError
        A file is missing, of no known kind, or does not follow its format; a folder is empty or
        holds several series; a pattern matches nothing. The message names the file, the place
        inside it (path or line number) and what was expected.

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
    parse_axes(axes)   # a bad ``axes`` is refused before the file is read
    series = dict(dt=dt, frame_interval=frame_interval, shape=shape, radius=radius,
                  density=density, require_time=require_time, axes=axes, sources=sources)
    if files is not None:
        return SeriesRun(path_or_paths, files=files, **series)
    path, note = _one_file(path_or_paths), ""
    if path is None:
        found = resolve_series(path_or_paths, sources=sources)
        if len(found.files) > 1:
            return SeriesRun(found.path, files=found.files, note=found.note, **series)
        path, note = found.files[0], found.note
    run = _open_file(path, series)
    if note:
        run.series_note = note
    return run


def _open_file(path, options) -> Run:
    """One file, by the reader of its kind."""
    dt, frame_interval = options["dt"], options["frame_interval"]
    shape, radius, density = options["shape"], options["radius"], options["density"]
    axes = options["axes"]
    kind = detect(path, options["sources"])
    if kind == "flowpost":
        extras = {k: v for k, v in dict(dt=dt, frame_interval=frame_interval, shape=shape,
                                        radius=radius, density=density).items()
                  if v is not None}
        if extras:
            given = ", ".join(f"`{k}`" for k in sorted(extras))
            raise RunFileError(path, "", f"{given} apply only to other codes' runs; a flowpost "
                                         "run file records them: leave them out",
                               params=sorted(extras))
        return FlowpostRun(path, axes=axes)
    if frame_interval is not None and kind in ("h5md", "lammps"):
        raise RunFileError(path, "", "`frame_interval` applies only to a series whose files "
                                     "record neither step nor time; this file records its "
                                     "steps: pass the time step, `dt=`, if it has no times",
                           params=("frame_interval", "dt"))
    if kind == "h5md":
        return H5mdRun(path, shape=shape, radius=radius, density=density, dt=dt, axes=axes)
    if kind == "lammps":
        return LammpsDumpRun(path, dt=dt, shape=shape, radius=radius, density=density,
                             require_time=options["require_time"], axes=axes)
    return SeriesRun(path, files=[path], **options)
