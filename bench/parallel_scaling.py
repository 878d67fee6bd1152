"""Whether this machine's CPUs scale: a pure-arithmetic Numba ``prange`` loop on 1 and 2 threads.

Two hardware threads of one core (SMT) run such a loop about 1.2-1.4 times faster than one
thread; two cores about 2 times. The engine's own speed-up on 2 threads (bench/README.md,
"Engine beside other work") is read against this one. Turns alternate; the wall and CPU time of
each are printed (a machine shared with other work moves the wall time: read the best turn).

    python bench/parallel_scaling.py [--turns 3]
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np
from numba import njit, prange


@njit(parallel=True, cache=False)
def work(n, reps):
    """``n`` independent chains of ``reps`` multiply-adds: no memory traffic, no shared data."""
    out = np.zeros(n)
    for i in prange(n):
        x = 1.0 + i * 1e-9
        for _ in range(reps):
            x = x * 1.0000001 + 1e-9
            x = x - 1e-9 * x * x
        out[i] = x
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--turns", type=int, default=3)
    args = ap.parse_args(argv)
    work(16, 10)                      # compile
    threads = [t for t in (1, 2) if t <= numba.config.NUMBA_NUM_THREADS]
    best = {}
    for _ in range(args.turns):
        for t in threads:
            numba.set_num_threads(t)
            w0, c0 = time.perf_counter(), time.process_time()
            work(2048, 200_000)
            wall, cpu = time.perf_counter() - w0, time.process_time() - c0
            best[t] = min(best.get(t, wall), wall)
            print(f"{t} thread(s): {wall:.3f} s wall, {cpu:.3f} s CPU")
    if len(best) == 2:
        print(f"best speed-up on 2 threads: {best[1] / best[2]:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
