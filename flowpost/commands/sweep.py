"""``flowpost sweep SWEEP.toml [-o DIR] [--scheduler ADDRESS] [--workers N]``: every run of a
parameter sweep as a Dask task, one run file each, with a ``sweep.json`` index."""

from __future__ import annotations

import pathlib


def _cmd_sweep(args) -> int:
    from engine.sweep import INDEX_NAME, load_sweep, run_sweep

    sweep = load_sweep(args.sweep)
    out = pathlib.Path(args.output) if args.output else pathlib.Path(pathlib.Path(args.sweep).stem)
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers is {args.workers}; expected at least 1")
    print(f"sweep {sweep.name}: {len(sweep)} runs into {out}/", flush=True)
    index = run_sweep(sweep, out, scheduler=args.scheduler, workers=args.workers, progress=True)
    runs = index["runs"].values()
    failed = [r for r in runs if r["status"] != "done"]
    skipped = sum(r.get("action") == "skipped" for r in runs)
    print(f"{len(runs) - len(failed)} of {len(runs)} runs done ({skipped} skipped as already "
          f"complete); index {out / INDEX_NAME}")
    for r in failed:
        print(f"  failed: {r['name']}: {r.get('error')}")
    return 1 if failed else 0


def add_parser(sub) -> None:
    p = sub.add_parser("sweep", help="run a parameter sweep of scenarios on Dask",
                       description="Run every case of a sweep file (a base scenario or one per "
                                   "slope, and the cases' overrides) as Dask tasks, on a local "
                                   "cluster or an existing scheduler. Writes DIR/<run>.h5 and "
                                   "DIR/sweep.json; running again skips completed runs and "
                                   "resumes unfinished ones. Exit status 1 if a run failed.")
    p.add_argument("sweep", metavar="SWEEP.toml", help="sweep file (see examples/sensitivity.toml)")
    p.add_argument("-o", "--output", metavar="DIR",
                   help="folder of the run files (default ./<sweep name>)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="Dask scheduler address (tcp://host:8786); its workers must see DIR and "
                        "the scenario files at the same paths")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes of the local cluster (default: one per two CPUs)")
    p.set_defaults(handler=_cmd_sweep)
