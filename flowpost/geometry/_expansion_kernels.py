"""Exact arithmetic on doubles for the geometric predicates
(:mod:`flowpost.geometry._predicates_kernels`): Shewchuk's error-free transformations (Two-Sum,
Two-Product), floating-point expansions (sums of non-overlapping doubles: sum, product, sign, with
Compress; Shewchuk 1997, "Adaptive precision floating-point arithmetic and fast robust geometric
predicates") kept in a caller's workspace, and double-double arithmetic (Joldes, Muller & Popescu
2017).

An expansion is ``(offset, length)`` of its components in the workspace ``ws``, in increasing
magnitude; each operation writes its result at ``top``, the workspace's first free double, and
returns the new top. Slot 0 of ``ws`` flags an overflow: an operation that finds no room sets it
and returns the value 0, and :func:`expansion_sign` then answers 2, "unknown".
"""

from __future__ import annotations

from numba import njit
from numba import types as nt

from flowpost._config import JIT

__all__ = ["WS", "INT", "INT3", "two_sum", "expansion_sum", "expansion_product",
           "expansion_sign", "dd_add", "dd_mul", "dd_minor"]

# One signature per kernel that needs one (issue 30; see flowpost.geometry._predicates_kernels):
# the types of a workspace (C-ordered float64), of an index or length, and of three of them.
WS = nt.float64[::1]
INT = nt.int64
INT3 = nt.UniTuple(nt.int64, 3)

_SPLITTER = 134217729.0  # 2^27 + 1


@njit(**JIT)
def two_sum(a, b):
    """a + b and its rounding error (Knuth's Two-Sum): (x, y) with x + y = a + b exactly."""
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


@njit(INT3(WS, INT, INT, INT, INT, INT, nt.boolean), **JIT)
def expansion_sum(ws, top, eo, en, fo, fn, negate_f):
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
        q, small = two_sum(q, nxt)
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
        s, small = two_sum(q, p0)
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
def expansion_product(ws, top, eo, en, fo, fn):
    """e * f for two expansions, compressed."""
    ao, an = top, 0
    for j in range(fn):
        so, sn, top = _scale(ws, top, eo, en, ws[fo + j])
        ao, an, top = expansion_sum(ws, top, ao, an, so, sn, False)
    return ao, an, top


@njit(INT(WS, INT, INT), **JIT)
def expansion_sign(ws, off, n):
    """Sign of the expansion of length ``n`` at ``off``: +1, -1 or 0; 2 if the workspace
    overflowed."""
    if ws[0] != 0.0:
        return 2  # overflow: unknown
    # components increase in magnitude and do not overlap: the last non-zero one rules
    for i in range(off + n - 1, off - 1, -1):
        if ws[i] > 0.0:
            return 1
        if ws[i] < 0.0:
            return -1
    return 0


@njit(**JIT)
def dd_add(ah, al, bh, bl):
    """Double-double a + b (Joldes, Muller & Popescu 2017, AccurateDWPlusDW: relative error
    below 3 u^2)."""
    sh, sl = two_sum(ah, bh)
    th, tl = two_sum(al, bl)
    sh, sl = _fast_two_sum(sh, sl + th)
    return _fast_two_sum(sh, sl + tl)


@njit(**JIT)
def dd_mul(ah, al, bh, bl):
    """Double-double a * b (relative error below 7 u^2 without a fused multiply-add)."""
    ph, pl = _two_product(ah, bh)
    return _fast_two_sum(ph, pl + (ah * bl + al * bh))


@njit(**JIT)
def dd_minor(ax, axl, ay, ayl, bx, bxl, by, byl):
    """ax by - bx ay in double-double."""
    ph, pl = dd_mul(ax, axl, by, byl)
    qh, ql = dd_mul(bx, bxl, ay, ayl)
    return dd_add(ph, pl, -qh, -ql)
