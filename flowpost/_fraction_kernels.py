"""Numba kernels of the per-particle solid fraction (see :mod:`flowpost.fraction`).

Each particle needs the alpha-shape volume of a small cloud (the corners of it and its neighbours,
~400 points). Qhull takes ~5 ms for that, so the 6,300 particles of a frame would take ~30 s; a
compact Bowyer-Watson Delaunay triangulation specialised to 3-D does it in a fraction of that and
runs on every core (``prange`` over particles, each with its own buffers).

Robustness: the points reach the kernel jittered by ~1e-9 of the particle size (see
:mod:`flowpost.fraction`) and are shifted to local coordinates, so cospherical input (a lattice,
the 8 corners of a box) becomes generic while every predicate (orientation and in-sphere
determinants) keeps a margin far above rounding. A volume is insensitive to the jitter (relative
change ~1e-9). Each triangulation is
checked (every tetrahedron positively oriented, volumes summing to the enclosing tetrahedron's);
one that fails is reported so the caller can redo that particle with Qhull.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from flowpost._alpha_kernels import orient, tetra_radius
from flowpost._config import JIT, JIT_PARALLEL
from flowpost._delaunay_kernels import brio_order

#: tetrahedra per point the buffers allow for (Delaunay of random points: ~6.5)
TETS_PER_POINT = 12


@njit(**JIT)
def _det3(ax, ay, az, bx, by, bz, cx, cy, cz):
    return ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx)


@njit(**JIT)
def _insphere(p, a, b, c, d, e):
    """> 0 when point e is inside the circumsphere of the positively oriented (a, b, c, d)."""
    ax = p[a, 0] - p[e, 0]
    ay = p[a, 1] - p[e, 1]
    az = p[a, 2] - p[e, 2]
    bx = p[b, 0] - p[e, 0]
    by = p[b, 1] - p[e, 1]
    bz = p[b, 2] - p[e, 2]
    cx = p[c, 0] - p[e, 0]
    cy = p[c, 1] - p[e, 1]
    cz = p[c, 2] - p[e, 2]
    dx = p[d, 0] - p[e, 0]
    dy = p[d, 1] - p[e, 1]
    dz = p[d, 2] - p[e, 2]
    al = ax * ax + ay * ay + az * az
    bl = bx * bx + by * by + bz * bz
    cl = cx * cx + cy * cy + cz * cz
    dl = dx * dx + dy * dy + dz * dz
    # 4x4 determinant [x y z |.|^2] expanded along the last column
    det = (
        -al * _det3(bx, by, bz, cx, cy, cz, dx, dy, dz)
        + bl * _det3(ax, ay, az, cx, cy, cz, dx, dy, dz)
        - cl * _det3(ax, ay, az, bx, by, bz, dx, dy, dz)
        + dl * _det3(ax, ay, az, bx, by, bz, cx, cy, cz)
    )
    # with det(b - a, c - a, d - a) > 0 this determinant is negative for e inside
    return -det


@njit(**JIT)
def delaunay(pts, reach=0.0):
    """Bowyer-Watson Delaunay triangulation of pts (m, 3) inside an enclosing tetrahedron.

    The enclosing tetrahedron's vertices are placed ``big = max(10 size, 2 reach + size)`` from
    the points' bounding box (size: its largest side), i.e. more than ``2 reach`` from every
    point. A sphere of radius < reach through points of pts lies within 2 reach of them, so it
    cannot hold those vertices: every Delaunay tetrahedron of pts with circumradius < reach is
    in the result. Keeping the vertices near (rather than, say, 100 sizes away) keeps the
    rounding of the predicates that involve them small.

    Returns (p, tets, count, ok): p (m + 4, 3) the enclosing tetrahedron's 4 vertices followed
    by pts (so point k of pts is row k + 4), tets (cap, 4) of which the first ``count`` rows are
    the triangulation's tetrahedra (positively oriented; those with a vertex < 4 touch the
    enclosing tetrahedron), and ok False when the buffers overflowed or a check failed.
    """
    m = pts.shape[0]
    n = m + 4
    p = np.empty((n, 3))
    lo = np.empty(3)
    hi = np.empty(3)
    for k in range(3):
        lo[k] = pts[:, k].min()
        hi[k] = pts[:, k].max()
    size = max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1e-300)
    big = max(10.0 * size, 2.0 * reach + size)
    for k in range(3):
        c = 0.5 * (lo[k] + hi[k])
        p[0, k] = c
        p[1, k] = c
        p[2, k] = c
        p[3, k] = c
    # a regular-ish tetrahedron of edge ~ 3 big around the box
    p[0, 0] += big
    p[0, 1] += big
    p[0, 2] += big
    p[1, 0] += big
    p[1, 1] -= big
    p[1, 2] -= big
    p[2, 0] -= big
    p[2, 1] += big
    p[2, 2] -= big
    p[3, 0] -= big
    p[3, 1] -= big
    p[3, 2] += big
    p[4:] = pts
    cap = TETS_PER_POINT * n + 64
    tets = np.empty((cap, 4), dtype=np.int64)
    nbr = np.empty((cap, 4), dtype=np.int64)
    alive = np.zeros(cap, dtype=np.bool_)
    stamp = np.zeros(cap, dtype=np.int64)  # = insertion id: tested this insertion
    incav = np.zeros(cap, dtype=np.bool_)
    free = np.empty(cap, dtype=np.int64)
    n_free = 0
    used = 1
    if orient(p, 0, 1, 2, 3) > 0:
        tets[0, 0], tets[0, 1], tets[0, 2], tets[0, 3] = 0, 1, 2, 3
    else:
        tets[0, 0], tets[0, 1], tets[0, 2], tets[0, 3] = 0, 2, 1, 3
    nbr[0, :] = -1
    alive[0] = True
    cav = np.empty(cap, dtype=np.int64)
    bface_t = np.empty(cap, dtype=np.int64)  # cavity tetrahedron of each boundary face
    bface_i = np.empty(cap, dtype=np.int64)  # its vertex opposite the face
    bf_out = np.empty(cap, dtype=np.int64)
    bf_j = np.empty(cap, dtype=np.int64)
    bf_v = np.empty((cap, 4), dtype=np.int64)
    table_size = 1
    while table_size < 16 * n:
        table_size *= 2
    table_stamp = np.full(table_size, -1, dtype=np.int64)
    table_key = np.empty(table_size, dtype=np.int64)
    table_t = np.empty(table_size, dtype=np.int64)
    table_q = np.empty(table_size, dtype=np.int64)
    last = 0
    rnd = np.uint32(2463534242)
    for v in range(4, n):
        # --- locate: stochastic visibility walk from the last tetrahedron made (the random first
        # face breaks the cycles a fixed order can fall into where predicates are near zero)
        t = last
        steps = 0
        while True:
            moved = False
            rnd ^= rnd << np.uint32(13)
            rnd ^= rnd >> np.uint32(17)
            rnd ^= rnd << np.uint32(5)
            first = np.int64(rnd & np.uint32(3))
            for r in range(4):
                i = (r + first) & 3
                a, b, c, d = tets[t, 0], tets[t, 1], tets[t, 2], tets[t, 3]
                if i == 0:
                    o = orient(p, v, b, c, d)
                elif i == 1:
                    o = orient(p, a, v, c, d)
                elif i == 2:
                    o = orient(p, a, b, v, d)
                else:
                    o = orient(p, a, b, c, v)
                if o < 0.0:
                    t = nbr[t, i]
                    moved = True
                    break
            steps += 1
            if not moved or t < 0 or steps > 4 * cap:
                break
        if t < 0 or steps > 4 * cap:
            return p, tets, 0, False
        # --- cavity: tetrahedra whose circumsphere holds v, grown from t through faces
        n_cav = 1
        cav[0] = t
        stamp[t] = v
        incav[t] = True
        n_b = 0
        head = 0
        while head < n_cav:
            s = cav[head]
            head += 1
            for i in range(4):
                u = nbr[s, i]
                if u >= 0 and stamp[u] != v:
                    stamp[u] = v
                    incav[u] = (
                        _insphere(p, tets[u, 0], tets[u, 1], tets[u, 2], tets[u, 3], v) > 0.0
                    )
                    if incav[u]:
                        cav[n_cav] = u
                        n_cav += 1
                if u < 0 or not incav[u]:
                    bface_t[n_b] = s
                    bface_i[n_b] = i
                    n_b += 1
        # --- star the cavity from v: one tetrahedron per boundary face; everything needed is
        # read before a cavity slot is reused
        for k in range(n_b):
            s = bface_t[k]
            i = bface_i[k]
            out = nbr[s, i]
            bf_out[k] = out
            bf_j[k] = -1
            if out >= 0:
                for j in range(4):
                    if nbr[out, j] == s:
                        bf_j[k] = j
            for j in range(4):
                bf_v[k, j] = tets[s, j] if j != i else v
        for k in range(n_cav):
            alive[cav[k]] = False
            free[n_free] = cav[k]
            n_free += 1
        if n_b > n_free + (cap - used) or 4 * n_b > table_size:
            return p, tets, 0, False
        for k in range(n_b):
            if n_free > 0:
                n_free -= 1
                w = free[n_free]
            else:
                w = used
                used += 1
            i = bface_i[k]
            for j in range(4):
                tets[w, j] = bf_v[k, j]
                nbr[w, j] = -1
            nbr[w, i] = bf_out[k]
            if bf_out[k] >= 0:
                nbr[bf_out[k], bf_j[k]] = w
            alive[w] = True
            stamp[w] = v
            incav[w] = False
            if orient(p, tets[w, 0], tets[w, 1], tets[w, 2], tets[w, 3]) <= 0.0:
                return p, tets, 0, False
            # faces through v: keyed by their edge away from v, matched by an open hash table
            for q in range(4):
                if q == i:
                    continue
                e0 = -1
                e1 = -1
                for j in range(4):
                    if j != i and j != q:
                        if e0 < 0:
                            e0 = tets[w, j]
                        else:
                            e1 = tets[w, j]
                lo_e = min(e0, e1)
                hi_e = max(e0, e1)
                key = lo_e * n + hi_e
                h = (key * 2654435761) & (table_size - 1)
                while True:
                    if table_stamp[h] != v:
                        table_stamp[h] = v
                        table_key[h] = key
                        table_t[h] = w
                        table_q[h] = q
                        break
                    if table_key[h] == key:
                        w2 = table_t[h]
                        nbr[w, q] = w2
                        nbr[w2, table_q[h]] = w
                        break
                    h = (h + 1) & (table_size - 1)
            last = w
    # --- compact and check: positive volumes summing to the enclosing tetrahedron's
    count = 0
    total = 0.0
    for s in range(used):
        if alive[s]:
            o = orient(p, tets[s, 0], tets[s, 1], tets[s, 2], tets[s, 3])
            if o <= 0.0:
                return p, tets, 0, False
            total += o
            tets[count] = tets[s]
            count += 1
    whole = abs(orient(p, 0, 1, 2, 3))
    ok = abs(total - whole) <= 1e-9 * whole
    return p, tets, count, ok


@njit(**JIT)
def alpha_volume(pts, alpha):
    """Volume of the alpha shape of pts (m, 3) (tetrahedra with circumradius < alpha).

    Returns (volume, ok); ok False when the triangulation failed its checks. ``alpha`` must be
    finite (the caller uses Qhull otherwise).
    """
    if pts.shape[0] < 4:
        return 0.0, True
    p, tets, count, ok = delaunay(pts[brio_order(pts)], alpha)
    if not ok:
        return 0.0, False
    vol = 0.0
    for s in range(count):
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
