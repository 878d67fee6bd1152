"""The front on the horizontal plane (Mollon et al. 2012, Fig. 5b): the front's velocity against
its position beyond the transition line, read from the per-frame front of
:func:`flowpost.fronts.front.particle_front`.

:func:`front_on_plane` fits the positions non-decreasing and >= 0 (isotonic regression) and
takes the velocity as a local line's slope, >= 0 exactly; :func:`decelerating_fit` fits them by
a front that never moves back and never speeds up. Positions in m, times in s, velocities in
m/s.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from scipy.optimize import isotonic_regression

from flowpost.core.checks import as_array, as_finite, as_positive

__all__ = ["PLANE_BANDWIDTH", "decelerating_fit", "front_on_plane"]

#: default half-width in time of the local line of :func:`front_on_plane`, s (docs/algorithms.md)
PLANE_BANDWIDTH = 0.05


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
        Front position at each frame, unsmoothed (``x_max_raw`` of
        :func:`~flowpost.fronts.front.particle_front`; NaN: no front at that frame).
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
    transition_x = as_finite(transition_x, "transition_x")
    stop = np.inf if stop_time is None else as_finite(stop_time, "stop_time", nan=True)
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
