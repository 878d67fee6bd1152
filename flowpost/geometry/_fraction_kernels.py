"""Numba kernels of the per-particle solid fraction (see :mod:`flowpost.geometry.fraction`).

Each particle needs the alpha-shape volume of a small cloud (the corners of it and its neighbours,
~400 points). Qhull takes ~5 ms for that, so the 6,300 particles of a frame would take ~30 s; the
Bowyer-Watson triangulation of :mod:`flowpost.geometry._delaunay_kernels` (the envelope's, exact
predicates behind semi-static filters) does it in a fraction of that and runs on every core
(``prange`` over particles, each with its own buffers, sized for a small cloud).

The points reach the kernel jittered by ~1e-9 of the particle size (see :mod:`flowpost.geometry.fraction`)
and shifted to local coordinates: cospherical input (a lattice, the 8 corners of a box) becomes
generic, so nearly every predicate is decided by its floating-point filter and the exact stages
that ties would need are seldom reached. A volume is insensitive to the jitter (relative change
~1e-9). A triangulation that fails (a buffer too small even when enlarged) is reported, so the
caller can redo that particle with Qhull.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from flowpost._config import JIT, JIT_PARALLEL
from flowpost.geometry._alpha_kernels import tetra_radius
from flowpost.geometry._delaunay_kernels import brio_order, delaunay

#: tetrahedra per point the buffers start with (Delaunay of random points: ~6.7), and
#: tetrahedra in one cavity: a neighbourhood's cloud is small, so are its buffers (the
#: triangulation's defaults are sized for a whole frame); a cloud that outgrows them is redone
#: once with buffers four times as large
TETS_PER_POINT = 10
CAVITY = 512


@njit(**JIT)
def alpha_volume(pts, alpha):
    """Volume of the alpha shape of pts (m, 3) (tetrahedra with circumradius < alpha).

    Returns (volume, ok); ok False when the triangulation failed (buffers too small, or its
    final check). ``alpha`` must be finite (the caller uses Qhull otherwise). Exact duplicates
    are inserted once (``merge = 0``): the caller has merged the shared corners already.
    """
    if pts.shape[0] < 4:
        return 0.0, True
    ordered = pts[brio_order(pts)]
    # int64 from the start: the module's constants would be typed Literal[int] and compile a
    # second ``delaunay`` (about 6 s of a cold analysis) beside the int64 one alpha.py calls.
    per_point = np.int64(TETS_PER_POINT)
    cavity = np.int64(CAVITY)
    p, tets, _nbr, _dup, status = delaunay(ordered, alpha, 0.0, per_point, cavity)
    if status == 1:
        # a full buffer: once more with four times the room
        p, tets, _nbr, _dup, status = delaunay(ordered, alpha, 0.0, 4 * per_point, 4 * cavity)
    if status != 0:
        return 0.0, False
    vol = 0.0
    for s in range(tets.shape[0]):
        a, b, c, d = tets[s, 0], tets[s, 1], tets[s, 2], tets[s, 3]
        if a < 4 or b < 4 or c < 4 or d < 4:
            continue
        six_v, r, flat = tetra_radius(p, a, b, c, d)
        if r < alpha and not flat:
            vol += abs(six_v) / 6.0
    return vol, True


@njit(**JIT_PARALLEL)
def neighbourhood_volumes(points, point_ids, neighbours, alpha):
    """Alpha-shape volume of each particle's neighbourhood.

    points (U, 3): distinct (jittered) corner positions; point_ids (N, V) int64: the row of
    ``points`` of each particle's corners; neighbours (N, k) int64: each particle and its k - 1
    nearest. Returns (volume (N,), ok (N,) bool).
    """
    n = neighbours.shape[0]
    volume = np.zeros(n)
    ok = np.zeros(n, dtype=np.bool_)
    for i in prange(n):
        ids = point_ids[neighbours[i]].ravel()
        ids = np.unique(ids)  # neighbours share corners where they touch
        pts = np.empty((ids.shape[0], 3))
        # local coordinates: the predicates' rounding then scales with the neighbourhood's size
        for k in range(ids.shape[0]):
            for d in range(3):
                pts[k, d] = points[ids[k], d] - points[ids[0], d]
        volume[i], ok[i] = alpha_volume(pts, alpha)
    return volume, ok
