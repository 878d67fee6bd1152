"""Opening any run: :func:`open_run` detects the kind of file and hands it to its reader.

The top of :mod:`flowpost.io`: ``schema`` -> ``hdf5`` -> ``run`` -> ``readers`` -> ``open``.
"""

from __future__ import annotations

from flowpost.io.detect import detect
from flowpost.io.readers.flowpost import FlowpostRun
from flowpost.io.readers.h5md import H5mdRun
from flowpost.io.readers.lammps import LammpsDumpRun
from flowpost.io.run import Run, parse_axes
from flowpost.io.schema import RunFileError

__all__ = ["open_run"]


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
    kind = detect(path)
    parse_axes(axes)   # a bad ``axes`` is refused before the file is read
    if kind == "flowpost":
        extras = {k: v for k, v in dict(dt=dt, shape=shape, radius=radius, density=density).items()
                  if v is not None}
        if extras:
            options = ", ".join(f"--{k}" for k in sorted(extras))
            raise RunFileError(path, "", f"{options} apply only to other codes' runs; a flowpost "
                                         "run file records them: leave them out")
        return FlowpostRun(path, axes=axes)
    if kind == "h5md":
        return H5mdRun(path, shape=shape, radius=radius, density=density, dt=dt, axes=axes)
    return LammpsDumpRun(path, dt=dt, shape=shape, radius=radius, density=density,
                         require_time=require_time, axes=axes)
