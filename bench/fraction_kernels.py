"""Why the solid fraction jitters its corners: the one Bowyer-Watson kernel on jittered and on
exact input.

The per-particle solid fraction (A3, ``flowpost.geometry.fraction``) triangulates one small cloud per
particle (the corners of it and its 50 neighbours, about 400 points) with the Bowyer-Watson
kernel of ``flowpost.geometry._delaunay_kernels`` (the envelope's), on corners merged and jittered by
1e-9 of the brick size (``neighbourhood_volumes``). This bench runs, in turns in one process,
that and the same loop on the merged corners without jitter, where every brick's 8 cospherical
corners reach the exact in-sphere stages. It prints the wall time of each (median of
``--repeat`` turns, all threads), their ratio and the largest relative difference of the
volumes. Input: ``make_brick_cloud(N, seed=0)`` at the paper's density (the release box scaled
by (N / 6300)^(1/3)), 50 neighbours. Run from the repository root:

    python bench/fraction_kernels.py [--bricks 2000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit, prange

from flowpost.data import make_brick_cloud
from flowpost.geometry import _delaunay_kernels as dk
from flowpost.geometry import _fraction_kernels as fk
from flowpost.geometry._alpha_kernels import tetra_radius
from flowpost.geometry.alpha import MERGE_TOL
from flowpost.geometry.fraction import _merged, _merged_jittered, neighbourhoods


@njit(cache=True)
def _exact_volume(pts, alpha, merge):
    """fk.alpha_volume on the input as given, with a merge distance (the unjittered case)."""
    if pts.shape[0] < 4:
        return 0.0, True
    p, tets, _nbr, _dup, status = dk.delaunay(pts[dk.brio_order(pts)], alpha, merge, 10, 512)
    if status != 0:
        return 0.0, False
    vol = 0.0
    for s in range(tets.shape[0]):
        a, b, c, d = tets[s, 0], tets[s, 1], tets[s, 2], tets[s, 3]
        if a >= 4 and b >= 4 and c >= 4 and d >= 4:
            six_v, r, flat = tetra_radius(p, a, b, c, d)
            if r < alpha and not flat:
                vol += abs(six_v) / 6.0
    return vol, True


@njit(parallel=True, cache=True)
def _exact_volumes(points, point_ids, neighbours, alpha, merge):
    """fk.neighbourhood_volumes' loop around :func:`_exact_volume`."""
    n = neighbours.shape[0]
    volume = np.zeros(n)
    ok = np.zeros(n, dtype=np.bool_)
    for i in prange(n):
        ids = np.unique(point_ids[neighbours[i]].ravel())
        pts = np.empty((ids.shape[0], 3))
        for k in range(ids.shape[0]):
            for d in range(3):
                pts[k, d] = points[ids[k], d] - points[ids[0], d]
        volume[i], ok[i] = _exact_volume(pts, alpha, merge)
    return volume, ok


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bricks", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    scale = (args.bricks / 6300) ** (1 / 3)
    cloud = make_brick_cloud(args.bricks, region=((0, 0.4 * scale), (0, 0.2 * scale),
                                                  (0, 0.6 * scale)), seed=0)
    corners, alpha = cloud.corners, 0.05
    nb = neighbourhoods(cloud.centres, 50)
    jittered, ids = _merged_jittered(corners)
    # the exact kernel needs no jitter: the same merged corners, unperturbed
    merged, merged_ids, _scale = _merged(corners)
    flat = corners.reshape(-1, 3)
    merge = MERGE_TOL * float(np.abs(flat).max())
    fk.neighbourhood_volumes(jittered, ids, nb[:50], alpha)  # compile
    _exact_volumes(merged, merged_ids, nb[:50], alpha, merge)
    t_float, t_exact = [], []
    for _ in range(args.repeat):
        t = time.perf_counter()
        v_float, ok_float = fk.neighbourhood_volumes(jittered, ids, nb, alpha)
        t_float.append(time.perf_counter() - t)
        t = time.perf_counter()
        v_exact, ok_exact = _exact_volumes(merged, merged_ids, nb, alpha, merge)
        t_exact.append(time.perf_counter() - t)
    both = ok_float & ok_exact & (v_float > 0)
    diff = float(np.max(np.abs(v_exact[both] - v_float[both]) / v_float[both]))
    print(f"{len(nb)} neighbourhoods of {nb.shape[1]} bricks, {len(merged)} distinct corners")
    print(f"jittered: {np.median(t_float):.3f} s (ok {ok_float.mean():.4f})")
    print(f"unjittered: {np.median(t_exact):.3f} s (ok {ok_exact.mean():.4f})")
    print(f"unjittered / jittered: {np.median(t_exact) / np.median(t_float):.2f}")
    print(f"largest relative volume difference: {diff:.1e}")


if __name__ == "__main__":
    main()
