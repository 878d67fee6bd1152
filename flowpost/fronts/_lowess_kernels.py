"""Numba kernels of the 2-D LOWESS surface fit (see :mod:`flowpost.fronts.lowess`).

The data sit on a tensor grid ``y[j, i]`` at scaled coordinates ``(u[i], v[j])`` (x and t divided by
their scales), both sorted increasingly. Because the grid is a tensor product, the points within a
distance r of a target are inside an index window found by binary search on each axis, so a
neighbourhood costs O(points in the window), not O(all points).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from flowpost._config import JIT, JIT_PARALLEL


@njit(**JIT)
def _window(coord, centre, r):
    """Index range [lo, hi) of the sorted ``coord`` within ``[centre - r, centre + r]``."""
    lo = np.searchsorted(coord, centre - r, side="left")
    hi = np.searchsorted(coord, centre + r, side="right")
    return lo, hi


@njit(**JIT)
def radius_at(u, v, i, j, q, r0, buf):
    """Distance from grid point (i, j) to its q-th nearest grid point (itself included).

    A window of half-width r holds every point closer than r; once it holds at least q points that
    are within r, the q-th smallest distance in the window is the q-th smallest overall. ``buf``
    is scratch space of at least ``len(u) * len(v)`` floats.
    """
    r = r0
    while True:
        ilo, ihi = _window(u, u[i], r)
        jlo, jhi = _window(v, v[j], r)
        m = 0
        inside = 0
        r2 = r * r
        for jj in range(jlo, jhi):
            dv = v[jj] - v[j]
            for ii in range(ilo, ihi):
                du = u[ii] - u[i]
                d2 = du * du + dv * dv
                buf[m] = d2
                m += 1
                if d2 <= r2:
                    inside += 1
        if inside >= q:
            part = np.partition(buf[:m], q - 1)
            return np.sqrt(part[q - 1])
        r *= 1.5


@njit(**JIT_PARALLEL)
def neighbourhood_radius(u, v, q, r0, todo):
    """:func:`radius_at` at every grid point where ``todo`` (nt, nx) is True; NaN elsewhere.

    u (nx,), v (nt,) sorted scaled coordinates; 1 <= q <= nx * nt; r0 > 0 a first guess.
    """
    nx = u.shape[0]
    nt = v.shape[0]
    h = np.full((nt, nx), np.nan)
    for j in prange(nt):
        buf = np.empty(nx * nt)
        for i in range(nx):
            if todo[j, i]:
                h[j, i] = radius_at(u, v, i, j, q, r0, buf)
    return h


@njit(**JIT_PARALLEL)
def local_linear_fit(u, v, y, robust, h, todo):
    """Locally weighted linear fit at every grid point.

    Weights are tricube(d / h[j, i]) * robust[jj, ii]; the fit is the weighted least-squares plane
    in local coordinates (u - u_i, v - v_j), whose value at the target is its intercept. Where the
    3x3 normal matrix is singular (all weighted points on a line), the weighted mean is returned.
    Only points where ``todo`` is True are fitted; the others are NaN. Returns yhat (nt, nx).
    """
    nx = u.shape[0]
    nt = v.shape[0]
    out = np.full((nt, nx), np.nan)
    for j in prange(nt):
        for i in range(nx):
            if not todo[j, i]:
                continue
            hh = h[j, i]
            ilo, ihi = _window(u, u[i], hh)
            jlo, jhi = _window(v, v[j], hh)
            s0 = sa = sb = saa = sab = sbb = sy = say = sby = 0.0
            for jj in range(jlo, jhi):
                b = v[jj] - v[j]
                for ii in range(ilo, ihi):
                    a = u[ii] - u[i]
                    d = np.sqrt(a * a + b * b) / hh
                    if d >= 1.0:
                        continue
                    c = 1.0 - d * d * d
                    w = c * c * c * robust[jj, ii]
                    if w == 0.0:
                        continue
                    yy = y[jj, ii]
                    s0 += w
                    sa += w * a
                    sb += w * b
                    saa += w * a * a
                    sab += w * a * b
                    sbb += w * b * b
                    sy += w * yy
                    say += w * a * yy
                    sby += w * b * yy
            out[j, i] = _intercept(s0, sa, sb, saa, sab, sbb, sy, say, sby)
    return out


@njit(**JIT_PARALLEL)
def solve_normal(s0, sa, sb, saa, sab, sbb, sy, say, sby):
    """Intercept of the 3x3 normal equations given their sums on a grid (all (nt, nx))."""
    nt, nx = s0.shape
    out = np.empty((nt, nx))
    for j in prange(nt):
        for i in range(nx):
            out[j, i] = _intercept(
                s0[j, i], sa[j, i], sb[j, i], saa[j, i], sab[j, i], sbb[j, i],
                sy[j, i], say[j, i], sby[j, i],
            )
    return out


@njit(**JIT)
def _intercept(s0, sa, sb, saa, sab, sbb, sy, say, sby):
    """Intercept of the weighted plane fit from its sums; a line or the mean where it is singular.

    Conditioning is judged on the normal matrix scaled to a unit diagonal, whose determinant
    det / (s0 saa sbb) lies in [0, 1] whatever the units of u and v.
    """
    if s0 <= 0.0:
        return np.nan
    tol = 1e-10
    m00 = saa * sbb - sab * sab
    m01 = sa * sbb - sab * sb
    m02 = sa * sab - saa * sb
    det = s0 * m00 - sa * m01 + sb * m02
    if saa > 0.0 and sbb > 0.0 and det > tol * s0 * saa * sbb:
        # Cramer's rule on [[s0 sa sb] [sa saa sab] [sb sab sbb]] beta = [sy say sby]
        num = sy * m00 - sa * (say * sbb - sab * sby) + sb * (say * sab - saa * sby)
        return num / det
    # the weighted points lie on a line: fit along the axis that still varies
    da = s0 * saa - sa * sa
    db = s0 * sbb - sb * sb
    if saa > 0.0 and da > tol * s0 * saa and (da / (s0 * saa) >= db / (s0 * sbb + 1e-300)):
        return (sy * saa - sa * say) / da
    if sbb > 0.0 and db > tol * s0 * sbb:
        return (sy * sbb - sb * sby) / db
    return sy / s0
