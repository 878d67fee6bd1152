"""Numba compile time of what the demo runs: per jitted function, in a cold process per step.

Each step runs in a fresh Python process whose ``NUMBA_CACHE_DIR`` is an empty temporary folder,
so every kernel it uses is compiled there, as on a newcomer's first demo, and nothing of the
source tree's cache is read or written. The step's compile events (``numba.core.event``,
kind ``numba:compile``) give each dispatcher's compiled signatures and the seconds between the
start and the end of each compilation. A compilation that compiles another function inside it
counts those seconds twice (once in each); ``self s`` leaves the nested ones out.

Steps (the demo's: ``flowpost demo`` simulates, analyses and reports):

- ``simulate``: the demo's scenario for ``--t-max`` simulated seconds (every step kernel
  compiles on the first steps), on ``--threads`` engine threads;
- ``analyse``: ``flowpost.analyse`` of that run in the process (``workers=1``);
- ``report``: ``flowpost.report.write_report`` of the run with that analysis.

Usage::

    python bench/compile_bench.py [--t-max 0.02] [--threads 2] [--steps simulate,analyse,report]
                                  [--warmup] [--json OUT.json]

Prints, per step, the wall time, the compile time and a table of the jitted functions by
compile time; ``--json`` writes the tables.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

CHILD = r"""
import json, os, sys, time, pathlib
from collections import defaultdict
from numba.core import event

step, work, t_max, threads = sys.argv[1], pathlib.Path(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
run_path = work / "run.h5"
t0 = time.perf_counter()
with event.install_recorder("numba:compile") as rec:
    if step == "simulate":
        from flowpost.engine.run.demo import demo_scenario
        from flowpost.engine.run.scenario import load_scenario
        from flowpost.engine.run.simulate import simulate
        from flowpost.engine.dem.threads import set_threads
        set_threads(threads)
        sc = load_scenario(demo_scenario(), overrides=[f"time.t_max={t_max}"])
        simulate(sc, run_path, progress=False, overwrite=True)
    elif step == "analyse":
        import flowpost
        from flowpost.analysis.pipeline import save_analysis
        ds = flowpost.analyse(run_path, workers=1, progress=False)
        save_analysis(ds, work / "analysis.nc", force=True)
    elif step == "report":
        from flowpost.report import write_report
        write_report(run_path, work / "report", analysis=work / "analysis.nc", force=True,
                     allow_missing=True, workers=1)
wall = time.perf_counter() - t0
# pair each START with its END per thread, innermost first
stack, rows = [], defaultdict(lambda: {"signatures": 0, "seconds": 0.0, "self": 0.0})
for ts, ev in rec.buffer:
    if ev.is_start:
        stack.append([ts, ev, 0.0])
    else:
        start, sev, nested = stack.pop()
        d = sev.data["dispatcher"]
        name = f"{d.py_func.__module__}.{d.py_func.__qualname__}"
        took = ts - start
        rows[name]["signatures"] += 1
        rows[name]["seconds"] += took
        rows[name]["self"] += took - nested
        if stack:
            stack[-1][2] += took
print(json.dumps({"step": step, "wall_s": wall, "functions": rows}))
"""


def run_step(step: str, work: str, t_max: float, threads: int, cache: str | None = None) -> dict:
    env = dict(os.environ)
    env["NUMBA_CACHE_DIR"] = cache or tempfile.mkdtemp(prefix="numba-cold-")
    env["MPLBACKEND"] = "Agg"
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", CHILD, step, work, str(t_max), str(threads)],
                         capture_output=True, text=True, env=env, check=False)
    if out.returncode != 0:
        raise SystemExit(f"{step} failed:\n{out.stderr[-3000:]}")
    res = json.loads(out.stdout.strip().splitlines()[-1])
    res["process_s"] = time.perf_counter() - t0
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-max", type=float, default=0.02, help="simulated seconds (0.02)")
    ap.add_argument("--threads", type=int, default=2, help="engine threads (2)")
    ap.add_argument("--top", type=int, default=15, help="functions listed per step (15)")
    ap.add_argument("--json", default=None, help="write the tables here")
    ap.add_argument("--steps", default="simulate,analyse,report",
                    help="comma-separated steps, in the demo's order, from simulate on "
                         "(simulate,analyse,report)")
    ap.add_argument("--warmup", action="store_true",
                    help="first run the demo's kernel warm-up (python -m flowpost.commands._warmup) in a "
                         "cold cache, and give analyse and report that cache: what they still "
                         "compile is what the warm-up misses")
    args = ap.parse_args(argv)
    steps = [s for s in args.steps.split(",") if s]
    known = ("simulate", "analyse", "report")
    # Each step reads what the one before it wrote (the run, then its analysis).
    if not steps or any(s not in known for s in steps) or steps != list(known[:len(steps)]):
        ap.error(f"--steps: got {args.steps!r}; expected the first one, two or three of "
                 f"{','.join(known)} (each step reads what the one before it wrote)")
    load = os.getloadavg()[0]
    print(f"# load average at start: {load:.2f} on {os.cpu_count()} cores; cold Numba cache "
          f"per step; demo scenario to {args.t_max:g} s on {args.threads} thread(s)")
    results = []
    warm_cache = None
    if args.warmup:
        warm_cache = tempfile.mkdtemp(prefix="numba-warm-")
        env = dict(os.environ, NUMBA_CACHE_DIR=warm_cache, MPLBACKEND="Agg", NUMBA_NUM_THREADS="1")
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "flowpost.commands._warmup"], env=env, check=True)
        print(f"\n## warm-up (python -m flowpost.commands._warmup, cold cache): "
              f"{time.perf_counter() - t0:.1f} s")
    with tempfile.TemporaryDirectory() as work:
        for step in steps:
            res = run_step(step, work, args.t_max, args.threads,
                           cache=warm_cache if step != "simulate" else None)
            results.append(res)
            rows = res["functions"]
            total_self = sum(r["self"] for r in rows.values())
            sigs = sum(r["signatures"] for r in rows.values())
            print(f"\n## {step}: process {res['process_s']:.1f} s, step {res['wall_s']:.1f} s, "
                  f"compiling {total_self:.1f} s ({len(rows)} functions, {sigs} signatures)")
            print("| function | signatures | compile s | self s |\n| --- | ---: | ---: | ---: |")
            ranked = sorted(rows.items(), key=lambda kv: -kv[1]["self"])
            for name, r in ranked[:args.top]:
                print(f"| `{name}` | {r['signatures']} | {r['seconds']:.2f} | {r['self']:.2f} |")
            ours = {n: r for n, r in rows.items() if n.startswith("flowpost.")}
            print(f"of which the project's own functions: "
                  f"{sum(r['self'] for r in ours.values()):.1f} s ({len(ours)} functions)")
            many = [f"{n} ({r['signatures']})" for n, r in sorted(ours.items())
                    if r["signatures"] > 1]
            if many:
                print(f"more than one signature: {', '.join(many)}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"load": load, "t_max": args.t_max, "threads": args.threads,
                       "warmup": args.warmup, "steps": results}, f, indent=1)


if __name__ == "__main__":
    main()
