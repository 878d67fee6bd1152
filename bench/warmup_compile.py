"""Compile time of the demo's kernel warm-up child, per jitted function (issue 30).

Runs :func:`flowpost.commands._warmup.warm_kernels` (``force=True``) in this process with Numba's compile
events recorded, and prints its wall time, the compile seconds summed over functions ("self":
without the functions compiled inside each), per module, and the 40 largest. Give it an empty
cache and one thread, as the demo gives its child::

    NUMBA_CACHE_DIR=$(mktemp -d) NUMBA_NUM_THREADS=1 MPLBACKEND=Agg python bench/warmup_compile.py [OUT.json]

With ``NUMBA_OPT=1`` in front it measures LLVM's lower optimisation level (bench/README.md).
"""

from __future__ import annotations

import json
import sys
import time
from collections import defaultdict

from numba.core import event

import flowpost.commands._warmup as warmup


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    t0 = time.perf_counter()
    with event.install_recorder("numba:compile") as rec:
        warmup.warm_kernels(force=True)
    wall = time.perf_counter() - t0
    # pair each START with its END, innermost first (as bench/compile_bench.py does)
    stack, rows = [], defaultdict(lambda: {"signatures": 0, "seconds": 0.0, "self": 0.0})
    for ts, ev in rec.buffer:
        if ev.is_start:
            stack.append([ts, ev, 0.0])
            continue
        start, sev, nested = stack.pop()
        d = sev.data["dispatcher"]
        name = f"{d.py_func.__module__}.{d.py_func.__qualname__}"
        took = ts - start
        rows[name]["signatures"] += 1
        rows[name]["seconds"] += took
        rows[name]["self"] += took - nested
        if stack:
            stack[-1][2] += took
    total = sum(r["self"] for r in rows.values())
    own = sum(r["self"] for n, r in rows.items() if n.startswith("flowpost"))
    print(f"wall {wall:.1f} s, compiling {total:.1f} s ({own:.1f} s the project's own), "
          f"{len(rows)} functions")
    by_module = defaultdict(float)
    for name, r in rows.items():
        by_module[name.rsplit(".", 1)[0]] += r["self"]
    for module, sec in sorted(by_module.items(), key=lambda kv: -kv[1])[:15]:
        print(f"  {sec:6.1f} s  {module}")
    for name, r in sorted(rows.items(), key=lambda kv: -kv[1]["self"])[:40]:
        print(f"{r['self']:6.2f} {r['seconds']:6.2f} {r['signatures']:2d} {name}")
    if argv:
        with open(argv[0], "w") as f:
            json.dump({"wall_s": wall, "functions": rows}, f, indent=1)


if __name__ == "__main__":
    main()
