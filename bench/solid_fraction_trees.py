"""CPU time of ``flowpost.solid_fraction`` on 6,300 random bricks, for comparing two trees.

Input: ``make_brick_cloud(6300, seed=0)``, 50 neighbours, alpha 0.05; a warm-up call on 300
bricks compiles the kernels, then two timed calls. Prints the tree the code came from, the CPU
and wall seconds of each call and the mean fraction (equal between trees when the kernels agree).
Compare two trees by running it with each on ``PYTHONPATH``, in turns:

    PYTHONPATH=TREE NUMBA_NUM_THREADS=1 python bench/solid_fraction_trees.py
"""

from __future__ import annotations

import time

import numpy as np

import flowpost
from flowpost.data import make_brick_cloud
from flowpost.geometry.fraction import solid_fraction


def main():
    c = make_brick_cloud(6300, seed=0)
    solid_fraction(c.corners[:300], c.centres[:300], c.volume[:300], n_neighbors=50, alpha=0.05)
    out = []
    for _ in range(2):
        t, w = time.process_time(), time.perf_counter()
        s = solid_fraction(c.corners, c.centres, c.volume, n_neighbors=50, alpha=0.05)
        out.append((time.process_time() - t, time.perf_counter() - w))
    print(flowpost.__file__, "cpu s", [round(a, 2) for a, _ in out],
          "wall s", [round(b, 2) for _, b in out], "mean", repr(float(np.nanmean(s))))


if __name__ == "__main__":
    main()
