"""Options shared by the commands that read a run: the RUN argument (a file, the files or folder
of a series, or a glob pattern) and how to read another code's output."""

from __future__ import annotations

import argparse
import os

from flowpost.commands._flags import FLAGS, flag_spelling, in_flags

RUN_HELP = ("the run: one file (flowpost H5MD, another code's H5MD, a LAMMPS/LIGGGHTS dump, ...), "
            "the files of a series of one file a frame (post/dump*.liggghts as the shell expands "
            "it), their folder (post/), or a quoted glob pattern ('post/dump*.liggghts')")


def run_name(values) -> str:
    """What names a run given as the RUN values: the file itself, else the folder of the series
    (``post`` for ``post/dump*.liggghts``; outputs default to names beside it)."""
    values = list(values)
    if len(values) == 1 and os.path.isfile(values[0]):
        return values[0]
    from flowpost.io.readers.series import input_anchor

    return str(input_anchor(values))


class _RunInput(argparse.Action):
    """Stores the RUN values in ``run_inputs`` and their name (:func:`run_name`) in ``run``."""

    def __call__(self, parser, namespace, values, option_string=None):
        namespace.run_inputs = list(values)
        setattr(namespace, self.dest, run_name(values))


def add_run_argument(p, help: str = RUN_HELP, metavar: str = "RUN") -> None:
    """Add the positional RUN: one or more values (several files of a series, as a shell's
    pattern expands), kept in ``args.run_inputs``; ``args.run`` is their name (the file, or the
    series' folder)."""
    p.add_argument("run", nargs="+", action=_RunInput, metavar=metavar, help=help)


def add_input_options(p) -> None:
    """Add ``--dt``, ``--frame-interval``, ``--axes``, ``--radius``, ``--box`` and ``--density``
    to a subparser: the flags and metavars of :data:`flowpost.commands._flags.FLAGS`, by which the
    command's error line (``args.word_error``, :func:`flowpost.cli.main`) names the readers'
    parameters."""
    g = p.add_argument_group("reading another code's output (LAMMPS/LIGGGHTS dumps, H5MD, "
                             "series of files)")

    def option(name, **kwargs):
        flag, metavar = FLAGS[name]
        g.add_argument(flag, metavar=metavar, **kwargs)

    option("dt", type=float,
           help="time step, s (time = timestep x dt), for a dump or series that records "
                "steps but no time and has no log.lammps/log.liggghts or input script "
                "stating it (beside the files or in the folder above); refused where "
                "the files record their times")
    option("frame_interval", type=float,
           help="time between frames, s, needed for a series whose files record neither "
                "step nor time (Chrono's CSV files): time = frame index x S, 0 at the "
                "first frame; refused where the files record steps (give --dt) or times")
    option("axes",
           help="which input axis is the flow direction, which points up (against "
                "gravity) and which is lateral, signed: e.g. 'x,z,y' (gravity along -z)")
    option("radius", type=float, help="sphere radius when the file records none, m")
    option("shape", dest="box",
           help="every particle is a box of this size along its body x, y, z, m "
                "(oriented bricks; needs orientations in the file)")
    option("density", type=float,
           help="density to derive masses when the file records none, kg/m^3")
    # the readers' errors name these parameters (dt): the command's error line names the flags
    p.set_defaults(word_error=in_flags)


def open_input(args, path=None, require_time: bool = True):
    """Open the RUN of :func:`add_run_argument` (or ``path``: one argument of a command that
    takes several runs) with the options of :func:`add_input_options` (``require_time``: see
    :func:`flowpost.io.open_run`); the run's summary names those options by their flags."""
    from flowpost.io import box_shape, open_run

    shape = None
    box = getattr(args, "box", None)
    if box:
        try:
            length, height, width = (float(v) for v in box.split(","))
        except ValueError:
            raise ValueError(f"--box is {box!r}; expected three lengths L,H,W in m") from None
        shape = box_shape(length, height, width, density=getattr(args, "density", None) or 1700.0)
    target = path if path is not None else (getattr(args, "run_inputs", None) or args.run)
    run = open_run(target, axes=getattr(args, "axes", None), dt=getattr(args, "dt", None),
                   frame_interval=getattr(args, "frame_interval", None),
                   radius=getattr(args, "radius", None), shape=shape,
                   density=getattr(args, "density", None), require_time=require_time)
    run.spelling = flag_spelling
    return run
