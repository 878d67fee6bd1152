"""What the block rule of the envelope issue could buy: two halves of a cloud, each grown by a halo
of alpha, triangulated at once in two threads, against the whole cloud in one.

Only the triangulations are timed (the exact kernel, ``flowpost.geometry.alpha._triangulate_exact``, which
releases the GIL), not the merging of the halves' tetrahedra into one shape, which a block
version of ``alpha_shape`` would add. Also prints how many flat tetrahedra (zero volume) the
whole cloud's triangulation holds: the block rule's locality argument covers the solid
tetrahedra, not these (bench/README.md).

    python bench/block_rule.py [--kind random|lattice] [--points 50400] [--alpha 0.05] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from appendix_a import envelope_cloud

from flowpost.geometry.alpha import _triangulate_exact


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kind", default="random", choices=("random", "lattice"))
    ap.add_argument("--points", type=int, default=50400)
    ap.add_argument("--alpha", type=float, default=0.05)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    pts = envelope_cloud(args.kind, args.points)
    alpha = args.alpha
    whole = _triangulate_exact(pts, alpha)
    print(f"{args.kind}, {len(pts)} points: {len(whole.simplices)} tetrahedra, "
          f"{int(whole.flat.sum())} flat ({int((whole.flat & (whole.radius < alpha)).sum())} "
          f"with R < alpha)")
    axis = int(np.argmax(np.ptp(pts, axis=0)))
    cut = float(np.median(pts[:, axis]))
    halves = [pts[pts[:, axis] < cut + alpha], pts[pts[:, axis] >= cut - alpha]]
    print(f"halves along axis {axis} at {cut:.3f} m with a halo of {alpha} m: "
          f"{len(halves[0])} and {len(halves[1])} points")
    with ThreadPoolExecutor(2) as pool:
        list(pool.map(lambda h: _triangulate_exact(h, alpha), halves))  # compiled, warm
        for turn in range(args.repeat):
            t0 = time.perf_counter()
            _triangulate_exact(pts, alpha)
            t1 = time.perf_counter()
            list(pool.map(lambda h: _triangulate_exact(h, alpha), halves))
            t2 = time.perf_counter()
            print(f"turn {turn + 1}: whole {t1 - t0:.3f} s, two halves in two threads "
                  f"{t2 - t1:.3f} s, ratio {(t1 - t0) / (t2 - t1):.2f}")


if __name__ == "__main__":
    main()
