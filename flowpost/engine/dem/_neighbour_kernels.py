"""Broad phase (Numba): cell lists, Verlet lists of body pairs and body-wall pairs, and the
carrying of sub-contact history from one Verlet list to the next.

A Verlet list holds every pair whose boxes (core plus sweep radius), each grown by ``skin / 2``,
overlap; it stays valid until some point of some body has moved by more than ``skin / 2`` since
the list was built (the integrator tracks that bound, rotation included). Oriented boxes make the
list about three times shorter than bounding spheres for flat bricks. Lists are sorted by (i, j)
so that history carries over by a merge.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._config import JIT
from ._contact_kernels import (
    WALL_PLANE,
    WALL_POINT,
    WALL_RECTANGLE,
    WALL_SEGMENT,
    WALL_TRIANGLE,
)
from ._geometry_kernels import point_triangle


@njit(**JIT)
def obb_separated(xa, Ra, ea, xb, Rb, eb):
    """True when two oriented boxes (centres, rotations, half extents) are disjoint: the
    separating-axis test on the 15 axes of two boxes (Ericson, Real-Time Collision Detection,
    4.4.1)."""
    return _obb_separated(xa, Ra, ea, xb, Rb, eb, np.empty((3, 3)), np.empty((3, 3)),
                          np.empty(3))


@njit(**JIT)
def _obb_separated(xa, Ra, ea, xb, Rb, eb, R, AR, t):
    for i in range(3):
        for j in range(3):
            R[i, j] = Ra[0, i] * Rb[0, j] + Ra[1, i] * Rb[1, j] + Ra[2, i] * Rb[2, j]
            AR[i, j] = abs(R[i, j]) + 1e-12
    d0 = xb[0] - xa[0]
    d1 = xb[1] - xa[1]
    d2 = xb[2] - xa[2]
    for i in range(3):
        t[i] = Ra[0, i] * d0 + Ra[1, i] * d1 + Ra[2, i] * d2
    for i in range(3):
        if abs(t[i]) > ea[i] + eb[0] * AR[i, 0] + eb[1] * AR[i, 1] + eb[2] * AR[i, 2]:
            return True
    for j in range(3):
        if (abs(t[0] * R[0, j] + t[1] * R[1, j] + t[2] * R[2, j])
                > ea[0] * AR[0, j] + ea[1] * AR[1, j] + ea[2] * AR[2, j] + eb[j]):
            return True
    for i in range(3):
        i1 = (i + 1) % 3
        i2 = (i + 2) % 3
        for j in range(3):
            j1 = (j + 1) % 3
            j2 = (j + 2) % 3
            ra = ea[i1] * AR[i2, j] + ea[i2] * AR[i1, j]
            rb = eb[j1] * AR[i, j2] + eb[j2] * AR[i, j1]
            if abs(t[i2] * R[i1, j] - t[i1] * R[i2, j]) > ra + rb:
                return True
    return False


@njit(**JIT)
def build_pairs(pos, brad, skin, rot, bext):
    """Body pairs (i < j) that may touch before some body moves by ``skin / 2``: bounding
    spheres within ``skin`` and boxes of half extents ``bext`` (core + sweep radius, per body)
    grown by ``skin / 2`` overlapping. Sorted by (i, j)."""
    n = pos.shape[0]
    if n < 2:
        return np.empty((0, 2), dtype=np.int64)
    cell = 2.0 * brad.max() + skin
    lo = np.empty(3)
    dims = np.empty(3, dtype=np.int64)
    for k in range(3):
        lo[k] = pos[:, k].min()
        dims[k] = int((pos[:, k].max() - lo[k]) / cell) + 1
    idx = np.empty((n, 3), dtype=np.int64)
    key = np.empty(n, dtype=np.int64)
    for b in range(n):
        for k in range(3):
            idx[b, k] = int((pos[b, k] - lo[k]) / cell)
        key[b] = idx[b, 0] + dims[0] * (idx[b, 1] + dims[1] * idx[b, 2])
    order = np.argsort(key, kind="mergesort")
    skey = key[order]
    # Unique cell keys and where their bodies start in ``order``.
    ucount = 1
    for b in range(1, n):
        if skey[b] != skey[b - 1]:
            ucount += 1
    ukey = np.empty(ucount, dtype=np.int64)
    ustart = np.empty(ucount + 1, dtype=np.int64)
    u = 0
    ukey[0] = skey[0]
    ustart[0] = 0
    for b in range(1, n):
        if skey[b] != skey[b - 1]:
            u += 1
            ukey[u] = skey[b]
            ustart[u] = b
    ustart[ucount] = n
    cap = 16 * n
    out = np.empty((cap, 2), dtype=np.int64)
    npairs = 0
    ea = np.empty(3)
    eb = np.empty(3)
    sR = np.empty((3, 3))
    sA = np.empty((3, 3))
    st = np.empty(3)
    for i in range(n):
        for dz in range(-1, 2):
            cz = idx[i, 2] + dz
            if cz < 0 or cz >= dims[2]:
                continue
            for dy in range(-1, 2):
                cy = idx[i, 1] + dy
                if cy < 0 or cy >= dims[1]:
                    continue
                for dx in range(-1, 2):
                    cx = idx[i, 0] + dx
                    if cx < 0 or cx >= dims[0]:
                        continue
                    kk = cx + dims[0] * (cy + dims[1] * cz)
                    u = np.searchsorted(ukey, kk)
                    if u >= ucount or ukey[u] != kk:
                        continue
                    for s in range(ustart[u], ustart[u + 1]):
                        j = order[s]
                        if j <= i:
                            continue
                        d0 = pos[i, 0] - pos[j, 0]
                        d1 = pos[i, 1] - pos[j, 1]
                        d2 = pos[i, 2] - pos[j, 2]
                        reach = brad[i] + brad[j] + skin
                        if d0 * d0 + d1 * d1 + d2 * d2 >= reach * reach:
                            continue
                        for k in range(3):
                            ea[k] = bext[i, k] + 0.5 * skin
                            eb[k] = bext[j, k] + 0.5 * skin
                        if not _obb_separated(pos[i], rot[i], ea, pos[j], rot[j], eb, sR, sA,
                                              st):
                            if npairs == cap:
                                bigger = np.empty((2 * cap, 2), dtype=np.int64)
                                bigger[:cap] = out
                                out = bigger
                                cap *= 2
                            out[npairs, 0] = i
                            out[npairs, 1] = j
                            npairs += 1
    pairs = out[:npairs]
    pk = pairs[:, 0] * n + pairs[:, 1]
    o = np.argsort(pk, kind="mergesort")
    res = np.empty((npairs, 2), dtype=np.int64)
    for p in range(npairs):
        res[p, 0] = pairs[o[p], 0]
        res[p, 1] = pairs[o[p], 1]
    return res


@njit(**JIT)
def body_pair_index(pairs, n):
    """CSR of pair ends per body: ``entries[off[b]:off[b+1]]`` hold ``2 p + role`` (0 = A, 1 = B)."""
    off = np.zeros(n + 1, dtype=np.int64)
    for p in range(pairs.shape[0]):
        off[pairs[p, 0] + 1] += 1
        off[pairs[p, 1] + 1] += 1
    for b in range(n):
        off[b + 1] += off[b]
    fill = off[:-1].copy()
    ent = np.empty(2 * pairs.shape[0], dtype=np.int64)
    for p in range(pairs.shape[0]):
        for role in range(2):
            b = pairs[p, role]
            ent[fill[b]] = 2 * p + role
            fill[b] += 1
    return off, ent


@njit(**JIT)
def _wall_distance(x0, x1, x2, wtype, wd):
    """Distance from a point to a wall element, for the Verlet list (conservative)."""
    if wtype == WALL_PLANE:
        return (x0 - wd[0]) * wd[3] + (x1 - wd[1]) * wd[4] + (x2 - wd[2]) * wd[5]
    if wtype == WALL_RECTANGLE:
        e0, e1, e2 = x0 - wd[0], x1 - wd[1], x2 - wd[2]
        dn = abs(e0 * wd[3] + e1 * wd[4] + e2 * wd[5])
        du = max(abs(e0 * wd[6] + e1 * wd[7] + e2 * wd[8]) - wd[12], 0.0)
        dv = max(abs(e0 * wd[9] + e1 * wd[10] + e2 * wd[11]) - wd[13], 0.0)
        return math.sqrt(dn * dn + du * du + dv * dv)
    if wtype == WALL_TRIANGLE:
        _, q0, q1, q2 = point_triangle(x0, x1, x2, wd)
        return math.sqrt((x0 - q0) ** 2 + (x1 - q1) ** 2 + (x2 - q2) ** 2)
    if wtype == WALL_SEGMENT:
        d0, d1, d2 = wd[3] - wd[0], wd[4] - wd[1], wd[5] - wd[2]
        s = ((x0 - wd[0]) * d0 + (x1 - wd[1]) * d1 + (x2 - wd[2]) * d2) / (
            d0 * d0 + d1 * d1 + d2 * d2)
        s = min(max(s, 0.0), 1.0)
        return math.sqrt((x0 - wd[0] - s * d0) ** 2 + (x1 - wd[1] - s * d1) ** 2
                         + (x2 - wd[2] - s * d2) ** 2)
    if wtype == WALL_POINT:
        return math.sqrt((x0 - wd[0]) ** 2 + (x1 - wd[1]) ** 2 + (x2 - wd[2]) ** 2)
    return 1e300


#: below this many wall elements the wall list tests every body against every element
WALL_GRID_FROM = 64
#: at most this many grid cells along an axis of the bodies' bounding box
WALL_GRID_CELLS = 64


@njit(**JIT)
def build_wall_pairs(pos, brad, skin, wtype, wdata, wactive, wlo, whi, grid_from=WALL_GRID_FROM):
    """Body-wall pairs within reach, sorted by body then element; and the CSR offsets per body.

    ``wlo``/``whi`` (W, 3) are the elements' bounding boxes, a cheap first rejection. With
    ``grid_from`` elements or more (a triangulated slope: thousands), the elements are first
    binned by their bounding boxes in a uniform grid over the bodies' bounding box, and each body
    tests only the elements of the cells its reach overlaps (taken a little wider than the
    reach, so that rounding cannot drop one), in increasing order: the same pairs as testing
    every element, found in time ~ N + W instead of N W.
    """
    n = pos.shape[0]
    nw = wtype.shape[0]
    cap = 4 * n + 16
    out = np.empty((cap, 2), dtype=np.int64)
    off = np.zeros(n + 1, dtype=np.int64)
    npairs = 0
    gridded = nw >= grid_from and n > 0
    cand = np.empty(nw, dtype=np.int64)
    if gridded:
        grid = _wall_grid(pos, brad, skin, wtype, wactive, wlo, whi)
        lo, cell, dims, margin, planes, count, ent = grid
        seen = np.full(nw, -1, dtype=np.int64)
        c0 = np.empty(3, dtype=np.int64)
        c1 = np.empty(3, dtype=np.int64)
    m = nw
    for b in range(n):
        reach = brad[b] + skin
        if gridded:
            m = 0
            for q in range(planes.shape[0]):
                cand[m] = planes[q]
                m += 1
            for k in range(3):
                c0[k] = max(int(math.floor((pos[b, k] - reach - margin - lo[k]) / cell)), 0)
                c1[k] = min(int(math.floor((pos[b, k] + reach + margin - lo[k]) / cell)),
                            dims[k] - 1)
            for cz in range(c0[2], c1[2] + 1):
                for cy in range(c0[1], c1[1] + 1):
                    for cx in range(c0[0], c1[0] + 1):
                        c = cx + dims[0] * (cy + dims[1] * cz)
                        for e in range(count[c], count[c + 1]):
                            w = ent[e]
                            if seen[w] != b:
                                seen[w] = b
                                cand[m] = w
                                m += 1
            cand[:m].sort()
        for q in range(m):
            # without the grid every element in order: no reach into cand
            w = cand[q] if gridded else q
            if not wactive[w]:
                continue
            if wtype[w] != WALL_PLANE:
                far = False
                for k in range(3):
                    if pos[b, k] < wlo[w, k] - reach or pos[b, k] > whi[w, k] + reach:
                        far = True
                if far:
                    continue
            if _wall_distance(pos[b, 0], pos[b, 1], pos[b, 2], wtype[w], wdata[w]) < reach:
                if npairs == cap:
                    bigger = np.empty((2 * cap, 2), dtype=np.int64)
                    bigger[:cap] = out
                    out = bigger
                    cap *= 2
                out[npairs, 0] = b
                out[npairs, 1] = w
                npairs += 1
        off[b + 1] = npairs
    return out[:npairs].copy(), off


@njit(**JIT)
def _wall_grid(pos, brad, skin, wtype, wactive, wlo, whi):
    """The active bounded elements binned by bounding box in a uniform grid over the bodies'
    reach (cells at least a body's reach across, at most WALL_GRID_CELLS along an axis); planes,
    unbounded, are listed apart. Returns (lo, cell, dims, margin, planes, count, ent): cell c
    holds elements ``ent[count[c]:count[c + 1]]``, in increasing order."""
    nw = wtype.shape[0]
    reach = brad.max() + skin
    margin = 1e-9 + 1e-9 * reach
    lo = np.empty(3)
    hi = np.empty(3)
    dims = np.empty(3, dtype=np.int64)
    cell = 2.0 * (reach + margin)
    for k in range(3):
        lo[k] = pos[:, k].min() - reach - margin
        hi[k] = pos[:, k].max() + reach + margin
        cell = max(cell, (hi[k] - lo[k]) / WALL_GRID_CELLS)
    for k in range(3):
        dims[k] = int((hi[k] - lo[k]) / cell) + 1
    ncell = dims[0] * dims[1] * dims[2]
    planes = np.empty(nw, dtype=np.int64)
    nplanes = 0
    first = np.full((nw, 3), -1, dtype=np.int64)
    last = np.empty((nw, 3), dtype=np.int64)
    count = np.zeros(ncell + 1, dtype=np.int64)
    for w in range(nw):
        if not wactive[w]:
            continue
        if wtype[w] == WALL_PLANE:
            planes[nplanes] = w
            nplanes += 1
            continue
        inside = True
        for k in range(3):
            c0 = int(math.floor((wlo[w, k] - lo[k]) / cell))
            c1 = int(math.floor((whi[w, k] - lo[k]) / cell))
            if c1 < 0 or c0 >= dims[k]:
                inside = False  # beyond every body's reach
            first[w, k] = max(c0, 0)
            last[w, k] = min(c1, dims[k] - 1)
        if not inside:
            first[w, 0] = -1
            continue
        for cz in range(first[w, 2], last[w, 2] + 1):
            for cy in range(first[w, 1], last[w, 1] + 1):
                for cx in range(first[w, 0], last[w, 0] + 1):
                    count[cx + dims[0] * (cy + dims[1] * cz) + 1] += 1
    for c in range(ncell):
        count[c + 1] += count[c]
    fill = count[:-1].copy()
    ent = np.empty(count[ncell], dtype=np.int64)
    for w in range(nw):  # in increasing order, so each cell's elements are sorted
        if first[w, 0] < 0:
            continue
        for cz in range(first[w, 2], last[w, 2] + 1):
            for cy in range(first[w, 1], last[w, 1] + 1):
                for cx in range(first[w, 0], last[w, 0] + 1):
                    c = cx + dims[0] * (cy + dims[1] * cz)
                    ent[fill[c]] = w
                    fill[c] += 1
    return lo, cell, dims, margin, planes[:nplanes].copy(), count, ent


@njit(**JIT)
def carry_history(old_pairs, ofeat, oslot, ocount, new_pairs, nfeat, nslot, ncount, stride):
    """Copy the sub-contact slots of pairs present in both sorted lists (key i * stride + j)."""
    a = 0
    na = old_pairs.shape[0]
    for p in range(new_pairs.shape[0]):
        key = new_pairs[p, 0] * stride + new_pairs[p, 1]
        while a < na and old_pairs[a, 0] * stride + old_pairs[a, 1] < key:
            a += 1
        ncount[p] = 0
        if a < na and old_pairs[a, 0] * stride + old_pairs[a, 1] == key:
            c = ocount[a]
            ncount[p] = c
            for q in range(c):
                nfeat[p, q] = ofeat[a, q]
                for col in range(oslot.shape[2]):
                    nslot[p, q, col] = oslot[a, q, col]
