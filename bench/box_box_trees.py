"""The narrow phase of two trees on the same random pairs: do they give the same sub-contacts?

Run once per tree, each with ``PYTHONPATH`` set to it, then compare the two files::

    PYTHONPATH=OLD_TREE python bench/box_box_trees.py old.npz
    PYTHONPATH=NEW_TREE python bench/box_box_trees.py new.npz
    python bench/box_box_trees.py --compare old.npz new.npz

Input: ``--pairs`` (4,000) pairs of Table 1's bricks (one shape), B's centre drawn N(0, 12 mm)
per axis around A's, orientations uniform, every fifth pair with B turned as A (parallel
faces), seed 7. Each pair's count, feature ids and whole ``cb`` rows are kept; the comparison
is ``np.array_equal`` (bit for bit). Works with the engine as ``flowpost.engine`` and, for trees
from before issue 32, as the top-level ``engine`` (``box_box`` then in ``_contact_kernels``).
"""

from __future__ import annotations

import argparse

import numpy as np


def _kernels():
    try:
        from flowpost.core import quaternion as quat
        from flowpost.engine.dem._box_box_kernels import K, box_box
        from flowpost.engine.dem._geometry_kernels import CB_COLS, SCRATCH_ROWS
    except ImportError:             # a tree from before issue 32
        from engine._contact_kernels import K, box_box
        from engine._geometry_kernels import CB_COLS, SCRATCH_ROWS

        from flowpost import quaternion as quat
    return quat, K, box_box, CB_COLS, SCRATCH_ROWS


def run(out, pairs=4000, seed=7):
    quat, K, box_box, CB_COLS, SCRATCH_ROWS = _kernels()
    rng = np.random.default_rng(seed)
    half = np.array([[0.0145, 0.0035, 0.0065]] * 2)
    rad = np.array([0.001, 0.001])
    m_all = np.zeros(pairs, np.int64)
    cf_all = np.zeros((pairs, K), np.int64)
    cb_all = np.zeros((pairs, K, CB_COLS))
    for n in range(pairs):
        pos = np.zeros((2, 3))
        pos[1] = rng.normal(0.0, 0.012, 3)
        q = rng.normal(size=(2, 4))
        q /= np.linalg.norm(q, axis=1)[:, None]
        if n % 5 == 0:
            q[1] = q[0]
        rot = np.stack([quat.to_matrix(x) for x in q])
        sc = np.zeros((SCRATCH_ROWS, 7))
        cf = np.full(K, -1, np.int64)
        cb = np.zeros((K, CB_COLS))
        m_all[n] = box_box(0, 1, pos, rot, 0, 1, half, rad, sc, cf, cb)
        cf_all[n], cb_all[n] = cf, cb
    np.savez(out, m=m_all, cf=cf_all, cb=cb_all)
    kept = np.minimum(m_all, K)
    feats = np.concatenate([cf_all[n, :kept[n]] for n in range(pairs)])
    print(f"{out}: {int((m_all > 0).sum())} of {pairs} pairs touching; sub-contacts: "
          f"{int((feats >= 16).sum())} edge-edge, {int(((feats >= 8) & (feats < 16)).sum())} "
          f"B-vertex, {int((cb_all[:, :, 13] > 0).sum())} with a secondary normal")


def compare(a, b) -> int:
    x, y = np.load(a), np.load(b)
    same = {k: bool(np.array_equal(x[k], y[k])) for k in ("m", "cf", "cb")}
    print(" ".join(f"{k} equal: {v}" for k, v in same.items()))
    return 0 if all(same.values()) else 1


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+", help="OUT.npz, or with --compare two of them")
    ap.add_argument("--compare", action="store_true")
    ap.add_argument("--pairs", type=int, default=4000)
    args = ap.parse_args(argv)
    if args.compare:
        return compare(*args.files)
    run(args.files[0], args.pairs)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
