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
always the exact sign of the determinant of the input doubles.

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

# One signature per predicate and helper (issue 30): the callers pass int32 indices (the
# triangulation's int32 arrays), int64 ones and literal constants, each of which would compile a
# specialisation of its own (seven of ``orient``); with an explicit signature they are converted
# at the call instead. Points are C-ordered (n, 3) float64, workspaces C-ordered float64.
_PTS = nt.float64[:, ::1]
_WS = nt.float64[::1]
_IDX = nt.int64[::1]
_I = nt.int64
_I3 = nt.UniTuple(nt.int64, 3)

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
_SPLITTER = 134217729.0  # 2^27 + 1


@njit(**JIT)
def _two_sum(a, b):
    x = a + b
    bv = x - a
    av = x - bv
    return x, (a - av) + (b - bv)


@njit(**JIT)
def _fast_two_sum(a, b):
    x = a + b
    return x, b - (x - a)


@njit(**JIT)
def _split(a):
    c = _SPLITTER * a
    hi = c - (c - a)
    return hi, a - hi


@njit(**JIT)
def _two_product(a, b):
    x = a * b
    ahi, alo = _split(a)
    bhi, blo = _split(b)
    err = x - ahi * bhi
    err -= alo * bhi
    err -= ahi * blo
    return x, alo * blo - err


#: doubles in the workspace of one exact evaluation (slot 0 flags an overflow)
WORKSPACE = 1 << 14


@njit(**JIT)
def _reserve(ws, top, size):
    """Start of ``size`` free doubles at ``top``, or -1 (and the overflow flag) if none."""
    if top + size > ws.shape[0]:
        ws[0] = 1.0
        return -1
    return top


@njit(**JIT)
def _compress(ws, off, n):
    """Shewchuk's Compress, in place: the same value in few non-overlapping components."""
    if n <= 1:
        return n
    bottom = off + n - 1
    q = ws[bottom]
    for i in range(off + n - 2, off - 1, -1):
        qn, small = _fast_two_sum(q, ws[i])
        if small != 0.0:
            ws[bottom] = qn
            bottom -= 1
            q = small
        else:
            q = qn
    top = off
    for i in range(bottom + 1, off + n):
        qn, small = _fast_two_sum(ws[i], q)
        if small != 0.0:
            ws[top] = small
            top += 1
        q = qn
    ws[top] = q
    return top + 1 - off


@njit(_I3(_WS, _I, _I, _I, _I, _I, nt.boolean), **JIT)
def _sum(ws, top, eo, en, fo, fn, negate_f):
    """e + f (or e - f): Shewchuk's Fast-Expansion-Sum with zero elimination, then compressed.
    Returns (offset, length, new top); length 0 is the value 0."""
    h = _reserve(ws, top, en + fn + 1)
    if h < 0:
        return top, 0, top
    sf = -1.0 if negate_f else 1.0
    if fn == 0:
        for i in range(en):
            ws[h + i] = ws[eo + i]
        return h, en, h + en
    if en == 0:
        for i in range(fn):
            ws[h + i] = sf * ws[fo + i]
        return h, fn, h + fn
    ei = 0
    fi = 0
    enow = ws[eo]
    fnow = sf * ws[fo]
    # merge by magnitude; each step adds the smaller next component to the running sum q
    if (fnow > enow) == (fnow > -enow):
        q = enow
        ei += 1
    else:
        q = fnow
        fi += 1
    n = 0
    while ei < en or fi < fn:
        if fi >= fn:
            nxt = ws[eo + ei]
            ei += 1
        elif ei >= en:
            nxt = sf * ws[fo + fi]
            fi += 1
        else:
            enow = ws[eo + ei]
            fnow = sf * ws[fo + fi]
            if (fnow > enow) == (fnow > -enow):
                nxt = enow
                ei += 1
            else:
                nxt = fnow
                fi += 1
        q, small = _two_sum(q, nxt)
        if small != 0.0:
            ws[h + n] = small
            n += 1
    if q != 0.0 or n == 0:
        ws[h + n] = q
        n += 1
    n = _compress(ws, h, n)
    return h, n, h + n


@njit(**JIT)
def _scale(ws, top, eo, en, b):
    """e * b for a double b (Scale-Expansion with zero elimination)."""
    h = _reserve(ws, top, 2 * en + 1)
    if h < 0 or en == 0:
        return top, 0, top
    n = 0
    q, small = _two_product(ws[eo], b)
    if small != 0.0:
        ws[h + n] = small
        n += 1
    for i in range(1, en):
        p1, p0 = _two_product(ws[eo + i], b)
        s, small = _two_sum(q, p0)
        if small != 0.0:
            ws[h + n] = small
            n += 1
        q, small = _fast_two_sum(p1, s)
        if small != 0.0:
            ws[h + n] = small
            n += 1
    if q != 0.0:
        ws[h + n] = q
        n += 1
    return h, n, h + n


@njit(**JIT)
def _mul(ws, top, eo, en, fo, fn):
    """e * f for two expansions, compressed."""
    ao, an = top, 0
    for j in range(fn):
        so, sn, top = _scale(ws, top, eo, en, ws[fo + j])
        ao, an, top = _sum(ws, top, ao, an, so, sn, False)
    return ao, an, top


@njit(_I(_WS, _I, _I), **JIT)
def _sign(ws, off, n):
    if ws[0] != 0.0:
        return 2  # overflow: unknown
    # components increase in magnitude and do not overlap: the last non-zero one rules
    for i in range(off + n - 1, off - 1, -1):
        if ws[i] > 0.0:
            return 1
        if ws[i] < 0.0:
            return -1
    return 0


@njit(_I(_WS, _PTS, _IDX, _I, _IDX, _IDX), **JIT)
def _diffs(ws, p, rows, origin, co, cn):
    """Exact p[rows[k], j] - p[origin, j] as expansions: component 3k + j at ws[co[3k + j]],
    of length cn[3k + j] (1 where the floating-point difference is exact, else 2)."""
    for k in range(rows.shape[0]):
        for j in range(3):
            hi, lo = _two_sum(p[rows[k], j], -p[origin, j])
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


@njit(_I3(_WS, _I, _IDX, _IDX, _I, _I, _I), **JIT)
def _det3_exact(ws, top, co, cn, u, v, w):
    """det of the difference vectors u, v, w (indices k of :func:`_diffs`)."""
    u, v, w = 3 * u, 3 * v, 3 * w
    ao, an, top = _mul(ws, top, co[v + 1], cn[v + 1], co[w + 2], cn[w + 2])
    bo, bn, top = _mul(ws, top, co[v + 2], cn[v + 2], co[w + 1], cn[w + 1])
    m0o, m0n, top = _sum(ws, top, ao, an, bo, bn, True)
    ao, an, top = _mul(ws, top, co[v], cn[v], co[w + 2], cn[w + 2])
    bo, bn, top = _mul(ws, top, co[v + 2], cn[v + 2], co[w], cn[w])
    m1o, m1n, top = _sum(ws, top, ao, an, bo, bn, True)
    ao, an, top = _mul(ws, top, co[v], cn[v], co[w + 1], cn[w + 1])
    bo, bn, top = _mul(ws, top, co[v + 1], cn[v + 1], co[w], cn[w])
    m2o, m2n, top = _sum(ws, top, ao, an, bo, bn, True)
    ao, an, top = _mul(ws, top, co[u], cn[u], m0o, m0n)
    bo, bn, top = _mul(ws, top, co[u + 1], cn[u + 1], m1o, m1n)
    ao, an, top = _sum(ws, top, ao, an, bo, bn, True)
    bo, bn, top = _mul(ws, top, co[u + 2], cn[u + 2], m2o, m2n)
    return _sum(ws, top, ao, an, bo, bn, False)


@njit(_I3(_WS, _I, _IDX, _IDX, _I), **JIT)
def _lift(ws, top, co, cn, u):
    """|u|^2 of the difference vector u."""
    u = 3 * u
    ao, an, top = _mul(ws, top, co[u], cn[u], co[u], cn[u])
    bo, bn, top = _mul(ws, top, co[u + 1], cn[u + 1], co[u + 1], cn[u + 1])
    ao, an, top = _sum(ws, top, ao, an, bo, bn, False)
    bo, bn, top = _mul(ws, top, co[u + 2], cn[u + 2], co[u + 2], cn[u + 2])
    return _sum(ws, top, ao, an, bo, bn, False)


@njit(_I(_PTS, _I, _I, _I, _I, _WS), **JIT)
def orient_exact(p, a, b, c, d, ws):
    """Exact sign of det(b - a, c - a, d - a); 2 if the workspace ``ws`` overflowed."""
    ws[0] = 0.0
    co = np.empty(9, dtype=np.int64)
    cn = np.empty(9, dtype=np.int64)
    top = _diffs(ws, p, np.array([b, c, d]), a, co, cn)
    o, n, top = _det3_exact(ws, top, co, cn, 0, 1, 2)
    return _sign(ws, o, n)


@njit(_I(_PTS, _I, _I, _I, _I), **JIT)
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


@njit(_I(_PTS, _I, _I, _I, _I, _WS), **JIT)
def orient(p, a, b, c, d, ws):
    """Sign of det(b - a, c - a, d - a): +1, -1 or 0, exact."""
    s = orient_filter(p, a, b, c, d)
    if s != 0:
        return s
    return orient_exact(p, a, b, c, d, ws)


@njit(_I(_PTS, _I, _I, _I, _I, _I, _WS), **JIT)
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
        uo, un, top = _mul(ws, top, lo, ln, mo, mn)
        so, sn, top = _sum(ws, top, so, sn, uo, un, k % 2 == 1)
    return _sign(ws, so, sn)


@njit(**JIT)
def _dd_add(ah, al, bh, bl):
    """Double-double a + b (Joldes, Muller & Popescu 2017, AccurateDWPlusDW: relative error
    below 3 u^2)."""
    sh, sl = _two_sum(ah, bh)
    th, tl = _two_sum(al, bl)
    sh, sl = _fast_two_sum(sh, sl + th)
    return _fast_two_sum(sh, sl + tl)


@njit(**JIT)
def _dd_mul(ah, al, bh, bl):
    """Double-double a * b (relative error below 7 u^2 without a fused multiply-add)."""
    ph, pl = _two_product(ah, bh)
    return _fast_two_sum(ph, pl + (ah * bl + al * bh))


@njit(**JIT)
def _dd_minor(ax, axl, ay, ayl, bx, bxl, by, byl):
    """ax by - bx ay in double-double."""
    ph, pl = _dd_mul(ax, axl, by, byl)
    qh, ql = _dd_mul(bx, bxl, ay, ayl)
    return _dd_add(ph, pl, -qh, -ql)


@njit(nt.UniTuple(nt.float64, 2)(_PTS, _I, _I, _I, _I, _I), **JIT)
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
            hi, lo = _two_sum(p[i, j], -p[e, j])
            r[6 * k + 2 * j] = hi
            r[6 * k + 2 * j + 1] = lo
    ax, axl, ay, ayl, az, azl = r[0], r[1], r[2], r[3], r[4], r[5]
    bx, bxl, by, byl, bz, bzl = r[6], r[7], r[8], r[9], r[10], r[11]
    cx, cxl, cy, cyl, cz, czl = r[12], r[13], r[14], r[15], r[16], r[17]
    dx, dxl, dy, dyl, dz, dzl = r[18], r[19], r[20], r[21], r[22], r[23]
    ab, abl = _dd_minor(ax, axl, ay, ayl, bx, bxl, by, byl)
    bc, bcl = _dd_minor(bx, bxl, by, byl, cx, cxl, cy, cyl)
    cd, cdl = _dd_minor(cx, cxl, cy, cyl, dx, dxl, dy, dyl)
    da, dal = _dd_minor(dx, dxl, dy, dyl, ax, axl, ay, ayl)
    ac, acl = _dd_minor(ax, axl, ay, ayl, cx, cxl, cy, cyl)
    bd, bdl = _dd_minor(bx, bxl, by, byl, dx, dxl, dy, dyl)
    # bcd = bz cd - cz bd + dz bc
    h1, l1 = _dd_mul(bz, bzl, cd, cdl)
    h2, l2 = _dd_mul(cz, czl, bd, bdl)
    h3, l3 = _dd_mul(dz, dzl, bc, bcl)
    h1, l1 = _dd_add(h1, l1, -h2, -l2)
    bcd, bcdl = _dd_add(h1, l1, h3, l3)
    # acd = az cd + cz da + dz ac
    h1, l1 = _dd_mul(az, azl, cd, cdl)
    h2, l2 = _dd_mul(cz, czl, da, dal)
    h3, l3 = _dd_mul(dz, dzl, ac, acl)
    h1, l1 = _dd_add(h1, l1, h2, l2)
    acd, acdl = _dd_add(h1, l1, h3, l3)
    # abd = az bd + bz da + dz ab
    h1, l1 = _dd_mul(az, azl, bd, bdl)
    h2, l2 = _dd_mul(bz, bzl, da, dal)
    h3, l3 = _dd_mul(dz, dzl, ab, abl)
    h1, l1 = _dd_add(h1, l1, h2, l2)
    abd, abdl = _dd_add(h1, l1, h3, l3)
    # abc = az bc - bz ac + cz ab
    h1, l1 = _dd_mul(az, azl, bc, bcl)
    h2, l2 = _dd_mul(bz, bzl, ac, acl)
    h3, l3 = _dd_mul(cz, czl, ab, abl)
    h1, l1 = _dd_add(h1, l1, -h2, -l2)
    abc, abcl = _dd_add(h1, l1, h3, l3)
    mx = max(abs(ax), abs(bx), abs(cx), abs(dx))
    my = max(abs(ay), abs(by), abs(cy), abs(dy))
    mz = max(abs(az), abs(bz), abs(cz), abs(dz))
    scale = 24.0 * (mx * mx + my * my + mz * mz) * (mx * my * mz)
    det_h = 0.0
    det_l = 0.0
    for k in range(4):
        o = 6 * k
        h1, l1 = _dd_mul(r[o], r[o + 1], r[o], r[o + 1])
        h2, l2 = _dd_mul(r[o + 2], r[o + 3], r[o + 2], r[o + 3])
        h3, l3 = _dd_mul(r[o + 4], r[o + 5], r[o + 4], r[o + 5])
        h1, l1 = _dd_add(h1, l1, h2, l2)
        lh, ll = _dd_add(h1, l1, h3, l3)
        if k == 0:
            th, tl = _dd_mul(lh, ll, bcd, bcdl)
        elif k == 1:
            th, tl = _dd_mul(lh, ll, -acd, -acdl)
        elif k == 2:
            th, tl = _dd_mul(lh, ll, abd, abdl)
        else:
            th, tl = _dd_mul(lh, ll, -abc, -abcl)
        det_h, det_l = _dd_add(det_h, det_l, th, tl)
    return det_h, scale


@njit(_I(_PTS, _I, _I, _I, _I, _I), **JIT)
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


@njit(_I(_PTS, _I, _I, _I, _I, _I, _WS), **JIT)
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


@njit(_I(_PTS, _I, _I, _I, _I, _I, _WS), **JIT)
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
