"""``flowpost report RUN.h5 [-o DIR]``: every figure, the metrics and an index.html."""

from __future__ import annotations

import os

from flowpost.commands._input import add_input_options, add_run_argument, open_input


def _cmd_report(args) -> int:
    from flowpost.analysis.pipeline import input_kind
    from flowpost.report import write_report

    # a truncated or damaged .nc: one line naming it (a missing one: write_report says so, after
    # the run and the report folder)
    if args.analysis is not None and os.path.exists(args.analysis):
        input_kind(args.analysis)
    with open_input(args) as run:
        index = write_report(run, args.output, analysis=args.analysis, force=args.force,
                             progress=None, workers=args.workers, measured=args.measured,
                             allow_missing=args.allow_missing)
    print(f"report: {index}")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("report", help="write a run's report (figures, metrics, index.html)",
                       description="Analyse a run (or reuse its analysis), draw every figure as "
                                   "PNG, write metrics.json and metrics.csv, and an index.html "
                                   "showing them with the run's scenario. A figure that cannot "
                                   "be drawn is named with its reason on stderr and in the "
                                   "page, and the exit status is 1 unless --allow-missing.")
    add_run_argument(p)
    p.add_argument("-o", "--output", metavar="DIR", help="report folder "
                   "(default <run>_report beside the run)")
    p.add_argument("--analysis", metavar="FILE",
                   help="analysis of this run to reuse (refused if it is of another run)")
    p.add_argument("--measured", metavar="CSV", help="measured deposit contour for fig5")
    p.add_argument("--workers", type=int, default=None, help="processes of the analysis")
    p.add_argument("--force", action="store_true", help="overwrite an existing report")
    p.add_argument("--allow-missing", action="store_true",
                   help="exit with status 0 even when figures could not be drawn (they are "
                        "still named on stderr and in the report)")
    add_input_options(p)
    p.set_defaults(handler=_cmd_report)
