"""Front and tail of a flow from its x-density surface (Mollon et al. 2012, Appendix A1).

``X_min(t)`` and ``X_max(t)`` are where the (smoothed) x-density first and last reaches a threshold
along x; their time derivatives are the tail and front velocities. :func:`front_on_plane` reads
from the per-frame front the curve of Fig. 5b: the front's velocity against its position on the
horizontal plane, non-decreasing in X and never negative.

The front on the horizontal plane, :func:`front_on_plane` and :func:`decelerating_fit`, is
:mod:`flowpost.fronts.plane` (its names are offered here too).
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from statsmodels.nonparametric.smoothers_lowess import lowess as _sm_lowess

from flowpost.core.checks import as_array, as_finite, as_fraction, as_int, as_nonnegative, as_positive
from flowpost.fronts.density import as_frames, kept_frames
from flowpost.fronts.lowess import lowess_2d
from flowpost.fronts.plane import PLANE_BANDWIDTH, decelerating_fit, front_on_plane

__all__ = ["track_front", "particle_front", "front_from_crossings", "window_crossings",
           "smooth_curve", "decelerating_fit", "threshold_crossings", "front_on_plane",
           "PLANE_BANDWIDTH"]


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


def smooth_curve(x, y, frac: float | None = None, iterations: int = 0,
                 delta: float | None = None, bandwidth: float | None = None) -> np.ndarray:
    """LOWESS smoothing of a 1-D curve: over a fixed ``bandwidth``, or the nearest ``frac``.

    Parameters
    ----------
    x : (n,) ndarray of float
        Abscissae (need not be sorted; strictly increasing once sorted when ``bandwidth`` is
        given).
    y : (n,) ndarray of float
        Ordinates; NaN entries are ignored and stay NaN in the output.
    frac : float in (0, 1], optional
        Fraction of the points in each local linear fit (statsmodels ``lowess``).
    iterations : int >= 0
        Robustness iterations (statsmodels ``it``; bisquare re-weighting of the residuals).
    delta : float, optional
        With ``frac``: statsmodels ``delta``; points closer than it to the last fitted abscissa
        are linearly interpolated instead of fitted. Default: 1 % of the range of x (without it,
        100,000 points take seconds instead of a fraction of one).
    bandwidth : float, optional
        Half-width of every local fit, in the units of ``x``: the line fitted at x0 to the points
        with ``|x - x0| < bandwidth``, tricube weights (:func:`flowpost.lowess_2d` on one
        column). Exactly one of ``frac`` and ``bandwidth`` is given.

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
    >>> bool(np.allclose(smooth_curve(x, 2 * x + 1, bandwidth=0.1), 2 * x + 1))
    True
    """
    x = as_array(x, "x", shape=(None,))
    y = as_array(y, "y", shape=(len(x),), finite=False)
    if (frac is None) == (bandwidth is None):
        raise ValueError(f"frac is {frac} and bandwidth is {bandwidth}; expected exactly one")
    iterations = as_int(iterations, "iterations", minimum=0)
    out = np.full(len(x), np.nan)
    ok = np.isfinite(y)
    if bandwidth is not None:
        bandwidth = as_positive(bandwidth, "bandwidth")
        order = np.argsort(x, kind="stable")
        xs = x[order]
        if len(xs) > 1 and not np.all(np.diff(xs) > 0):
            raise ValueError("x has repeated values; expected distinct abscissae with bandwidth")
        keep = order[ok[order]]
        if len(keep) == 0:
            return out
        # a curve is a surface of one column: the same local linear fit, weights and robustness
        col = xr.DataArray(y[keep, None], dims=("time", "x"),
                           coords={"time": x[keep], "x": [0.0]})
        out[keep] = lowess_2d(col, iterations=iterations,
                              bandwidth=(1.0, bandwidth)).values[:, 0]
        return out
    frac = as_fraction(frac, "frac")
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


def track_front(density: xr.DataArray, threshold: float = 5.0, smooth_frac: float | None = None,
                smooth_bandwidth: float | None = None, iterations: int = 0) -> xr.Dataset:
    """Tail and front positions and velocities read from an x-density surface.

    Parameters
    ----------
    density : xarray.DataArray, dims (time, x)
        The raw :func:`flowpost.x_density` with ``smooth_bandwidth`` (what
        :func:`flowpost.analyse` does), or a surface already smoothed by
        :func:`flowpost.lowess_2d` (the paper's reading; its crossings lead a step-like front by
        about half the neighbourhood, see docs/algorithms.md).
    threshold : float
        Density (particles per segment) that delimits the flow (paper: 5).
    smooth_frac : float in (0, 1], optional
        If given, ``x_min`` and ``x_max`` are smoothed over time with :func:`smooth_curve`
        (nearest fraction of the frames) before being differentiated.
    smooth_bandwidth : float, s, optional
        If given, ``x_min`` and ``x_max`` are smoothed over time by a local linear fit over
        ``|t - t0| < smooth_bandwidth`` (:func:`smooth_curve` with ``bandwidth``). Not with
        ``smooth_frac``. With neither, the crossings are differentiated as they are (the paper's
        "simple numerical derivation"), which suits a surface already smoothed in (x, t).
    iterations : int >= 0
        Robustness iterations of that time smoothing.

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
    threshold = as_finite(threshold, "threshold")
    time = as_array(density["time"].values, "density.time", shape=(None,))
    x = as_array(density["x"].values, "density.x", shape=(None,))
    if len(x) > 1 and not np.all(np.diff(x) > 0):
        raise ValueError("density.x is not strictly increasing; expected sorted segment centres")
    values = as_array(density.values, "density", shape=(None, None), finite=False)
    x_min, x_max = threshold_crossings(values, x, threshold)
    return _front_dataset(time, x_min, x_max, threshold, smooth_frac, smooth_bandwidth,
                          iterations, {})


def window_crossings(x_by_frame, width: float = 0.01, threshold: float = 5.0,
                     kept=None) -> tuple[np.ndarray, np.ndarray]:
    """Rear-most and front-most particles with a segment's worth of particles beside them.

    Definition: at each frame, ``x_max`` is the largest particle x such that the segment
    ``(x - width, x]`` behind it holds at least ``threshold`` particles (itself included), and
    ``x_min`` the smallest x such that ``[x, x + width)`` ahead of it does. This is the threshold
    of the paper's x-density (particles per segment) read with a segment that slides along x
    instead of fixed bins, so it is a particle's position, never ahead of the flow, and a
    step-like front is found at its foremost particle whatever the bins' alignment.

    Parameters
    ----------
    x_by_frame : (F, N) ndarray of float, m, or list of F 1-D arrays
        x of the particle centres at each frame.
    width : float, m
        Segment length (the x-density's ``bin_width``).
    threshold : float
        Particles per segment that delimit the flow (paper: 5).
    kept : (F, N) ndarray of bool or list of F 1-D bool arrays, optional
        Which particles count (e.g. :func:`flowpost.evict_isolated` at each frame).

    Returns
    -------
    x_min, x_max : (F,) ndarray of float, m
        NaN at a frame where no segment holds ``threshold`` particles.

    Examples
    --------
    >>> import numpy as np
    >>> window_crossings([np.array([0.0, 0.001, 0.002, 0.05, 0.1])], width=0.01, threshold=3)
    (array([0.]), array([0.002]))
    """
    frames = as_frames(x_by_frame, "x_by_frame", np.float64)
    width = as_positive(width, "width")
    threshold = as_finite(threshold, "threshold")
    frames = kept_frames(frames, kept)
    x_min = np.full(len(frames), np.nan)
    x_max = np.full(len(frames), np.nan)
    for i, f in enumerate(frames):
        s = np.sort(f[np.isfinite(f)])
        k = np.arange(len(s))
        behind = k - np.searchsorted(s, s - width, side="right") + 1   # in (x - width, x]
        ahead = np.searchsorted(s, s + width, side="left") - k         # in [x, x + width)
        if np.any(behind >= threshold):
            x_max[i] = s[behind >= threshold][-1]
            x_min[i] = s[ahead >= threshold][0]
    return x_min, x_max


def particle_front(x_by_frame, time, threshold: float = 5.0, width: float = 0.01, kept=None,
                   smooth_bandwidth: float | None = None, iterations: int = 0) -> xr.Dataset:
    """Tail and front read from the particles (:func:`window_crossings`), smoothed over time.

    What :func:`flowpost.analyse` uses for X_min(t) and X_max(t); see docs/algorithms.md for the
    measurements that chose it over the crossings of the LOWESS surface.

    Parameters
    ----------
    x_by_frame : (F, N) ndarray of float, m, or list of F 1-D arrays
        x of the particle centres at each frame.
    time : (F,) ndarray of float, s
        Increasing frame times.
    threshold : float
        Particles per segment that delimit the flow (paper: 5).
    width : float, m
        Segment length.
    kept : (F, N) ndarray of bool or list of F 1-D bool arrays, optional
        Which particles count.
    smooth_bandwidth : float, s, optional
        Half-width of the local linear fit over time (:func:`smooth_curve`); default none.
    iterations : int >= 0
        Its robustness iterations.

    Returns
    -------
    xarray.Dataset over ``time``
        As :func:`track_front`: ``x_min``, ``x_max`` (m), ``v_tail``, ``v_front`` (m/s), and
        the unsmoothed ``x_min_raw`` and ``x_max_raw`` (m).

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> x = 0.2 * t[:, None] + np.linspace(0.0, 0.5, 500)[None, :]    # 10 per 1 cm segment
    >>> fr = particle_front(x, t, smooth_bandwidth=0.3)
    >>> round(float(fr.x_max[-1]), 9), round(float(fr.v_front.mean()), 9)
    (0.7, 0.2)
    """
    x_min, x_max = window_crossings(x_by_frame, width, threshold, kept)
    return front_from_crossings(time, x_min, x_max, threshold=threshold, width=width,
                                smooth_bandwidth=smooth_bandwidth, iterations=iterations)


def front_from_crossings(time, x_min, x_max, threshold: float = 5.0, width: float = 0.01,
                         smooth_bandwidth: float | None = None,
                         iterations: int = 0) -> xr.Dataset:
    """:func:`particle_front` from its per-frame :func:`window_crossings`, computed elsewhere.

    A frame's crossings need that frame alone, so :func:`flowpost.analyse` computes them
    frame by frame (in its workers) and joins them here: the same Dataset as
    ``particle_front(x_by_frame, time, ...)`` without every frame's positions in memory.

    Parameters
    ----------
    time : (F,) ndarray of float, s
        Increasing frame times.
    x_min, x_max : (F,) ndarray of float, m
        ``window_crossings(...)`` of each frame (NaN where no segment holds ``threshold``).
    threshold, width
        Those the crossings were read with (recorded in the attrs).
    smooth_bandwidth : float, s, optional
        As for :func:`particle_front`.
    iterations : int >= 0
        As for :func:`particle_front`.

    Returns
    -------
    xarray.Dataset over ``time``
        As :func:`particle_front`.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> fr = front_from_crossings(t, 0.1 * t, 0.5 + 0.2 * t)
    >>> round(float(fr.v_front.mean()), 9), round(float(fr.v_tail.mean()), 9)
    (0.2, 0.1)
    """
    time = as_array(time, "time", shape=(None,))
    if len(time) > 1 and not np.all(np.diff(time) > 0):
        raise ValueError("time is not strictly increasing; expected sorted frame times")
    x_min = as_array(x_min, "x_min", shape=(None,), finite=False)
    x_max = as_array(x_max, "x_max", shape=(len(x_min),), finite=False)
    if len(x_min) != len(time):
        raise ValueError(f"time has {len(time)} values; expected {len(x_min)} (one per frame)")
    return _front_dataset(time, x_min, x_max, float(threshold), None, smooth_bandwidth,
                          iterations, {"width": width})


def _front_dataset(time, x_min, x_max, threshold, smooth_frac, smooth_bandwidth, iterations,
                   attrs) -> xr.Dataset:
    """Smooth the crossings over time (if asked), differentiate them, name the results."""
    if smooth_bandwidth is not None:
        smooth_bandwidth = as_positive(smooth_bandwidth, "smooth_bandwidth")
    iterations = as_int(iterations, "iterations", minimum=0)
    if smooth_frac is not None and smooth_bandwidth is not None:
        raise ValueError(f"smooth_frac is {smooth_frac} and smooth_bandwidth is "
                         f"{smooth_bandwidth}; expected at most one")
    raw_min, raw_max = x_min, x_max
    if smooth_frac is not None or smooth_bandwidth is not None:
        x_min = smooth_curve(time, x_min, smooth_frac, iterations, bandwidth=smooth_bandwidth)
        x_max = smooth_curve(time, x_max, smooth_frac, iterations, bandwidth=smooth_bandwidth)
    if len(time) >= 2:
        v_tail = np.gradient(x_min, time)
        v_front = np.gradient(x_max, time)
    else:
        v_tail = np.full(len(time), np.nan)
        v_front = np.full(len(time), np.nan)
    smoothing = {}
    if smooth_bandwidth is not None:
        smoothing = {"smooth_bandwidth": smooth_bandwidth, "smooth_iterations": iterations}
    elif smooth_frac is not None:
        smoothing = {"smooth_frac": smooth_frac, "smooth_iterations": iterations}
    return xr.Dataset(
        {
            "x_min": ("time", x_min, {"units": "m", "long_name": "tail position"}),
            "x_max": ("time", x_max, {"units": "m", "long_name": "front position"}),
            "v_tail": ("time", v_tail, {"units": "m/s", "long_name": "tail velocity"}),
            "v_front": ("time", v_front, {"units": "m/s", "long_name": "front velocity"}),
            "x_min_raw": ("time", raw_min, {"units": "m",
                                            "long_name": "tail position, per frame"}),
            "x_max_raw": ("time", raw_max, {"units": "m",
                                            "long_name": "front position, per frame"}),
        },
        coords={"time": ("time", time, {"units": "s"})},
        attrs={"threshold": threshold, **attrs, **smoothing},
    )
