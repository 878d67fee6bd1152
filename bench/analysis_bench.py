"""Benchmark of ``flowpost analyse`` on a run of the paper's size (6,300 bricks, 200 frames).

Usage::

    python bench/analysis_bench.py [--run RUN.h5] [--frames 200] [--particles 6300]
                                   [--workers N] [--fields 6]

Without ``--run`` a synthetic run file is written with :func:`flowpost.data.make_run_file`
(seed 0) in a temporary folder. The command ``flowpost analyse`` is then timed in a subprocess,
as a user runs it; the target is at most 5 minutes on a 2-core machine.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import subprocess
import sys
import tempfile
import time


def _children_cpu() -> float:
    """User + system CPU seconds of the finished child processes (and theirs)."""
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", help="an existing run file (default: a synthetic one)")
    p.add_argument("--frames", type=int, default=200)
    p.add_argument("--particles", type=int, default=6300)
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--fields", type=int, default=6)
    args = p.parse_args(argv)
    ncpu = min(os.cpu_count() or 1, args.workers or os.cpu_count() or 1)

    with tempfile.TemporaryDirectory() as tmp:
        if args.run:
            run = pathlib.Path(args.run)
        else:
            from flowpost.data import make_run_file

            run = pathlib.Path(tmp) / "bench.h5"
            t0 = time.perf_counter()
            make_run_file(run, n_frames=args.frames, n_particles=args.particles, seed=0)
            print(f"wrote synthetic {run.name}: {args.frames} frames x {args.particles} bricks "
                  f"in {time.perf_counter() - t0:.1f} s ({run.stat().st_size / 2**20:.0f} MiB)")
        out = pathlib.Path(tmp) / "analysis.nc"
        cmd = [sys.executable, "-m", "flowpost.cli", "analyse", str(run), "-o", str(out),
               "--fields", str(args.fields)]
        if args.workers:
            cmd += ["--workers", str(args.workers)]
        t0 = time.perf_counter()
        cpu0 = _children_cpu()
        result = subprocess.run(cmd, capture_output=True, text=True)
        elapsed = time.perf_counter() - t0
        cpu = _children_cpu() - cpu0
        if result.returncode:
            print(result.stderr, file=sys.stderr)
            return result.returncode
        print(result.stdout.strip())
        print(f"flowpost analyse: {elapsed:.1f} s wall ({os.cpu_count()} CPUs, "
              f"workers {args.workers or 'default'}, {args.fields} field times); "
              f"target <= 300 s: {'met' if elapsed <= 300 else 'NOT met'}")
        # the machine is shared: CPU time / cores is what an idle machine would take
        print(f"CPU time of the command and its workers: {cpu:.1f} s (= {cpu / ncpu:.1f} s on "
              f"{ncpu} idle cores); load average at the end {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
