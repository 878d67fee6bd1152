"""LOWESS smoothing of a surface in the (x, t) plane (Mollon et al. 2012, Appendix A1).

The paper smooths the x-density surface with MATLAB's LOWESS surface fit before reading the front
and tail from it. :func:`lowess_2d` is that fit: at every grid point, a linear function of
(x, t) fitted by weighted least squares to the grid points of a neighbourhood, with tricube
weights of the distance (Cleveland 1979; Cleveland & Devlin 1988), optionally made robust by
bisquare re-weighting of the residuals. The neighbourhood is either a fixed ellipse of half-axes
``bandwidth = (dx, dt)`` in m and s (the default, a few segments by a few frames) or, as in
MATLAB and statsmodels, the nearest ``frac`` of the grid points.
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr
from scipy import signal

from flowpost.core.checks import as_array, as_fraction, as_int, as_positive
from flowpost.fronts import _lowess_kernels as _k

__all__ = ["lowess_2d", "default_bandwidth", "BANDWIDTH_SEGMENTS", "BANDWIDTH_FRAMES"]

#: fewest neighbours a local plane is fitted to
MIN_NEIGHBOURS = 4
#: default half-width of the neighbourhood along x, in segments (see docs/algorithms.md)
BANDWIDTH_SEGMENTS = 3.0
#: default half-width of the neighbourhood along t, in frame intervals
BANDWIDTH_FRAMES = 3.0


def _sorted_axis(coord: np.ndarray, name: str) -> None:
    if len(coord) > 1 and not np.all(np.diff(coord) > 0):
        raise ValueError(f"coordinate {name} is not strictly increasing; expected sorted values")


def _step(coord: np.ndarray) -> float:
    """Median spacing of a sorted coordinate; 1.0 when it has a single value."""
    return float(np.median(np.diff(coord))) if len(coord) > 1 else 1.0


def default_bandwidth(density) -> tuple[float, float]:
    """The default neighbourhood of :func:`lowess_2d`: ``(3 segments, 3 frame intervals)``.

    Parameters
    ----------
    density : xarray.DataArray, dims (time, x)
        The surface; the segment width is its ``bin_width`` attribute (m) or else the median
        spacing of ``x``, the frame interval the median spacing of ``time`` (s).

    Returns
    -------
    (dx, dt) : (float, float), m and s
        ``BANDWIDTH_SEGMENTS`` segments and ``BANDWIDTH_FRAMES`` frame intervals: tied to the
        sampling of the surface, never to its extent. A single segment or frame counts as 1 m or
        1 s (the axis then has no neighbours to smooth over).

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> d = xr.DataArray(np.zeros((5, 4)), dims=("time", "x"),
    ...                  coords={"time": np.arange(5) * 0.01, "x": np.arange(4) * 0.01})
    >>> [round(v, 6) for v in default_bandwidth(d)]
    [0.03, 0.03]
    """
    x = as_array(density["x"].values, "density.x", shape=(None,))
    t = as_array(density["time"].values, "density.time", shape=(None,))
    width = density.attrs.get("bin_width")
    width = as_positive(width, "density.attrs['bin_width']") if width is not None else _step(x)
    return BANDWIDTH_SEGMENTS * width, BANDWIDTH_FRAMES * _step(t)


def _pair(value, name: str, what: str) -> tuple[float, float]:
    try:
        n = len(value)
    except TypeError:
        n = None
    if n != 2:
        raise ValueError(f"{name} is {value!r}; expected {what}")
    return as_positive(value[0], f"{name}[0]"), as_positive(value[1], f"{name}[1]")


def lowess_2d(density: xr.DataArray, frac: float | None = None, iterations: int = 0,
              scale: tuple[float, float] | None = None,
              bandwidth: tuple[float, float] | None = None) -> xr.DataArray:
    """Smooth a (time, x) surface by locally weighted linear regression in two variables.

    Definition: the coordinates are scaled, ``u = x / x_scale`` and ``v = t / t_scale``, and each
    grid point p has a bandwidth h(p) in (u, v). With ``bandwidth = (dx, dt)`` (the default) the
    scales are ``dx`` and ``dt`` and h = 1 everywhere: the neighbourhood is the ellipse of
    half-axes dx (m) and dt (s) around p, the same at every point, cut by the grid's edges. With
    ``frac``, the q = floor(frac * n) nearest grid points (n = n_time * n_x points, Euclidean
    distance in (u, v), p itself included) define h(p), the distance to the q-th nearest. Every
    point at distance d < h(p) gets the tricube weight ``(1 - (d / h)^3)^3`` and the plane
    ``a + b (u - u_p) + c (v - v_p)`` is fitted by weighted least squares; the smoothed value is
    a. With ``iterations = k > 0`` the fit is repeated k times with each point's weight
    multiplied by the bisquare ``(1 - (e / 6 m)^2)^2`` of its residual e (m: median absolute
    residual), which makes the surface insensitive to outliers; as in R's ``lowess``, the
    iterations stop early when ``6 m`` falls below 1e-7 of the mean absolute residual. A plane is
    reproduced exactly. Where the weighted points of a neighbourhood are collinear, a line along
    them (or their weighted mean) is fitted instead.

    Parameters
    ----------
    density : xarray.DataArray, dims (time, x)
        The surface (e.g. from :func:`flowpost.x_density`), with increasing ``time`` (s) and ``x`` (m)
        coordinates; they need not be evenly spaced.
    frac : float in (0, 1], optional
        Fraction of the grid points in each local fit (MATLAB's and statsmodels' "span"/"frac").
        With the default scaling, a neighbourhood is roughly a disc of radius
        ``sqrt(frac / pi)`` of both ranges, so it grows with the domain: prefer ``bandwidth``.
        Not with ``bandwidth``.
    iterations : int >= 0
        Number of robustness iterations (0: plain LOWESS).
    scale : (float, float), optional
        With ``frac`` only: ``(x_scale, t_scale)`` in m and s that x and t are divided by.
        Default: their ranges, so both axes span [0, 1] and neither dominates the distance. A
        very large ``t_scale`` makes the fit one-dimensional in x over every frame.
    bandwidth : (float, float), optional
        ``(dx, dt)``: half-widths of the neighbourhood along x (m) and t (s). Default (when
        ``frac`` is not given): :func:`default_bandwidth`, 3 segments by 3 frame intervals. A
        half-width no larger than the grid spacing along an axis leaves that axis unsmoothed.

    Returns
    -------
    smoothed : xarray.DataArray
        Same dims, coordinates and attrs as ``density``; attrs also record ``lowess_iterations``
        and either ``lowess_bandwidth`` ([dx, dt], m and s) or ``lowess_frac`` and
        ``lowess_scale``.

    Notes
    -----
    The cost is about the number of points in a neighbourhood per grid point near the edges
    (direct sums); on an evenly spaced grid the points farther than the bandwidth from every
    edge are fitted at once by FFT. Large ``frac`` on large grids is therefore slow
    (``frac = 0.05`` on 350 x 200: ~2 s).

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> t, x = np.linspace(0, 1, 20), np.linspace(0, 2, 30)
    >>> plane = xr.DataArray(3 + 2 * x[None, :] - t[:, None], dims=("time", "x"),
    ...                      coords={"time": t, "x": x})
    >>> bool(np.allclose(lowess_2d(plane, bandwidth=(0.3, 0.2)), plane))
    True
    >>> bool(np.allclose(lowess_2d(plane, frac=0.05), plane))
    True
    """
    if not isinstance(density, xr.DataArray) or density.dims != ("time", "x"):
        dims = getattr(density, "dims", None)
        raise ValueError(
            f"density has dims {dims!r}; expected an xarray.DataArray with dims ('time', 'x')"
        )
    y = as_array(density.values, "density", shape=(None, None))
    t = as_array(density["time"].values, "density.time", shape=(None,))
    x = as_array(density["x"].values, "density.x", shape=(None,))
    _sorted_axis(t, "time")
    _sorted_axis(x, "x")
    iterations = as_int(iterations, "iterations", minimum=0)
    if frac is not None and bandwidth is not None:
        raise ValueError(f"frac is {frac} and bandwidth is {bandwidth!r}; expected one of them")
    if frac is None:
        if scale is not None:
            raise ValueError(f"scale is {scale!r} without frac; expected scale only with frac "
                             "(bandwidth = (dx, dt) already sets the scales)")
        if bandwidth is None:
            bandwidth = default_bandwidth(density)
        dx, dt = _pair(bandwidth, "bandwidth", "(dx, dt) in m and s, both > 0")
        u = np.ascontiguousarray((x - x[0]) / dx)
        v = np.ascontiguousarray((t - t[0]) / dt)
        smoothed = _fit(u, v, y, None, iterations)
        out = density.copy(data=smoothed)
        out.attrs.update(lowess_bandwidth=[dx, dt], lowess_iterations=iterations)
        return out
    frac = as_fraction(frac, "frac")
    n = y.size
    q = int(frac * n + 1e-10)
    if q < MIN_NEIGHBOURS:
        raise ValueError(
            f"frac is {frac}; frac * {n} grid points gives {q} neighbours, expected at least "
            f"{MIN_NEIGHBOURS}: increase frac"
        )
    if scale is None:
        x_scale = float(x[-1] - x[0]) or 1.0
        t_scale = float(t[-1] - t[0]) or 1.0
    else:
        x_scale, t_scale = _pair(scale, "scale", "(x_scale, t_scale)")
    u = np.ascontiguousarray((x - x[0]) / x_scale)
    v = np.ascontiguousarray((t - t[0]) / t_scale)
    smoothed = _fit(u, v, y, q, iterations)
    out = density.copy(data=smoothed)
    out.attrs.update(lowess_frac=frac, lowess_iterations=iterations, lowess_scale=[x_scale, t_scale])
    return out


def _uniform(c: np.ndarray) -> bool:
    if len(c) < 3:
        return True
    step = np.diff(c)
    return bool(np.all(np.abs(step - step.mean()) <= 1e-9 * abs(step.mean())))


def _fit(u: np.ndarray, v: np.ndarray, y: np.ndarray, q: int | None,
         iterations: int) -> np.ndarray:
    """Smoothed values; ``q`` nearest neighbours set each bandwidth, or (q None) h = 1 in (u, v)."""
    nt, nx = y.shape
    du = (u[-1] - u[0]) / max(nx - 1, 1) or 1.0
    dv = (v[-1] - v[0]) / max(nt - 1, 1) or 1.0
    even = _uniform(u) and _uniform(v)
    if q is None:
        interior = _Interior(du, dv, 1.0, u, v) if even else None
        todo = np.ones(y.shape, dtype=bool) if interior is None else ~interior.mask
        h = np.ones(y.shape)
    else:
        # radius of a disc holding q points of an unbounded grid: a good first window, grown if
        # short
        r0 = max(math.sqrt(q * du * dv / math.pi), du, dv) * 1.2
        interior = _Interior(du, dv, _unbounded_radius(du, dv, q, r0), u, v) if even else None
        todo = np.ones(y.shape, dtype=bool) if interior is None else ~interior.mask
        if interior is None:
            h = _k.neighbourhood_radius(u, v, q, r0, todo)
        else:
            # an evenly spaced grid is symmetric under i -> nx-1-i and j -> nt-1-j, and so is h:
            # compute it on one quadrant and mirror it
            quad = todo.copy()
            quad[(nt + 1) // 2:, :] = False
            quad[:, (nx + 1) // 2:] = False
            h = _k.neighbourhood_radius(u, v, q, r0, quad)
            h = np.fmin(h, h[::-1, :])
            h = np.fmin(h, h[:, ::-1])
    robust = np.ones_like(y)
    yhat = _fit_once(u, v, y, robust, h, todo, interior)
    for _ in range(iterations):
        resid = np.abs(y - yhat)
        m = np.median(resid)
        if 6.0 * m < 1e-7 * float(resid.mean()) or m == 0.0:
            break  # as R's lowess: residuals are already ~0 where the median is, stop re-weighting
        e = resid / (6.0 * m)
        robust = np.where(e < 1.0, (1.0 - e * e) ** 2, 0.0)
        yhat = _fit_once(u, v, y, robust, h, todo, interior)
    return yhat


def _fit_once(u, v, y, robust, h, todo, interior):
    yhat = _k.local_linear_fit(u, v, y, robust, h, todo)
    if interior is not None and interior.mask.any():
        inner = interior.fit(y, robust)
        yhat[interior.mask] = inner[interior.mask]
    return yhat


def _unbounded_radius(du: float, dv: float, q: int, r0: float) -> float:
    """Distance to the q-th nearest point on an unbounded grid of steps (du, dv)."""
    # the radius at the centre of a grid big enough to hold it
    mu = int(math.ceil(4 * r0 / du)) + 1
    mv = int(math.ceil(4 * r0 / dv)) + 1
    gu = du * np.arange(-mu, mu + 1)
    gv = dv * np.arange(-mv, mv + 1)
    buf = np.empty(len(gu) * len(gv))
    return float(_k.radius_at(gu, gv, mu, mv, q, r0, buf))


class _Interior:
    """Fits at grid points whose neighbourhood is the same disc as on an unbounded grid.

    On an evenly spaced grid, a point farther than the bandwidth from every edge has the bandwidth
    and the weight pattern of an unbounded grid, so its nine weighted sums are correlations of
    the data with fixed kernels, done at once for all such points by FFT.
    """

    def __init__(self, du, dv, h, u, v):
        ku = int(math.floor(h / du))
        kv = int(math.floor(h / dv))
        a = du * np.arange(-ku, ku + 1)
        b = dv * np.arange(-kv, kv + 1)
        d = np.hypot(a[None, :], b[:, None]) / h
        w = np.where(d < 1.0, (1.0 - d**3) ** 3, 0.0)
        self.kernels = [w, w * a, w * b[:, None], w * a * a, w * a * b[:, None], w * b[:, None] ** 2]
        # exactly: the disc of radius h lies inside the grid's bounding box
        iu = (u - u[0] >= h) & (u[-1] - u >= h)
        iv = (v - v[0] >= h) & (v[-1] - v >= h)
        self.mask = iv[:, None] & iu[None, :]

    def fit(self, y, robust):
        ry = robust * y
        w, wa, wb, waa, wab, wbb = self.kernels
        s0, sa, sb, saa, sab, sbb = (_corr(robust, k) for k in (w, wa, wb, waa, wab, wbb))
        sy, say, sby = (_corr(ry, k) for k in (w, wa, wb))
        return _k.solve_normal(s0, sa, sb, saa, sab, sbb, sy, say, sby)


def _corr(field: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """sum_k kernel[k] * field[p + k] for every p (zero outside the grid), by FFT."""
    return np.ascontiguousarray(signal.correlate(field, kernel, mode="same", method="fft"))
