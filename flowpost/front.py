"""Front and tail of a flow from its x-density surface (Mollon et al. 2012, Appendix A1).

``X_min(t)`` and ``X_max(t)`` are where the (smoothed) x-density first and last reaches a threshold
along x; their time derivatives are the tail and front velocities.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from statsmodels.nonparametric.smoothers_lowess import lowess as _sm_lowess

from flowpost._validation import as_array, as_fraction, as_int, as_nonnegative

__all__ = ["track_front", "smooth_curve", "threshold_crossings"]


def threshold_crossings(values, x, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """First and last x where each row of ``values`` reaches ``threshold``.

    Parameters
    ----------
    values : (F, B) ndarray of float
        Density at each frame (rows) and segment (columns).
    x : (B,) ndarray of float, m
        Increasing segment centres.
    threshold : float

    Returns
    -------
    x_min, x_max : (F,) ndarray of float, m
        ``x_min`` is linearly interpolated between the last segment below the threshold and the
        first at or above it (scanning from low x), ``x_max`` likewise scanning from high x. A row
        that never reaches the threshold gives NaN; a row already above it at the first (last)
        segment gives that segment's centre.

    Examples
    --------
    >>> import numpy as np
    >>> threshold_crossings(np.array([[0.0, 4, 8, 2]]), np.array([0.0, 1, 2, 3]), 6.0)
    (array([1.5]), array([2.33333333]))
    """
    values = as_array(values, "values", shape=(None, None), finite=False)
    x = as_array(x, "x", shape=(values.shape[1],))
    above = values >= threshold
    any_above = above.any(axis=1)
    n_bins = values.shape[1]
    first = np.argmax(above, axis=1)
    last = n_bins - 1 - np.argmax(above[:, ::-1], axis=1)
    rows = np.arange(len(values))

    def interp(hi_idx: np.ndarray, lo_idx: np.ndarray) -> np.ndarray:
        # hi_idx: first index at/above the threshold; lo_idx: its neighbour below it
        out = x[hi_idx].astype(float)
        ok = any_above & (lo_idx >= 0) & (lo_idx < n_bins)
        lo_c = np.clip(lo_idx, 0, n_bins - 1)
        d_hi = values[rows, hi_idx]
        d_lo = values[rows, lo_c]
        with np.errstate(divide="ignore", invalid="ignore"):
            f = (threshold - d_lo) / (d_hi - d_lo)
        f = np.where(np.isfinite(f), f, 1.0)
        out[ok] = x[lo_c[ok]] + f[ok] * (x[hi_idx[ok]] - x[lo_c[ok]])
        out[~any_above] = np.nan
        return out

    return interp(first, first - 1), interp(last, last + 1)


def smooth_curve(x, y, frac: float, iterations: int = 0, delta: float | None = None) -> np.ndarray:
    """LOWESS smoothing of a 1-D curve with statsmodels, ``delta`` set for speed.

    Parameters
    ----------
    x : (n,) ndarray of float
        Abscissae (need not be sorted).
    y : (n,) ndarray of float
        Ordinates; NaN entries are ignored and stay NaN in the output.
    frac : float in (0, 1]
        Fraction of the points in each local linear fit.
    iterations : int >= 0
        Robustness iterations (statsmodels ``it``).
    delta : float, optional
        statsmodels ``delta``: points closer than it to the last fitted abscissa are linearly
        interpolated instead of fitted. Default: 1 % of the range of x (without it, 100,000 points
        take seconds instead of a fraction of one).

    Returns
    -------
    (n,) ndarray of float
        Smoothed values at ``x``, in the input order.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(0.0, 1.0, 50)
    >>> bool(np.allclose(smooth_curve(x, 2 * x + 1, frac=0.3), 2 * x + 1))
    True
    """
    x = as_array(x, "x", shape=(None,))
    y = as_array(y, "y", shape=(len(x),), finite=False)
    frac = as_fraction(frac, "frac")
    iterations = as_int(iterations, "iterations", minimum=0)
    out = np.full(len(x), np.nan)
    ok = np.isfinite(y)
    if ok.sum() < 2:
        return out
    xs = x[ok]
    if delta is None:
        delta = 0.01 * float(xs.max() - xs.min())
    delta = as_nonnegative(delta, "delta")
    out[ok] = _sm_lowess(
        y[ok], xs, frac=frac, it=iterations, delta=delta, return_sorted=False, is_sorted=False
    )
    return out


def track_front(density, threshold: float = 5.0, smooth_frac: float | None = None) -> xr.Dataset:
    """Tail and front positions and velocities read from an x-density surface.

    Parameters
    ----------
    density : xarray.DataArray, dims (time, x)
        Normally the output of :func:`flowpost.lowess_2d` applied to :func:`flowpost.x_density`.
    threshold : float
        Density (particles per segment) that delimits the flow (paper: 5).
    smooth_frac : float in (0, 1], optional
        If given, ``x_min`` and ``x_max`` are smoothed over time with :func:`smooth_curve` before
        being differentiated. By default they are differentiated as they are (the paper's
        "simple numerical derivation"), which suits a surface already smoothed in (x, t).

    Returns
    -------
    xarray.Dataset over ``time``
        ``x_min``, ``x_max`` (m; see :func:`threshold_crossings`), ``v_tail``, ``v_front`` (m/s):
        ``numpy.gradient`` in time (second-order central differences, one-sided at the ends; valid
        for uneven frame times). A NaN position makes its neighbours' velocities NaN.

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> x = np.arange(0.005, 2.0, 0.01)
    >>> inside = (x[None, :] > 0.1 + 0.5 * t[:, None]) & (x[None, :] < 0.5 + 1.0 * t[:, None])
    >>> d = xr.DataArray(10.0 * inside, dims=("time", "x"), coords={"time": t, "x": x})
    >>> fr = track_front(d, threshold=5.0)
    >>> round(float(fr.v_front.mean()), 9), round(float(fr.v_tail.mean()), 9)
    (1.0, 0.5)
    """
    if not isinstance(density, xr.DataArray) or density.dims != ("time", "x"):
        dims = getattr(density, "dims", None)
        raise ValueError(
            f"density has dims {dims!r}; expected an xarray.DataArray with dims ('time', 'x')"
        )
    threshold = float(threshold)
    if not np.isfinite(threshold):
        raise ValueError(f"threshold is {threshold}; expected a finite number")
    time = as_array(density["time"].values, "density.time", shape=(None,))
    x = as_array(density["x"].values, "density.x", shape=(None,))
    if len(x) > 1 and not np.all(np.diff(x) > 0):
        raise ValueError("density.x is not strictly increasing; expected sorted segment centres")
    values = as_array(density.values, "density", shape=(None, None), finite=False)
    x_min, x_max = threshold_crossings(values, x, threshold)
    if smooth_frac is not None:
        x_min = smooth_curve(time, x_min, smooth_frac)
        x_max = smooth_curve(time, x_max, smooth_frac)
    if len(time) >= 2:
        v_tail = np.gradient(x_min, time)
        v_front = np.gradient(x_max, time)
    else:
        v_tail = np.full(len(time), np.nan)
        v_front = np.full(len(time), np.nan)
    return xr.Dataset(
        {
            "x_min": ("time", x_min, {"units": "m", "long_name": "tail position"}),
            "x_max": ("time", x_max, {"units": "m", "long_name": "front position"}),
            "v_tail": ("time", v_tail, {"units": "m/s", "long_name": "tail velocity"}),
            "v_front": ("time", v_front, {"units": "m/s", "long_name": "front velocity"}),
        },
        coords={"time": ("time", time, {"units": "s"})},
        attrs={"threshold": threshold},
    )
