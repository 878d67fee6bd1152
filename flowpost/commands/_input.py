"""Options shared by the commands that read a run: how to read another code's output."""

from __future__ import annotations


def add_input_options(p) -> None:
    """Add ``--dt``, ``--axes``, ``--radius``, ``--box`` and ``--density`` to a subparser."""
    g = p.add_argument_group("reading another code's output (LAMMPS/LIGGGHTS dump, H5MD)")
    g.add_argument("--dt", type=float, metavar="S",
                   help="time step, s (time = timestep x dt), for a dump that records no time "
                        "and has no log.lammps/log.liggghts or input script stating it; refused "
                        "where the file records its times")
    g.add_argument("--axes", metavar="FLOW,UP,LATERAL",
                   help="which input axis is the flow direction, which points up (against "
                        "gravity) and which is lateral, signed: e.g. 'x,z,y' (gravity along -z)")
    g.add_argument("--radius", type=float, metavar="M",
                   help="sphere radius when the file records none, m")
    g.add_argument("--box", metavar="L,H,W",
                   help="every particle is a box of this size along its body x, y, z, m "
                        "(oriented bricks; needs orientations in the file)")
    g.add_argument("--density", type=float, metavar="KG/M3",
                   help="density to derive masses when the file records none, kg/m^3")


def open_input(args, path=None, require_time: bool = True):
    """Open ``args.run`` (or ``path``) with the options of :func:`add_input_options`
    (``require_time``: see :func:`flowpost.io.open_run`)."""
    from flowpost.io import box_shape, open_run

    shape = None
    box = getattr(args, "box", None)
    if box:
        try:
            length, height, width = (float(v) for v in box.split(","))
        except ValueError:
            raise ValueError(f"--box is {box!r}; expected three lengths L,H,W in m") from None
        shape = box_shape(length, height, width, density=getattr(args, "density", None) or 1700.0)
    return open_run(path if path is not None else args.run, axes=getattr(args, "axes", None),
                    dt=getattr(args, "dt", None), radius=getattr(args, "radius", None),
                    shape=shape, density=getattr(args, "density", None),
                    require_time=require_time)


def is_analysis(path) -> bool:
    """Whether ``path`` is an analysis written by ``flowpost analyse`` (NetCDF, or its .h5 form:
    an HDF5 file whose root carries the run fingerprint ``run_hash``) rather than a run."""
    import pathlib

    path = pathlib.Path(path)
    if path.suffix == ".nc":
        return True
    try:
        import h5py

        with h5py.File(path, "r") as f:
            return "run_hash" in f.attrs and "flowpost_schema" not in f.attrs
    except OSError:
        return False    # not HDF5: a LAMMPS dump, or not a file at all (open_run says which)
