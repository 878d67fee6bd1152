"""Closest-point primitives for spheropolyhedron contact (Numba, no user-facing errors).

The closest-point functions work on scalars and return tuples so that the narrow phase allocates
nothing. A box is centred on the origin of its own frame with half extents ``(a0, a1, a2)``; its
vertex ``k = bx + 2 by + 4 bz`` has signs ``VSIGN[k]`` and its edges are ``EDGES`` (4 along x,
4 along y, 4 along z, as ``flowpost.engine.dem.shapes``). ``add_contact`` appends a sub-contact to the
candidate buffers shared by the body-body and body-wall kernels.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from flowpost.io.schema import BOX_CORNER_SIGNS

from ._config import F2, F64, I1, I64, INTERIOR_EPS, JIT, MAX_SUBCONTACTS, PARALLEL_EPS

K = MAX_SUBCONTACTS

#: Columns of a sub-contact candidate: point 0-2, normal 3-5, secondary normal 6-8 and point
#: 9-11 (edge-edge hand-over), overlap 12, secondary flag 13.
CB_POINT, CB_NORMAL, CB_NORMAL2, CB_POINT2, CB_OVERLAP, CB_SECONDARY = 0, 3, 6, 9, 12, 13
CB_COLS = 14
#: Rows of the box-box scratch array (see ``box_box``); the last three, from ``SC_M``, hold
#: ``M = RB^T RA``.
SCRATCH_ROWS = 35
SC_M = 32

WALL_PLANE, WALL_RECTANGLE, WALL_TRIANGLE, WALL_SEGMENT, WALL_POINT = 0, 1, 2, 3, 4

# the shared layer's vertex order (flowpost.io.schema.BOX_CORNER_SIGNS), as a writable array
VSIGN = np.array(BOX_CORNER_SIGNS, dtype=np.float64)
EDGES = np.array(
    [[0 + 2 * by + 4 * bz, 1 + 2 * by + 4 * bz] for bz in (0, 1) for by in (0, 1)]
    + [[bx + 0 + 4 * bz, bx + 2 + 4 * bz] for bz in (0, 1) for bx in (0, 1)]
    + [[bx + 2 * by, bx + 2 * by + 4] for by in (0, 1) for bx in (0, 1)],
    dtype=np.int64,
)


@njit(I64(I64, I64, I1, F2, F64, F64, F64, F64, F64, F64, F64), **JIT)
def add_contact(m, feat, cf, cb, c0, c1, c2, n0, n1, n2, h):
    """Store candidate ``m`` (point c, normal n, overlap h) if there is room; return m + 1."""
    if m >= K:
        return m + 1
    cf[m] = feat
    cb[m, CB_POINT + 0] = c0
    cb[m, CB_POINT + 1] = c1
    cb[m, CB_POINT + 2] = c2
    cb[m, CB_NORMAL + 0] = n0
    cb[m, CB_NORMAL + 1] = n1
    cb[m, CB_NORMAL + 2] = n2
    cb[m, CB_OVERLAP] = h
    cb[m, CB_SECONDARY] = 0.0
    return m + 1


@njit(**JIT)
def clamp(x, lo, hi):
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@njit(**JIT)
def point_box(p0, p1, p2, a0, a1, a2):
    """Closest point of a solid box to a point, with the outward normal and signed distance.

    Returns ``(dist, n0, n1, n2, q0, q1, q2)``: ``q`` on the box surface, ``n`` the unit normal
    from the box towards the point, ``dist`` the distance (negative when the point is inside, then
    measured to the nearest face). Clamping finds the nearest face, edge or vertex in one test:
    vertex-face, vertex-edge and vertex-vertex contacts of the paper at once.
    """
    q0 = clamp(p0, -a0, a0)
    q1 = clamp(p1, -a1, a1)
    q2 = clamp(p2, -a2, a2)
    d0 = p0 - q0
    d1 = p1 - q1
    d2 = p2 - q2
    dd = d0 * d0 + d1 * d1 + d2 * d2
    if dd > 0.0:
        dist = math.sqrt(dd)
        return dist, d0 / dist, d1 / dist, d2 / dist, q0, q1, q2
    # Inside the core: leave through the nearest face.
    g0 = a0 - abs(p0)
    g1 = a1 - abs(p1)
    g2 = a2 - abs(p2)
    if g0 <= g1 and g0 <= g2:
        s = 1.0 if p0 >= 0.0 else -1.0
        return -g0, s, 0.0, 0.0, s * a0, p1, p2
    if g1 <= g2:
        s = 1.0 if p1 >= 0.0 else -1.0
        return -g1, 0.0, s, 0.0, p0, s * a1, p2
    s = 1.0 if p2 >= 0.0 else -1.0
    return -g2, 0.0, 0.0, s, p0, p1, s * a2


@njit(**JIT)
def point_box_distance2(p0, p1, p2, a0, a1, a2):
    """Squared distance from a point to a solid box (0 inside)."""
    d0 = max(abs(p0) - a0, 0.0)
    d1 = max(abs(p1) - a1, 0.0)
    d2 = max(abs(p2) - a2, 0.0)
    return d0 * d0 + d1 * d1 + d2 * d2


@njit(**JIT)
def segment_segment_interior(p0, p1, p2, e0, e1, e2, q0, q1, q2, f0, f1, f2):
    """Closest points of two segments when both lie strictly inside their segments.

    Segment 1 runs from ``p`` to ``e``, segment 2 from ``q`` to ``f``. Returns
    ``(ok, s, t, dist, n0, n1, n2)`` with the points ``p + s (e - p)`` and ``q + t (f - q)`` and
    ``n`` the unit vector from the second point to the first. ``ok`` is False for parallel
    segments or when either closest point is at an end (those contacts are vertex contacts).
    """
    d10 = e0 - p0
    d11 = e1 - p1
    d12 = e2 - p2
    d20 = f0 - q0
    d21 = f1 - q1
    d22 = f2 - q2
    r0 = p0 - q0
    r1 = p1 - q1
    r2 = p2 - q2
    a = d10 * d10 + d11 * d11 + d12 * d12
    e = d20 * d20 + d21 * d21 + d22 * d22
    b = d10 * d20 + d11 * d21 + d12 * d22
    c = d10 * r0 + d11 * r1 + d12 * r2
    f = d20 * r0 + d21 * r1 + d22 * r2
    denom = a * e - b * b
    if denom <= PARALLEL_EPS * PARALLEL_EPS * a * e:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    s = (b * f - c * e) / denom
    t = (a * f - b * c) / denom
    if s <= INTERIOR_EPS or s >= 1.0 - INTERIOR_EPS or t <= INTERIOR_EPS or t >= 1.0 - INTERIOR_EPS:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    w0 = r0 + s * d10 - t * d20
    w1 = r1 + s * d11 - t * d21
    w2 = r2 + s * d12 - t * d22
    dist = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    if dist <= 0.0:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    return True, s, t, dist, w0 / dist, w1 / dist, w2 / dist


@njit(**JIT)
def point_triangle(p0, p1, p2, t):
    """Closest point of triangle ``t`` (a row: v0, v1, v2 as 9 floats) to a point.

    Returns ``(region, q0, q1, q2)``: region 0 for the face interior, 1 on an edge, 2 at a vertex
    (Ericson, Real-Time Collision Detection, 5.1.5).
    """
    ax, ay, az = t[0], t[1], t[2]
    bx, by, bz = t[3], t[4], t[5]
    cx, cy, cz = t[6], t[7], t[8]
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = p0 - ax, p1 - ay, p2 - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return 2, ax, ay, az
    bpx, bpy, bpz = p0 - bx, p1 - by, p2 - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return 2, bx, by, bz
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return 1, ax + v * abx, ay + v * aby, az + v * abz
    cpx, cpy, cpz = p0 - cx, p1 - cy, p2 - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return 2, cx, cy, cz
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return 1, ax + w * acx, ay + w * acy, az + w * acz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return 1, bx + w * (cx - bx), by + w * (cy - by), bz + w * (cz - bz)
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return (0, ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w)
