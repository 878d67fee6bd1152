"""Front and tail of a flow from its x-density surface (Mollon et al. 2012, Appendix A1).

``X_min(t)`` and ``X_max(t)`` are where the (smoothed) x-density first and last reaches a threshold
along x; their time derivatives are the tail and front velocities. :func:`front_on_plane` reads
from the per-frame front the curve of Fig. 5b: the front's velocity against its position on the
horizontal plane, non-decreasing in X and never negative.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from scipy.optimize import isotonic_regression
from statsmodels.nonparametric.smoothers_lowess import lowess as _sm_lowess

from flowpost.core.checks import as_array, as_fraction, as_int, as_nonnegative, as_positive
from flowpost.fronts.density import as_frames, kept_frames
from flowpost.fronts.lowess import lowess_2d

__all__ = ["track_front", "particle_front", "front_from_crossings", "window_crossings",
           "smooth_curve", "decelerating_fit", "threshold_crossings", "front_on_plane",
           "PLANE_BANDWIDTH"]

#: default half-width in time of the local line of :func:`front_on_plane`, s (docs/algorithms.md)
PLANE_BANDWIDTH = 0.05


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
    threshold = _finite(threshold, "threshold")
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
    threshold = _finite(threshold, "threshold")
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


def front_on_plane(time, x_front, transition_x: float = 0.0, stop_time: float | None = None,
                   bandwidth: float = PLANE_BANDWIDTH) -> xr.Dataset:
    """The front's velocity against its position on the horizontal plane (Fig. 5b).

    Definition: the curve's frames run from the front's arrival, the first frame whose
    ``x_front`` is at or beyond ``transition_x``, to the stop, the last frame at or before
    ``stop_time``; frames without a front (NaN) are left out. Over those frames the position
    ``x`` is the least-squares fit of ``x_front - transition_x`` that is non-decreasing and
    >= 0 (isotonic regression by pool adjacent violators, clipped at 0), and the velocity at t0
    is the slope of the straight line fitted by weighted least squares to ``x`` over
    ``|t - t0| < bandwidth``, with tricube weights ``(1 - (|t - t0| / bandwidth)^3)^3``. So ``x``
    never steps back and stays tied to the per-frame front (a mean of its values over a few
    frames wherever it steps back; within E of a non-decreasing truth that the front follows to
    within E); and the velocity is >= 0 exactly: the weighted covariance of two sequences that
    both increase (t and x) is non-negative (Chebyshev's sum inequality), summed here as terms
    that are each >= 0, so rounding cannot flip its sign.

    Parameters
    ----------
    time : (F,) ndarray of float, s
        Increasing frame times.
    x_front : (F,) ndarray of float, m
        Front position at each frame, unsmoothed (``x_max_raw`` of :func:`particle_front`; NaN:
        no front at that frame).
    transition_x : float, m
        X of the transition line between the slope and the horizontal plane.
    stop_time : float, s, optional
        When the motion stops (e.g. :func:`flowpost.energy.stop_time`); None or NaN: the run's
        last frame.
    bandwidth : float, s
        Half-width in time of each local line; more than the median frame interval, so that a
        line holds two frames. Default :data:`PLANE_BANDWIDTH` (0.05 s: 4 frames either side at
        0.01 s; its bias is in docs/algorithms.md).

    Returns
    -------
    xarray.Dataset over ``time`` (the curve's frames; none when the front never reaches the
    plane before the stop)
        ``x`` (m from the transition line, non-decreasing), ``velocity`` (m/s, >= 0; NaN at a
        frame whose window holds no other frame, e.g. a curve of one frame), ``x_decelerating``
        and ``velocity_decelerating`` (m, m/s: :func:`decelerating_fit` of ``x_raw``, what
        Fig. 5b draws as its main curve) and ``x_raw`` (m from the transition line, the
        per-frame front); attributes ``transition_x`` (m),
        ``bandwidth``, ``arrival_time`` and ``stop_time`` (s; NaN without a curve).

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0.0, 0.5, 0.01)
    >>> x = -0.1 + 2.0 * t + 0.015 * (-1.0) ** np.arange(50)   # 2 m/s, steps -1, 5, -1 cm
    >>> curve = front_on_plane(t, x)
    >>> bool(np.all(np.diff(curve.x) >= 0)), float(curve.arrival_time)
    (True, 0.06)
    >>> round(float(curve.velocity[10:-10].mean()), 9)
    2.0
    """
    time = as_array(time, "time", shape=(None,))
    if len(time) > 1 and not np.all(np.diff(time) > 0):
        raise ValueError("time is not strictly increasing; expected sorted frame times")
    x_front = as_array(x_front, "x_front", shape=(len(time),), finite=False)
    if np.isinf(x_front).any():
        raise ValueError(f"x_front has {int(np.isinf(x_front).sum())} infinite values; expected "
                         "finite positions, m, or NaN where a frame has no front")
    transition_x = _finite(transition_x, "transition_x")
    stop = np.inf if stop_time is None else _finite(stop_time, "stop_time", nan=True)
    if np.isnan(stop):
        stop = np.inf                                   # motion did not stop: every frame
    elif len(time) and stop < time[0]:
        raise ValueError(f"stop_time is {stop} s; expected a time at or after the first frame "
                         f"({time[0]} s)")
    bandwidth = as_positive(bandwidth, "bandwidth")
    if len(time) > 1 and bandwidth <= (step := float(np.median(np.diff(time)))):
        raise ValueError(f"bandwidth is {bandwidth} s; expected more than the frame interval "
                         f"({step:.6g} s, median) so that each local line holds two frames")
    on = np.flatnonzero(x_front >= transition_x)         # NaN compares False
    keep = np.zeros(len(time), bool)
    if len(on):
        keep[on[0]:] = np.isfinite(x_front[on[0]:]) & (time[on[0]:] <= stop)
    t, x_raw = time[keep], x_front[keep] - transition_x
    # clipping the unbounded fit at X = 0 is the least-squares fit bounded below (Barlow et al.
    # 1972); the running maximum only guards the fit's block means against rounding
    x = np.maximum.accumulate(np.maximum(isotonic_regression(x_raw).x, 0.0)) if len(t) else x_raw
    velocity = _local_slope(t, x, bandwidth)
    x_dec, v_dec = decelerating_fit(t, x_raw)
    arrival = float(t[0]) if len(t) else np.nan
    return xr.Dataset(
        {
            "x": ("time", x, {"units": "m", "long_name": "front position on the horizontal "
                              "plane, non-decreasing fit"}),
            "velocity": ("time", velocity, {"units": "m/s", "long_name": "front velocity"}),
            "x_decelerating": ("time", x_dec, {"units": "m", "long_name": "front position on "
                                               "the horizontal plane, decelerating fit"}),
            "velocity_decelerating": ("time", v_dec, {"units": "m/s", "long_name": "front "
                                                      "velocity, decelerating fit"}),
            "x_raw": ("time", x_raw, {"units": "m", "long_name": "front position on the "
                                      "horizontal plane, per frame"}),
        },
        coords={"time": ("time", t, {"units": "s"})},
        attrs={"transition_x": transition_x, "bandwidth": bandwidth, "arrival_time": arrival,
               "stop_time": float(t[-1]) if len(t) else np.nan},
    )


def decelerating_fit(t, x) -> tuple[np.ndarray, np.ndarray]:
    """The least-squares fit of a front's positions ``x`` at increasing times ``t`` by a
    non-decreasing, concave curve: a front that never moves back and never speeds up, the
    reading of the paper's Fig. 5b (a front decelerating on the horizontal plane in stages).

    Definition: the fit is piecewise linear between the frames, its slope on each interval
    ``d_j = sum_{k >= j} e_k`` with every ``e_k >= 0`` (so ``d`` is non-increasing and >= 0),
    ``f_i = f_0 + sum_k e_k (t_min(i, k + 1) - t_0)``; ``f_0`` and ``e`` minimise
    ``sum (f_i - x_i)^2`` (bounded linear least squares, :func:`scipy.optimize.lsq_linear`).
    The velocity at a frame is the mean of the slopes of the intervals on either side (one
    side at the ends), so it is non-increasing and >= 0 too. Where the front really decelerates
    in stages the fit follows it; where it surges (the mass behind pushing it), the fit spreads
    the surge over the stage around it, and :func:`front_on_plane`'s local slope shows it.

    Parameters
    ----------
    t : (n,) ndarray of float, s
        Strictly increasing.
    x : (n,) ndarray of float, m

    Returns
    -------
    x_fit : (n,) ndarray of float, m
    velocity : (n,) ndarray of float, m/s
        NaN for a single frame.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 0.4, 41)
    >>> x = 2.0 * t - 2.5 * t ** 2          # 2 m/s decelerating at 5 m/s^2: already concave
    >>> fit, v = decelerating_fit(t, x)
    >>> float(np.abs(fit - x).max()) < 1e-9, round(float(v[20]), 6)
    (True, 1.0)
    """
    from scipy.optimize import lsq_linear

    t = np.asarray(t, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    n = len(t)
    if n < 2:
        return x.copy(), np.full(n, np.nan)
    # column 0: f_0; column 1 + k: e_k, which adds (t_min(i, k + 1) - t_0) to f_i
    a = np.empty((n, n))
    a[:, 0] = 1.0
    a[:, 1:] = t[np.minimum(np.arange(n)[:, None], np.arange(1, n)[None, :])] - t[0]
    lower = np.r_[-np.inf, np.zeros(n - 1)]
    sol = lsq_linear(a, x, bounds=(lower, np.inf), method="bvls")
    e = np.maximum(sol.x[1:], 0.0)
    slopes = np.cumsum(e[::-1])[::-1]          # d_j = sum_{k >= j} e_k, non-increasing
    fit = sol.x[0] + np.r_[0.0, np.cumsum(slopes * np.diff(t))]
    velocity = np.empty(n)
    velocity[0], velocity[-1] = slopes[0], slopes[-1]
    velocity[1:-1] = 0.5 * (slopes[:-1] + slopes[1:])
    return fit, velocity


def _local_slope(t: np.ndarray, y: np.ndarray, bandwidth: float) -> np.ndarray:
    """Slope of the tricube-weighted least-squares line over ``|t - t0| < bandwidth`` at each
    ``t0`` of increasing ``t``; NaN where the window holds a single frame.

    For ``y`` non-decreasing the slope is >= 0 in floating point too: the covariance
    ``sum w (t - tbar) (y - c)`` is the same for any constant c (``sum w (t - tbar) = 0``), and
    with c the ``y`` of the first frame at or after ``tbar`` every term is a product of factors of
    one sign.
    """
    n = len(t)
    if n == 0:
        return np.empty(0)
    lo = np.searchsorted(t, t - bandwidth, side="right")
    hi = np.searchsorted(t, t + bandwidth, side="left")
    # every window as one row of a band (n, k): a few hundred frames by a few each
    cols = lo[:, None] + np.arange(int((hi - lo).max()))[None, :]
    inside = cols < hi[:, None]
    cols = np.minimum(cols, n - 1)
    dt = t[cols] - t[:, None]
    w = np.where(inside, (1.0 - np.minimum(np.abs(dt) / bandwidth, 1.0) ** 3) ** 3, 0.0)
    u = dt - (w * dt).sum(axis=1, keepdims=True) / w.sum(axis=1, keepdims=True)
    pivot = np.argmax(inside & (u >= 0), axis=1)
    c = y[cols[np.arange(n), pivot]]
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = (w * u * (y[cols] - c[:, None])).sum(axis=1) / (w * u * u).sum(axis=1)
    slope[(hi - lo) < 2] = np.nan
    return slope


def _finite(value, name: str, nan: bool = False) -> float:
    """``value`` as a float; finite, or also NaN with ``nan``."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} is {value!r}; expected a number") from None
    if np.isinf(value) or (np.isnan(value) and not nan):
        raise ValueError(f"{name} is {value}; expected a finite number{' or NaN' if nan else ''}")
    return value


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
