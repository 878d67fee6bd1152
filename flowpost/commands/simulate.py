"""``flowpost simulate SCENARIO.toml [-o RUN.h5] [--resume] [--set key=value ...]``: run the
bundled brick DEM on a scenario file and write the run file."""

from __future__ import annotations

import pathlib


def default_output(scenario_path) -> pathlib.Path:
    """``<scenario name>.h5`` in the current folder."""
    return pathlib.Path(pathlib.Path(scenario_path).stem + ".h5")


#: exit status of a run stopped by SIGTERM at a frame, its checkpoint saved (128 + SIGTERM)
EXIT_TERMINATED = 143


class _TermRequest:
    """SIGTERM handler: the first signal asks the run to stop at the end of its current frame
    (:func:`flowpost.engine.run.simulate.simulate` then saves a checkpoint there); a second one, sent while
    that frame finishes, ends the process at once as SIGTERM normally does."""

    def __init__(self):
        self.requested = False

    def __call__(self, signum, frame):
        import signal

        if self.requested:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            signal.raise_signal(signal.SIGTERM)
        self.requested = True

    def __bool__(self):
        return self.requested


def _cmd_simulate(args) -> int:
    import signal
    import sys

    from flowpost import engine
    from flowpost.engine.dem.threads import set_threads
    from flowpost.engine.run.simulate import SimulationInterrupted, simulate

    set_threads(args.threads)

    scenario = engine.load_scenario(args.scenario, overrides=args.set)
    out = pathlib.Path(args.output) if args.output else default_output(args.scenario)
    if out.exists() and not (args.resume or args.force):
        raise FileExistsError(f"{out} exists; pass --resume to continue it or --force to "
                              "replace it")
    progress = args.progress
    if progress is None:
        progress = True if sys.stderr.isatty() else "lines"
    term = _TermRequest()
    previous = signal.signal(signal.SIGTERM, term)
    try:
        simulate(scenario, out, progress=progress, resume=args.resume, overwrite=args.force,
                 stop_requested=lambda: bool(term))
    except SimulationInterrupted as exc:
        print(f"flowpost simulate: {exc} (flowpost simulate ... -o {out} --resume)",
              file=sys.stderr)
        return EXIT_TERMINATED
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(f"wrote {out}")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("simulate", help="run the brick DEM on a scenario file",
                       description="Run the bundled DEM (spheropolyhedron bricks, Mollon et al. "
                                   "2012 Sect. 2) on a scenario TOML file and write the run "
                                   "file. Keys of the file can be overridden with --set.")
    p.add_argument("scenario", metavar="SCENARIO.toml", help="scenario file (see "
                   "docs/engine.md for its keys, examples/ for the paper's experiments)")
    p.add_argument("-o", "--output", metavar="RUN.h5",
                   help="run file to write (default <scenario name>.h5 here)")
    p.add_argument("--resume", action="store_true",
                   help="continue RUN.h5 from its checkpoint (RUN.h5.checkpoint.npz)")
    p.add_argument("--force", action="store_true", help="replace RUN.h5 if it exists")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[],
                   help="override a scenario key, e.g. --set contact.brick_substrate.mu=0.6 "
                        "(repeatable; values are TOML)")
    p.add_argument("--threads", type=int, default=None,
                   help="engine threads (default: every CPU this process may use, or NUMBA_NUM_THREADS)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--progress", dest="progress", action="store_true", default=None,
                   help="show a progress bar (default: on a terminal; without one, a line every "
                        "30 s)")
    g.add_argument("--no-progress", dest="progress", action="store_false")
    p.set_defaults(handler=_cmd_simulate)
