"""``flowpost demo [-o DIR]``: simulate the small reference avalanche with the bundled engine,
analyse it and write its report (the README's first command)."""

from __future__ import annotations

import pathlib
import sys
import time

#: The demo's scenario, relative to the repository root.
DEMO_SCENARIO = pathlib.Path("examples") / "reference-small.toml"


def find_scenario() -> pathlib.Path:
    """``examples/reference-small.toml`` of the source tree this package runs from."""
    import flowpost

    root = pathlib.Path(flowpost.__file__).resolve().parents[1]
    path = root / DEMO_SCENARIO
    if not path.exists():
        raise FileNotFoundError(f"the demo scenario {DEMO_SCENARIO} is not beside this flowpost "
                                f"({root}); install from a source checkout (pip install -e .) "
                                "or run flowpost simulate on a scenario file")
    return path


def run_demo(out_dir, scenario=None, overrides=(), progress=None, force=False,
             workers=None, threads=None) -> pathlib.Path:
    """Simulate, analyse and report; returns the report's ``index.html``.

    A finished run of the same scenario already in ``out_dir`` is reused; one left by an
    interrupted demo is resumed from its checkpoint.
    """
    import engine
    from engine.simulate import checkpoint_path, simulate
    from flowpost.commands.simulate import set_threads
    from flowpost.report import write_report

    if progress is None:
        progress = sys.stderr.isatty()
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    scenario = find_scenario() if scenario is None else pathlib.Path(scenario)
    sc = engine.load_scenario(scenario, overrides=list(overrides))
    run_path = out_dir / f"{sc.name}.h5"
    t0 = time.perf_counter()
    done = not force and run_path.exists() and _finished(run_path, sc)
    resume = (not force and not done and run_path.exists()
              and checkpoint_path(run_path).exists() and _unfinished(run_path, sc))
    if not done:
        n = set_threads(threads)
        print(f"simulating {sc.name}: {sc.bricks.count} bricks, dt = {sc.time.dt:g} s, up to "
              f"{sc.time.t_max:g} s{' (resumed)' if resume else ''}, {n} thread(s)",
              file=sys.stderr)
        simulate(sc, run_path, progress=progress, resume=resume, overwrite=True)
    t1 = time.perf_counter()
    print(f"analysing and reporting {run_path}", file=sys.stderr)
    index = write_report(run_path, out_dir / "report", force=True, progress=progress,
                         workers=workers)
    t2 = time.perf_counter()
    print(f"simulation {t1 - t0:.0f} s, analysis and report {t2 - t1:.0f} s", file=sys.stderr)
    return index


def _finished(run_path, sc) -> bool:
    """The run file was written from this scenario and reached t_max or its stop rule."""
    try:
        from flowpost.io import open_run

        with open_run(run_path) as run:
            if run.scenario.strip() != sc.toml.strip() or run.n_frames < 2:
                return False
            t_end = float(run.time[-1])
            if t_end >= sc.time.t_max - 1.5 * sc.output.interval:
                return True
            e = run.energy
            ek = sum(float(e[k].values[-1]) for k in e.data_vars if k.startswith("kinetic"))
            return (sc.time.stop_kinetic_energy > 0 and t_end >= sc.time.stop_after
                    and ek < sc.time.stop_kinetic_energy)
    except (OSError, ValueError, KeyError):
        return False


def _unfinished(run_path, sc) -> bool:
    import numpy as np

    from engine.simulate import checkpoint_path

    try:
        with np.load(checkpoint_path(run_path)) as d:
            return str(d["toml"]) == sc.toml
    except (OSError, ValueError, KeyError):
        return False


def _cmd_demo(args) -> int:
    index = run_demo(args.output, scenario=args.scenario, overrides=args.set,
                     progress=args.progress, force=args.force, workers=args.workers,
                     threads=args.threads)
    print(f"report: {index}")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("demo", help="simulate a small avalanche, analyse it, write its report",
                       description="Run the bundled DEM on examples/reference-small.toml (600 "
                                   "bricks released above the 45 degree slope), analyse the run "
                                   "and write its report (figures, metrics, index.html).")
    p.add_argument("-o", "--output", metavar="DIR", default="flowpost-demo",
                   help="folder for the run file and the report (default ./flowpost-demo)")
    p.add_argument("--scenario", metavar="SCENARIO.toml", default=None,
                   help="another scenario to demonstrate (default examples/reference-small.toml)")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[],
                   help="override a scenario key (repeatable)")
    p.add_argument("--workers", type=int, default=None, help="processes of the analysis")
    p.add_argument("--threads", type=int, default=None,
                   help="engine threads (default: the CPUs the load average leaves idle)")
    p.add_argument("--force", action="store_true",
                   help="simulate again even if DIR holds a finished run")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--progress", dest="progress", action="store_true", default=None,
                   help="show progress bars (default: on a terminal)")
    g.add_argument("--no-progress", dest="progress", action="store_false")
    p.set_defaults(handler=_cmd_demo)
