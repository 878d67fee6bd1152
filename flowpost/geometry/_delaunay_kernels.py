"""Numba Delaunay triangulation of a whole cloud, exact (see :mod:`flowpost.geometry.alpha`).

Bowyer-Watson insertion (Bowyer 1981, Watson 1981) inside an enclosing tetrahedron, points in a
biased randomised order (:func:`brio_order`), each located by a
stochastic visibility walk from the last tetrahedron made. Every decision is an exact predicate
(:mod:`flowpost.geometry._predicates_kernels`): orientations in the walk, the perturbed in-sphere test for
the cavity, so cospherical input (a lattice, the 8 corners of every brick) needs no jitter and
the result is one Delaunay triangulation of the input doubles as given.

Conventions: ``p`` holds the 4 enclosing vertices in rows 0-3 and the inserted points from row 4;
every tetrahedron is positively oriented (det(b - a, c - a, d - a) > 0); ``nbr[t, i]`` is the
tetrahedron across the face opposite vertex i, -1 on the enclosing tetrahedron's faces (during
the insertion both live in one record a tetrahedron, ``tn[t, :4]`` and ``tn[t, 4:]``). A point
equal to a vertex already inserted is not inserted (``dup[k]`` names that vertex). Serial: one
triangulation per call; callers run several in threads (the kernel releases the GIL).

Speed: every predicate is first the semi-static filter (``orient_filter``, ``insphere_filter``),
which the compiler inlines into the loops; only the values it leaves call the full predicate,
whose size keeps it a function call. This kernel first called the full predicate for every
test; the inlined filters made the envelope about 1.4 times faster (bench/README.md).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from flowpost._config import JIT, JIT_PARALLEL
from flowpost.geometry._alpha_kernels import morton_codes, tetra_radius
from flowpost.geometry._predicates_kernels import (
    WORKSPACE,
    insphere_filter,
    insphere_sos,
    orient,
    orient_filter,
)

#: tetrahedra per point the buffers start with (Delaunay of random points: ~6.7)
TETS_PER_POINT = 10


@njit(**JIT)
def _enclose(pts, reach):
    """Rows 0-3: a tetrahedron whose vertices are more than 2 reach + size from every point."""
    m = pts.shape[0]
    p = np.empty((m + 4, 3))
    lo = np.empty(3)
    hi = np.empty(3)
    for k in range(3):
        lo[k] = pts[:, k].min()
        hi[k] = pts[:, k].max()
    size = max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1e-300)
    big = max(10.0 * size, 2.0 * reach + 2.0 * size)
    signs = np.array([[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]])
    for j in range(4):
        for k in range(3):
            p[j, k] = 0.5 * (lo[k] + hi[k]) + signs[j, k] * big
    p[4:] = pts
    return p


@njit(**JIT)
def delaunay(pts, reach, merge, tets_per_point=TETS_PER_POINT, buf=4096):
    """Delaunay triangulation of pts (m, 3) in the order given, inside an enclosing tetrahedron.

    The enclosing vertices lie more than ``2 reach`` from every point, so every Delaunay
    tetrahedron of pts with circumradius < reach is in the result (its circumball, of diameter
    < 2 reach, touches a point of pts and so cannot hold an enclosing vertex).

    A point within ``merge`` (m) of a vertex of the tetrahedron that holds it is not inserted:
    the copies of one corner that neighbouring bricks compute with different roundings would
    otherwise make needle tetrahedra of edge ~1e-17 m (``merge = 0``: exact duplicates only).

    Returns (p (m + 4, 3), tets (K, 4), nbr (K, 4), dup (m,) int64, status): tets and nbr
    compacted; ``dup[k]`` is -1 for an inserted point, else the row of ``p`` it was merged into;
    status 0 on success, 1 when a buffer overflowed (``tets_per_point`` tetrahedra per point,
    ``buf`` tetrahedra in a cavity: call again with larger ones), 2 when a check failed (a walk
    lost, a tetrahedron not positively oriented: cannot happen with exact predicates; kept as a
    guard). Buffers are fixed during the call: arrays reallocated in the loop would slow it by a
    third.
    """
    m = pts.shape[0]
    n = m + 4
    p = _enclose(pts, reach)
    dup = np.full(m, -1, dtype=np.int64)
    merge2 = merge * merge
    cap = tets_per_point * n + 64
    # tn[t, :4] the vertices of tetrahedron t, tn[t, 4:] its neighbours: one 32-byte record a
    # tetrahedron (int32: half the memory traffic; one cache line where two arrays take two)
    tn = np.empty((cap, 8), dtype=np.int32)
    alive = np.zeros(cap, dtype=np.bool_)
    # mark[t]: 2 v + 1 once t is found in point v's cavity, 2 v once found outside it (v only
    # grows, so anything below 2 v is untested for v)
    mark = np.zeros(cap, dtype=np.int32)
    free = np.empty(cap, dtype=np.int64)
    n_free = 0
    used = 1
    ws = np.zeros(WORKSPACE)
    if orient(p, 0, 1, 2, 3, ws) > 0:
        tn[0, 0], tn[0, 1], tn[0, 2], tn[0, 3] = 0, 1, 2, 3
    else:
        tn[0, 0], tn[0, 1], tn[0, 2], tn[0, 3] = 0, 2, 1, 3
    tn[0, 4:] = -1
    alive[0] = True
    cav = np.empty(buf, dtype=np.int64)
    bface_t = np.empty(buf, dtype=np.int64)
    bface_i = np.empty(buf, dtype=np.int64)
    bf_out = np.empty(buf, dtype=np.int64)
    bf_j = np.empty(buf, dtype=np.int64)
    bf_v = np.empty((buf, 4), dtype=np.int64)
    table_size = 16
    while table_size < 8 * buf:
        table_size *= 2
    table_stamp = np.full(table_size, -1, dtype=np.int64)
    table_key = np.empty(table_size, dtype=np.int64)
    table_t = np.empty(table_size, dtype=np.int64)
    table_q = np.empty(table_size, dtype=np.int64)
    empty = np.empty((0, 4), dtype=np.int64)
    last = 0
    rnd = np.uint32(2463534242)
    for v in range(4, n):
        # --- locate: visibility walk with exact orientations; the random first face breaks the
        # cycles a fixed order can fall into (Devillers, Pion & Teillaud 2002)
        t = last
        steps = 0
        while True:
            moved = False
            rnd ^= rnd << np.uint32(13)
            rnd ^= rnd >> np.uint32(17)
            rnd ^= rnd << np.uint32(5)
            first = np.int64(rnd & np.uint32(3))
            a, b, c, d = tn[t, 0], tn[t, 1], tn[t, 2], tn[t, 3]
            for r in range(4):
                i = (r + first) & 3
                if i == 0:
                    o = orient_filter(p, v, b, c, d)
                    if o == 0:
                        o = orient(p, v, b, c, d, ws)
                elif i == 1:
                    o = orient_filter(p, a, v, c, d)
                    if o == 0:
                        o = orient(p, a, v, c, d, ws)
                elif i == 2:
                    o = orient_filter(p, a, b, v, d)
                    if o == 0:
                        o = orient(p, a, b, v, d, ws)
                else:
                    o = orient_filter(p, a, b, c, v)
                    if o == 0:
                        o = orient(p, a, b, c, v, ws)
                if o == 2:
                    return p, empty, empty, dup, 2
                if o < 0:
                    t = tn[t, 4 + i]
                    moved = True
                    break
            steps += 1
            if not moved or t < 0 or steps > 4 * cap:
                break
        if t < 0 or steps > 4 * cap:
            return p, empty, empty, dup, 2
        # a point on (within merge of) a vertex of the tetrahedron holding it is a duplicate
        is_dup = False
        for j in range(4):
            w = tn[t, j]
            dx = p[w, 0] - p[v, 0]
            dy = p[w, 1] - p[v, 1]
            dz = p[w, 2] - p[v, 2]
            if w >= 4 and dx * dx + dy * dy + dz * dz <= merge2:
                dup[v - 4] = w
                is_dup = True
        if is_dup:
            continue
        if insphere_sos(p, tn[t, 0], tn[t, 1], tn[t, 2], tn[t, 3], v, ws) != 1:
            return p, empty, empty, dup, 2
        # --- cavity: tetrahedra whose (perturbed) circumsphere holds v, grown through faces
        n_cav = 1
        cav[0] = t
        mark[t] = 2 * v + 1
        n_b = 0
        head = 0
        while head < n_cav:
            s = cav[head]
            head += 1
            for i in range(4):
                u = tn[s, 4 + i]
                if u >= 0 and mark[u] < 2 * v:
                    a, b, c, d = tn[u, 0], tn[u, 1], tn[u, 2], tn[u, 3]
                    side = insphere_filter(p, a, b, c, d, v)
                    if side == 0:
                        side = insphere_sos(p, a, b, c, d, v, ws)
                    if side == 2:
                        return p, empty, empty, dup, 2
                    mark[u] = 2 * v + 1 if side > 0 else 2 * v
                    if side > 0:
                        if n_cav >= buf:
                            return p, empty, empty, dup, 1
                        cav[n_cav] = u
                        n_cav += 1
                if u < 0 or mark[u] != 2 * v + 1:
                    if n_b >= buf:
                        return p, empty, empty, dup, 1
                    bface_t[n_b] = s
                    bface_i[n_b] = i
                    n_b += 1
        # --- star the cavity from v: one tetrahedron per boundary face; everything needed is
        # read before a cavity slot is reused
        for k in range(n_b):
            s = bface_t[k]
            i = bface_i[k]
            out = tn[s, 4 + i]
            bf_out[k] = out
            bf_j[k] = -1
            if out >= 0:
                for j in range(4):
                    if tn[out, 4 + j] == s:
                        bf_j[k] = j
            for j in range(4):
                bf_v[k, j] = tn[s, j] if j != i else v
        for k in range(n_cav):
            alive[cav[k]] = False
            free[n_free] = cav[k]
            n_free += 1
        if n_b > n_free + (cap - used):
            return p, empty, empty, dup, 1
        # the hash table's used part: at least twice the 3 n_b faces through v, and small, so
        # that it stays in cache
        mask = 15
        while mask + 1 < 8 * n_b:
            mask = 2 * mask + 1
        for k in range(n_b):
            if n_free > 0:
                n_free -= 1
                w = free[n_free]
            else:
                w = used
                used += 1
            i = bface_i[k]
            for j in range(4):
                tn[w, j] = bf_v[k, j]
                tn[w, 4 + j] = -1
            tn[w, 4 + i] = bf_out[k]
            if bf_out[k] >= 0:
                tn[bf_out[k], 4 + bf_j[k]] = w
            alive[w] = True
            mark[w] = 2 * v
            # faces through v: keyed by their edge away from v, matched in an open hash table
            for q in range(4):
                if q == i:
                    continue
                e0 = -1
                e1 = -1
                for j in range(4):
                    if j != i and j != q:
                        if e0 < 0:
                            e0 = tn[w, j]
                        else:
                            e1 = tn[w, j]
                key = min(e0, e1) * n + max(e0, e1)
                h = (key * 2654435761) & mask
                while True:
                    if table_stamp[h] != v:
                        table_stamp[h] = v
                        table_key[h] = key
                        table_t[h] = w
                        table_q[h] = q
                        break
                    if table_key[h] == key:
                        w2 = table_t[h]
                        tn[w, 4 + q] = w2
                        tn[w2, 4 + table_q[h]] = w
                        break
                    h = (h + 1) & mask
            last = w
    # --- compact: live tetrahedra renumbered, neighbours remapped
    new = np.full(used, -1, dtype=np.int64)
    count = 0
    for s in range(used):
        if alive[s]:
            new[s] = count
            count += 1
    out_t = np.empty((count, 4), dtype=np.int64)
    out_n = np.empty((count, 4), dtype=np.int64)
    for s in range(used):
        if alive[s]:
            k = new[s]
            for j in range(4):
                out_t[k, j] = tn[s, j]
                u = tn[s, 4 + j]
                out_n[k, j] = new[u] if u >= 0 else -1
    # the guard: with exact predicates every cavity is star-shaped from its point, so every
    # tetrahedron is positively oriented; checked once at the end rather than at each insertion
    for k in range(count):
        if orient(p, out_t[k, 0], out_t[k, 1], out_t[k, 2], out_t[k, 3], ws) != 1:
            return p, empty, empty, dup, 2
    return p, out_t, out_n, dup, 0


@njit(**JIT_PARALLEL)
def finish(p, tets, nbr, order):
    """:func:`delaunay`'s result in the caller's numbering, with each tetrahedron's geometry.

    ``p``, ``tets`` and ``nbr`` are :func:`delaunay`'s; ``order`` (m,) the rows of the caller's
    points in the order they were passed (``pts = points[order]``). The vertices become rows of
    ``[points; p[:4]]``: point ``order[k - 4]`` for row k >= 4 of ``p``, m + j for enclosing
    vertex j. Tetrahedra with no enclosing vertex come first. One pass, where NumPy would need a
    half-dozen array operations (remap, split, reorder, geometry), each a pass with its copy.

    Returns (simplices (K, 4), neighbors (K, 4) (-1 outside), n_real, six_v (K,), radius (K,),
    flat (K,)); :func:`flowpost.geometry._alpha_kernels.tetra_radius` of each real tetrahedron, and
    radius inf, flat False on the others.
    """
    k = tets.shape[0]
    m = order.shape[0]
    to_input = np.empty(m + 4, dtype=np.int64)
    for j in range(4):
        to_input[j] = m + j
    for j in range(m):
        to_input[j + 4] = order[j]
    new = np.empty(k, dtype=np.int64)
    n_real = 0
    for s in range(k):
        if tets[s, 0] >= 4 and tets[s, 1] >= 4 and tets[s, 2] >= 4 and tets[s, 3] >= 4:
            new[s] = n_real
            n_real += 1
    rest = n_real
    for s in range(k):
        if tets[s, 0] < 4 or tets[s, 1] < 4 or tets[s, 2] < 4 or tets[s, 3] < 4:
            new[s] = rest
            rest += 1
    simplices = np.empty((k, 4), dtype=np.int64)
    neighbors = np.empty((k, 4), dtype=np.int64)
    six_v = np.empty(k)
    radius = np.empty(k)
    flat = np.zeros(k, dtype=np.bool_)
    for s in prange(k):  # each tetrahedron writes its own row: threads need no coordination
        t = new[s]
        for j in range(4):
            simplices[t, j] = to_input[tets[s, j]]
            u = nbr[s, j]
            neighbors[t, j] = new[u] if u >= 0 else -1
        six_v[t], radius[t], flat[t] = tetra_radius(p, tets[s, 0], tets[s, 1], tets[s, 2],
                                                    tets[s, 3])
        if t >= n_real:
            radius[t] = np.inf
            flat[t] = False
    return simplices, neighbors, n_real, six_v, radius, flat


@njit(**JIT)
def brio_order(pts):
    """Biased randomised insertion order (Amenta, Choi & Rote 2003).

    Points are dealt, in a fixed pseudo-random order, into rounds of doubling size; each round is
    sorted along a Morton curve. Random rounds keep the cavities small on average; the curve
    keeps each walk from the last point short. Deterministic for a given input.
    """
    m = pts.shape[0]
    rnd = np.empty(m, dtype=np.int64)
    for i in range(m):
        # integer hash (splitmix-like) of the index: a fixed shuffle
        z = (i + 1) * 0x9E3779B9
        z = (z ^ (z >> 15)) * 0x2C1B3C6D
        z = z ^ (z >> 12)
        rnd[i] = z & 0x7FFFFFFF
    perm = np.argsort(rnd)
    code = morton_codes(pts)
    order = np.empty(m, dtype=np.int64)
    start = 0
    size = 8
    while start < m:
        stop = min(m, start + size)
        block = perm[start:stop]
        sub = np.argsort(code[block])
        for j in range(stop - start):
            order[start + j] = block[sub[j]]
        start = stop
        size *= 2
    return order
