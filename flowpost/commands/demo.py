"""``flowpost demo [-o DIR]``: simulate the small reference avalanche with the bundled engine,
analyse it and write its report (the README's first command). The work is the library's
(:func:`flowpost.engine.run.demo.simulate_demo`, :func:`flowpost.report.write_report`); this module parses
the arguments."""

from __future__ import annotations

import pathlib
import sys
import time

from flowpost.commands._flags import in_flags_of

#: longest wait, s, for the kernel warm-up to finish before the analysis starts (on a quiet 2-core
#: machine it takes about a minute from cold; past this the analysis compiles what is missing)
WARMUP_WAIT = 300.0


def run_demo(out_dir, scenario=None, overrides=(), progress=None, force=False,
             workers=None, threads=None) -> pathlib.Path:
    """Simulate (:func:`flowpost.engine.run.demo.simulate_demo`), analyse and report
    (:func:`flowpost.report.write_report`); returns the report's ``index.html``."""
    from flowpost.commands._warmup import start_warmup
    from flowpost.engine.run.demo import simulate_demo
    from flowpost.report import write_report

    if progress is None:
        progress = True if sys.stderr.isatty() else "lines"
    # The analysis kernels compile (or load from Numba's cache) in a child process while the
    # simulation compiles on one core and runs: on a first demo that is about a minute saved.
    warmup = start_warmup()
    try:
        demo = simulate_demo(out_dir, scenario=scenario, overrides=overrides, progress=progress,
                             force=force, threads=threads)
    except BaseException:
        if warmup is not None:
            warmup.stop()
        raise
    print(f"analysing and reporting {demo.path}", file=sys.stderr)
    t1 = time.perf_counter()
    if warmup is not None:
        warmup.wait(timeout=WARMUP_WAIT)
    index = write_report(demo.path, pathlib.Path(out_dir) / "report", force=True,
                         progress=progress is True, workers=workers)
    print(f"simulation {demo.seconds:.0f} s, analysis and report {time.perf_counter() - t1:.0f} s",
          file=sys.stderr)
    return index


def _cmd_demo(args) -> int:
    index = run_demo(args.output, scenario=args.scenario, overrides=args.set,
                     progress=args.progress, force=args.force, workers=args.workers,
                     threads=args.threads)
    print(f"report: {index}")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("demo", help="simulate a small avalanche, analyse it, write its report",
                       description="Run the bundled DEM on examples/reference-small.toml (600 "
                                   "bricks in a box lying on the 45 degree slope), analyse the run "
                                   "and write its report (figures, metrics, index.html).")
    p.add_argument("-o", "--output", metavar="DIR", default="flowpost-demo",
                   help="folder for the run file and the report (default ./flowpost-demo)")
    p.add_argument("--scenario", metavar="SCENARIO.toml", default=None,
                   help="another scenario to demonstrate (default examples/reference-small.toml)")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[],
                   help="override a scenario key (repeatable)")
    p.add_argument("--workers", type=int, default=None, help="processes of the analysis")
    p.add_argument("--threads", type=int, default=None,
                   help="engine threads (default: every CPU this process may use, or NUMBA_NUM_THREADS)")
    p.add_argument("--force", action="store_true",
                   help="simulate again even if DIR holds a finished run")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--progress", dest="progress", action="store_true", default=None,
                   help="show progress bars (default: on a terminal; without one, a line "
                        "every 30 s while it simulates)")
    g.add_argument("--no-progress", dest="progress", action="store_false")
    # run_demo's force and workers are these flags; its error line names them so (--workers 2)
    p.set_defaults(handler=_cmd_demo, word_error=in_flags_of("force", "workers"))
