"""Exact geometric predicates for the Delaunay kernel (see :mod:`flowpost.geometry._delaunay_kernels`).

Conventions: ``orient(p, a, b, c, d)`` is the sign of det(b - a, c - a, d - a) for rows a, b, c, d
of the (n, 3) float64 array p (positive: d on the side of the plane (a, b, c) that the right-hand
normal of a -> b -> c points to). ``insphere(p, a, b, c, d, e)`` is positive when e lies inside
the circumsphere of the positively oriented (a, b, c, d), negative outside, zero on it.

Each predicate first evaluates its determinant in floating point and compares it with an error
bound built from the largest coordinate difference along each axis (a semi-static filter, in
the manner of CGAL's static filters). The rounding error is below Shewchuk's static bound
(Shewchuk 1997, "Adaptive precision floating-point arithmetic and fast robust geometric
predicates", o3derrboundA and isperrboundA times the permanent, the same determinant with every
product taken in absolute value), and the permanent is below the maxima's product
(:data:`O3D_SEMI`, :data:`ISP_SEMI`), so a sign the filter accepts is exact. It costs a dozen
maxima where the permanent costs some fifty operations. An orientation it leaves is computed
exactly. An in-sphere value it leaves is recomputed in double-double arithmetic from the exact
coordinate differences and accepted beyond 2^-96 times the same product (:data:`DD_BOUND`). Only
a value still within that bound is recomputed exactly, with floating-point expansions (sums of
non-overlapping doubles, Shewchuk's Two-Sum, Two-Product and Compress), so the sign returned is
always the exact sign of the determinant of the input doubles. That arithmetic, the expansions and
the double-double, is :mod:`flowpost.geometry._expansion_kernels`; the determinants are here.

``insphere_sos`` never returns zero: an exact tie (five cospherical points) is broken by
symbolic perturbation (Edelsbrunner & Muecke 1990): the lifted coordinate |x|^2 of point i is
raised by eps^(N - i) for an infinitesimal eps, so that the point with the largest index moves
most. The perturbed determinant's sign is that of the first non-zero cofactor, taken over the five
points in decreasing index. The perturbation is one fixed regular-triangulation weighting of the
whole cloud, so every test made by the kernel is consistent with every other and the result is a
triangulation (no flat tetrahedron, no hole) that is a Delaunay triangulation of the unperturbed
points.

Every predicate takes ``ws``, a workspace of :data:`WORKSPACE` doubles the caller allocates once,
where the exact evaluation keeps its expansions; should it overflow (it cannot for coordinates
within a few orders of magnitude of each other) the predicate returns 2, "unknown", and the caller
gives up rather than guess.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numba import types as nt

from flowpost._config import JIT
from flowpost.geometry._expansion_kernels import (
    INT,
    INT3,
    WS,
    dd_add,
    dd_minor,
    dd_mul,
    expansion_product,
    expansion_sign,
    expansion_sum,
    two_sum,
)

# One signature per predicate and helper (issue 30): the callers pass int32 indices (the
# triangulation's int32 arrays), int64 ones and literal constants, each of which would compile a
# specialisation of its own (seven of ``orient``); with an explicit signature they are converted
# at the call instead. Points are C-ordered (n, 3) float64, index arrays int64; the types of
# the workspace (C-ordered float64) and of the indices are flowpost.geometry._expansion_kernels'.
_PTS = nt.float64[:, ::1]
_IDX = nt.int64[::1]

_EPS = 2.0**-53
#: Shewchuk's bounds on the rounding of the floating-point orient3d and insphere
O3D_BOUND = (7.0 + 56.0 * _EPS) * _EPS
ISP_BOUND = (16.0 + 224.0 * _EPS) * _EPS
#: the semi-static bounds: the permanent of orient3d is at most 6 mx my mz and that of insphere
#: at most 24 (mx^2 + my^2 + mz^2) mx my mz, for mx the largest |difference| along x (and so on);
#: the factor 1 + 2^-40 covers the rounding of the bound itself and of the permanent in
#: Shewchuk's static bound, which this one must not undercut
O3D_SEMI = O3D_BOUND * 6.0 * (1.0 + 2.0**-40)
ISP_SEMI = ISP_BOUND * 24.0 * (1.0 + 2.0**-40)
#: bound of the double-double in-sphere stage, relative to the permanent (its error is below
#: 2^-99 of it, see :func:`_insphere_dd`)
DD_BOUND = 2.0**-96

#: doubles in the workspace of one exact evaluation (slot 0 flags an overflow)
WORKSPACE = 1 << 14


@njit(INT(WS, _PTS, _IDX, INT, _IDX, _IDX), **JIT)
def _diffs(ws, p, rows, origin, co, cn):
    """Exact p[rows[k], j] - p[origin, j] as expansions: component 3k + j at ws[co[3k + j]],
    of length cn[3k + j] (1 where the floating-point difference is exact, else 2)."""
    for k in range(rows.shape[0]):
        for j in range(3):
            hi, lo = two_sum(p[rows[k], j], -p[origin, j])
            o = 1 + 6 * k + 2 * j
            ws[o] = lo
            ws[o + 1] = hi
            if lo == 0.0:
                co[3 * k + j] = o + 1
                cn[3 * k + j] = 1
            else:
                co[3 * k + j] = o
                cn[3 * k + j] = 2
    return 1 + 6 * rows.shape[0]


@njit(INT3(WS, INT, _IDX, _IDX, INT, INT, INT), **JIT)
def _det3_exact(ws, top, co, cn, u, v, w):
    """det of the difference vectors u, v, w (indices k of :func:`_diffs`)."""
    u, v, w = 3 * u, 3 * v, 3 * w
    ao, an, top = expansion_product(ws, top, co[v + 1], cn[v + 1], co[w + 2], cn[w + 2])
    bo, bn, top = expansion_product(ws, top, co[v + 2], cn[v + 2], co[w + 1], cn[w + 1])
    m0o, m0n, top = expansion_sum(ws, top, ao, an, bo, bn, True)
    ao, an, top = expansion_product(ws, top, co[v], cn[v], co[w + 2], cn[w + 2])
    bo, bn, top = expansion_product(ws, top, co[v + 2], cn[v + 2], co[w], cn[w])
    m1o, m1n, top = expansion_sum(ws, top, ao, an, bo, bn, True)
    ao, an, top = expansion_product(ws, top, co[v], cn[v], co[w + 1], cn[w + 1])
    bo, bn, top = expansion_product(ws, top, co[v + 1], cn[v + 1], co[w], cn[w])
    m2o, m2n, top = expansion_sum(ws, top, ao, an, bo, bn, True)
    ao, an, top = expansion_product(ws, top, co[u], cn[u], m0o, m0n)
    bo, bn, top = expansion_product(ws, top, co[u + 1], cn[u + 1], m1o, m1n)
    ao, an, top = expansion_sum(ws, top, ao, an, bo, bn, True)
    bo, bn, top = expansion_product(ws, top, co[u + 2], cn[u + 2], m2o, m2n)
    return expansion_sum(ws, top, ao, an, bo, bn, False)


@njit(INT3(WS, INT, _IDX, _IDX, INT), **JIT)
def _lift(ws, top, co, cn, u):
    """|u|^2 of the difference vector u."""
    u = 3 * u
    ao, an, top = expansion_product(ws, top, co[u], cn[u], co[u], cn[u])
    bo, bn, top = expansion_product(ws, top, co[u + 1], cn[u + 1], co[u + 1], cn[u + 1])
    ao, an, top = expansion_sum(ws, top, ao, an, bo, bn, False)
    bo, bn, top = expansion_product(ws, top, co[u + 2], cn[u + 2], co[u + 2], cn[u + 2])
    return expansion_sum(ws, top, ao, an, bo, bn, False)


@njit(INT(_PTS, INT, INT, INT, INT, WS), **JIT)
def orient_exact(p, a, b, c, d, ws):
    """Exact sign of det(b - a, c - a, d - a); 2 if the workspace ``ws`` overflowed."""
    ws[0] = 0.0
    co = np.empty(9, dtype=np.int64)
    cn = np.empty(9, dtype=np.int64)
    top = _diffs(ws, p, np.array([b, c, d]), a, co, cn)
    o, n, top = _det3_exact(ws, top, co, cn, 0, 1, 2)
    return expansion_sign(ws, o, n)


@njit(INT(_PTS, INT, INT, INT, INT), **JIT)
def orient_filter(p, a, b, c, d):
    """The semi-static stage of :func:`orient` alone: +1 or -1 when it decides, else 0 (see
    :func:`insphere_filter`)."""
    ux = p[b, 0] - p[a, 0]
    uy = p[b, 1] - p[a, 1]
    uz = p[b, 2] - p[a, 2]
    vx = p[c, 0] - p[a, 0]
    vy = p[c, 1] - p[a, 1]
    vz = p[c, 2] - p[a, 2]
    wx = p[d, 0] - p[a, 0]
    wy = p[d, 1] - p[a, 1]
    wz = p[d, 2] - p[a, 2]
    det = ux * (vy * wz - vz * wy) - uy * (vx * wz - vz * wx) + uz * (vx * wy - vy * wx)
    bound = O3D_SEMI * (max(abs(ux), abs(vx), abs(wx)) * max(abs(uy), abs(vy), abs(wy))
                        * max(abs(uz), abs(vz), abs(wz)))
    if det > bound:
        return 1
    if det < -bound:
        return -1
    return 0


@njit(INT(_PTS, INT, INT, INT, INT, WS), **JIT)
def orient(p, a, b, c, d, ws):
    """Sign of det(b - a, c - a, d - a): +1, -1 or 0, exact."""
    s = orient_filter(p, a, b, c, d)
    if s != 0:
        return s
    return orient_exact(p, a, b, c, d, ws)


@njit(INT(_PTS, INT, INT, INT, INT, INT, WS), **JIT)
def insphere_exact(p, a, b, c, d, e, ws):
    """Exact sign of the in-sphere determinant (positive: e inside the sphere of the positively
    oriented a, b, c, d); 2 if the workspace ``ws`` overflowed."""
    ws[0] = 0.0
    co = np.empty(12, dtype=np.int64)
    cn = np.empty(12, dtype=np.int64)
    top = _diffs(ws, p, np.array([a, b, c, d]), e, co, cn)
    # al det(b, c, d) - bl det(a, c, d) + cl det(a, b, d) - dl det(a, b, c)
    so, sn = top, 0
    for k in range(4):
        if k == 0:
            mo, mn, top = _det3_exact(ws, top, co, cn, 1, 2, 3)
        elif k == 1:
            mo, mn, top = _det3_exact(ws, top, co, cn, 0, 2, 3)
        elif k == 2:
            mo, mn, top = _det3_exact(ws, top, co, cn, 0, 1, 3)
        else:
            mo, mn, top = _det3_exact(ws, top, co, cn, 0, 1, 2)
        lo, ln, top = _lift(ws, top, co, cn, k)
        uo, un, top = expansion_product(ws, top, lo, ln, mo, mn)
        so, sn, top = expansion_sum(ws, top, so, sn, uo, un, k % 2 == 1)
    return expansion_sign(ws, so, sn)

@njit(nt.UniTuple(nt.float64, 2)(_PTS, INT, INT, INT, INT, INT), **JIT)
def _insphere_dd(p, a, b, c, d, e):
    """The in-sphere determinant in double-double arithmetic from the exact differences, and
    the scale its error is bounded by.

    Every operation has a relative error below 8 u^2 = 2^-103 and no path through the
    expression has more than 8 of them, so the result is within 2^-99 of the permanent of the
    exact differences. The scale returned, 24 (mx^2 + my^2 + mz^2) mx my mz of the rounded
    differences (:data:`ISP_SEMI`'s product), is at least that permanent but for a factor
    (1 + 2^-52)^5, so :data:`DD_BOUND` times the scale still leaves a margin of nearly 8.
    """
    r = np.empty(24)
    for k in range(4):
        i = a if k == 0 else b if k == 1 else c if k == 2 else d
        for j in range(3):
            hi, lo = two_sum(p[i, j], -p[e, j])
            r[6 * k + 2 * j] = hi
            r[6 * k + 2 * j + 1] = lo
    ax, axl, ay, ayl, az, azl = r[0], r[1], r[2], r[3], r[4], r[5]
    bx, bxl, by, byl, bz, bzl = r[6], r[7], r[8], r[9], r[10], r[11]
    cx, cxl, cy, cyl, cz, czl = r[12], r[13], r[14], r[15], r[16], r[17]
    dx, dxl, dy, dyl, dz, dzl = r[18], r[19], r[20], r[21], r[22], r[23]
    ab, abl = dd_minor(ax, axl, ay, ayl, bx, bxl, by, byl)
    bc, bcl = dd_minor(bx, bxl, by, byl, cx, cxl, cy, cyl)
    cd, cdl = dd_minor(cx, cxl, cy, cyl, dx, dxl, dy, dyl)
    da, dal = dd_minor(dx, dxl, dy, dyl, ax, axl, ay, ayl)
    ac, acl = dd_minor(ax, axl, ay, ayl, cx, cxl, cy, cyl)
    bd, bdl = dd_minor(bx, bxl, by, byl, dx, dxl, dy, dyl)
    # bcd = bz cd - cz bd + dz bc
    h1, l1 = dd_mul(bz, bzl, cd, cdl)
    h2, l2 = dd_mul(cz, czl, bd, bdl)
    h3, l3 = dd_mul(dz, dzl, bc, bcl)
    h1, l1 = dd_add(h1, l1, -h2, -l2)
    bcd, bcdl = dd_add(h1, l1, h3, l3)
    # acd = az cd + cz da + dz ac
    h1, l1 = dd_mul(az, azl, cd, cdl)
    h2, l2 = dd_mul(cz, czl, da, dal)
    h3, l3 = dd_mul(dz, dzl, ac, acl)
    h1, l1 = dd_add(h1, l1, h2, l2)
    acd, acdl = dd_add(h1, l1, h3, l3)
    # abd = az bd + bz da + dz ab
    h1, l1 = dd_mul(az, azl, bd, bdl)
    h2, l2 = dd_mul(bz, bzl, da, dal)
    h3, l3 = dd_mul(dz, dzl, ab, abl)
    h1, l1 = dd_add(h1, l1, h2, l2)
    abd, abdl = dd_add(h1, l1, h3, l3)
    # abc = az bc - bz ac + cz ab
    h1, l1 = dd_mul(az, azl, bc, bcl)
    h2, l2 = dd_mul(bz, bzl, ac, acl)
    h3, l3 = dd_mul(cz, czl, ab, abl)
    h1, l1 = dd_add(h1, l1, -h2, -l2)
    abc, abcl = dd_add(h1, l1, h3, l3)
    mx = max(abs(ax), abs(bx), abs(cx), abs(dx))
    my = max(abs(ay), abs(by), abs(cy), abs(dy))
    mz = max(abs(az), abs(bz), abs(cz), abs(dz))
    scale = 24.0 * (mx * mx + my * my + mz * mz) * (mx * my * mz)
    det_h = 0.0
    det_l = 0.0
    for k in range(4):
        o = 6 * k
        h1, l1 = dd_mul(r[o], r[o + 1], r[o], r[o + 1])
        h2, l2 = dd_mul(r[o + 2], r[o + 3], r[o + 2], r[o + 3])
        h3, l3 = dd_mul(r[o + 4], r[o + 5], r[o + 4], r[o + 5])
        h1, l1 = dd_add(h1, l1, h2, l2)
        lh, ll = dd_add(h1, l1, h3, l3)
        if k == 0:
            th, tl = dd_mul(lh, ll, bcd, bcdl)
        elif k == 1:
            th, tl = dd_mul(lh, ll, -acd, -acdl)
        elif k == 2:
            th, tl = dd_mul(lh, ll, abd, abdl)
        else:
            th, tl = dd_mul(lh, ll, -abc, -abcl)
        det_h, det_l = dd_add(det_h, det_l, th, tl)
    return det_h, scale


@njit(INT(_PTS, INT, INT, INT, INT, INT), **JIT)
def insphere_filter(p, a, b, c, d, e):
    """The semi-static stage of :func:`insphere` alone: +1 or -1 when it decides, else 0.

    Small enough for the compiler to inline where it is called, with no workspace: a caller in a
    hot loop calls it first and :func:`insphere_sos` only on 0.
    """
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
    ab = ax * by - bx * ay
    bc = bx * cy - cx * by
    cd = cx * dy - dx * cy
    da = dx * ay - ax * dy
    ac = ax * cy - cx * ay
    bd = bx * dy - dx * by
    bcd = bz * cd - cz * bd + dz * bc
    acd = az * cd + cz * da + dz * ac
    abd = az * bd + bz * da + dz * ab
    abc = az * bc - bz * ac + cz * ab
    al = ax * ax + ay * ay + az * az
    bl = bx * bx + by * by + bz * bz
    cl = cx * cx + cy * cy + cz * cz
    dl = dx * dx + dy * dy + dz * dz
    det = (al * bcd - bl * acd) + (cl * abd - dl * abc)
    mx = max(abs(ax), abs(bx), abs(cx), abs(dx))
    my = max(abs(ay), abs(by), abs(cy), abs(dy))
    mz = max(abs(az), abs(bz), abs(cz), abs(dz))
    bound = ISP_SEMI * (mx * mx + my * my + mz * mz) * (mx * my * mz)
    if det > bound:
        return 1
    if det < -bound:
        return -1
    return 0


@njit(INT(_PTS, INT, INT, INT, INT, INT, WS), **JIT)
def insphere(p, a, b, c, d, e, ws):
    """Sign of the in-sphere determinant: +1 inside, -1 outside, 0 on the sphere; exact."""
    s = insphere_filter(p, a, b, c, d, e)
    if s != 0:
        return s
    # a near tie: double-double settles those broken by rounding (five corners of a rotated
    # brick, cospherical but for the rounding of their coordinates), ~10 x cheaper than the
    # exact expansions, which remain for true ties (a lattice) and underflow
    det, scale = _insphere_dd(p, a, b, c, d, e)
    if scale > 1e-250:
        bound = DD_BOUND * scale
        if det > bound:
            return 1
        if det < -bound:
            return -1
    return insphere_exact(p, a, b, c, d, e, ws)


@njit(INT(_PTS, INT, INT, INT, INT, INT, WS), **JIT)
def insphere_sos(p, a, b, c, d, e, ws):
    """:func:`insphere` with ties broken by the symbolic perturbation (never 0).

    Raising the lifted coordinate of point i by eps_i adds eps_i times a cofactor to the
    determinant: +orient(e, b, c, d) for a, -orient(e, a, c, d) for b, +orient(e, a, b, d) for c,
    -orient(e, a, b, c) for d and -orient(a, b, c, d) for e. The point with the largest index has
    the largest eps_i, so the cofactors are tried in decreasing index.
    """
    s = insphere(p, a, b, c, d, e, ws)
    if s != 0:
        return s  # +1, -1, or 2 (workspace overflow: unknown)
    idx = np.array([a, b, c, d, e])
    order = np.argsort(-idx)
    for k in range(5):
        j = order[k]
        if j == 0:
            o = orient(p, e, b, c, d, ws)
        elif j == 1:
            o = -orient(p, e, a, c, d, ws)
        elif j == 2:
            o = orient(p, e, a, b, d, ws)
        elif j == 3:
            o = -orient(p, e, a, b, c, ws)
        else:
            o = -orient(p, a, b, c, d, ws)
        if o == 2 or o == -2:
            return 2
        if o != 0:
            return o
    return -1  # unreachable for a tetrahedron of non-zero volume
