"""``flowpost sweep SWEEP.toml [-o DIR] [--scheduler ADDRESS] [--workers N] [--threads T]
[--status]``: every run of a parameter sweep as a Dask task, one run file each, a ``sweep.json``
index and a ``results.json`` of metrics rows written as the runs finish; ``--status`` tells
where the sweep stands without running anything."""

from __future__ import annotations

import pathlib
import signal

#: exit status of a sweep stopped by SIGTERM (128 + SIGTERM), its finished runs kept
EXIT_TERMINATED = 143


class _Terminated(BaseException):
    """SIGTERM reached the sweep: close the cluster (the runs keep their checkpoints). Not an
    Exception, so that no ``except Exception`` on the way takes it for a failed run."""


def _on_term(signum, frame):
    signal.signal(signal.SIGTERM, signal.SIG_DFL)      # a second SIGTERM ends it at once
    raise _Terminated


def _status(sweep, out) -> int:
    from flowpost.engine.studies.sweep_runner import sweep_status

    states = sweep_status(sweep, out)
    order = ("done", "running", "failed", "left")
    groups = {k: [s for s in states if s.state == k] for k in order}
    print(f"sweep {sweep.name}: {len(states)} runs in {out}/: "
          + ", ".join(f"{len(groups[k])} {k}" for k in order))
    for k in order:
        if groups[k]:
            print(f"{k}:")
            for s in groups[k]:
                print(f"  {s.name}" + (f"  ({s.note})" if s.note else ""))
    return 0


def _cmd_sweep(args) -> int:
    from flowpost.engine.studies.sweep_runner import INDEX_NAME, RESULTS_NAME, load_sweep, run_sweep
    from flowpost.sensitivity import run_row

    sweep = load_sweep(args.sweep, check_scenarios=not args.status)
    out = pathlib.Path(args.output) if args.output else pathlib.Path(pathlib.Path(args.sweep).stem)
    if args.status:
        return _status(sweep, out)
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers is {args.workers}; expected at least 1")
    if args.threads is not None and args.threads < 1:
        raise ValueError(f"--threads is {args.threads}; expected at least 1")
    print(f"sweep {sweep.name}: {len(sweep)} runs into {out}/", flush=True)
    try:
        previous = signal.signal(signal.SIGTERM, _on_term)
    except ValueError:          # not the main thread (main() called from a thread): no handler
        previous = None
    try:
        index = run_sweep(sweep, out, scheduler=args.scheduler, workers=args.workers,
                          progress=True, metrics=run_row, threads=args.threads)
    except _Terminated:
        print(f"sweep {sweep.name} stopped by SIGTERM: the finished runs keep their rows in "
              f"{out / RESULTS_NAME}; run the same command to go on (it skips them and resumes "
              "the others from their checkpoints)", flush=True)
        return EXIT_TERMINATED
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    runs = index["runs"].values()
    failed = [r for r in runs if r["status"] != "done"]
    skipped = sum(r.get("action") == "skipped" for r in runs)
    print(f"{len(runs) - len(failed)} of {len(runs)} runs done ({skipped} skipped as already "
          f"complete); rows {out / RESULTS_NAME}, index {out / INDEX_NAME}")
    for r in failed:
        print(f"  failed: {r['name']}: {r.get('error')}")
    return 1 if failed else 0


def add_parser(sub) -> None:
    p = sub.add_parser("sweep", help="run a parameter sweep of scenarios on Dask",
                       description="Run every case of a sweep file (a base scenario or one per "
                                   "slope, and the cases' overrides) as Dask tasks, on a local "
                                   "cluster or an existing scheduler. Writes DIR/<run>.h5, "
                                   "DIR/sweep.json and DIR/results.json: one row per run (case, "
                                   "slope, seed, deposit metrics, dissipation shares, stop time, "
                                   "wall time), written as soon as the run finishes. Running "
                                   "again skips the runs that have rows and resumes unfinished "
                                   "ones from their checkpoints; SIGTERM stops it, keeping what "
                                   "is finished. Exit status 1 if a run failed.")
    p.add_argument("sweep", metavar="SWEEP.toml", help="sweep file (see examples/sensitivity.toml)")
    p.add_argument("-o", "--output", metavar="DIR",
                   help="folder of the run files (default ./<sweep name>)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="Dask scheduler address (tcp://host:8786); its workers must see DIR and "
                        "the scenario files at the same paths")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes of the local cluster (default: one per two CPUs)")
    p.add_argument("--threads", type=int, default=None, metavar="T",
                   help="engine threads of each run (each worker's); default: each worker its "
                        "share of the CPUs (the CPUs over the workers, at least 1; 1 on a "
                        "--scheduler cluster), adaptive: a run drops to one thread while two "
                        "are slower (beside other work) and goes back; T fixes the count")
    p.add_argument("--status", action="store_true",
                   help="run nothing: print how many runs are done (a row in results.json), "
                        "running (a checkpoint or a lock file and no row), failed and left, "
                        "and list them")
    p.set_defaults(handler=_cmd_sweep)
