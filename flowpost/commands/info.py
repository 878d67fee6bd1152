"""``flowpost info RUN.h5``: a summary of a run file."""

from __future__ import annotations

from flowpost.commands._input import add_input_options, add_run_argument, open_input
from flowpost.io.summary import summary_text as info_text  # the name the command used

__all__ = ["add_parser", "info_text"]


def _cmd_info(args) -> int:

    with open_input(args, require_time=False) as run:
        print(run.summary())
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("info", help="summarise a run file",
                       description="Print a run file's schema version, frames, particles, time "
                                   "span, shapes, contact parameters, energies and size.")
    add_run_argument(p)
    add_input_options(p)
    p.set_defaults(handler=_cmd_info)
