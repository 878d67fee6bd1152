"""How the mass moves on the slope, frame by frame: the bricks' mean angular speed and the
vertical gradient of their along-slope velocity (Mollon et al. 2012, Sect. 6 [39]: on the rough
slope "a vertical velocity gradient related to shearing strain in the flow (the bricks in contact
with the substrate being slower than the ones on the surface), and a greater angular velocity of
the particles all along the slope").

Both are measured in the *slope zone*: particles whose centre lies on the inclined part, farther
than :data:`SLOPE_MARGIN` upslope of the break in slope (the break itself stirs every run, the
paper's reference included). The slope is the scene's plane ``y = (x_t - x) tan(theta)`` for
``x < x_t`` (docs/architecture.md, "Frame of reference and units"); an undulating wall on it is
not the reference of the heights, its mean plane is.

- the *along-slope velocity* of a particle is ``u = v . s``, ``s = (cos theta, -sin theta, 0)``
  the downslope unit vector, m/s;
- its *height above the slope* is ``h = (p - (x_t, 0, 0)) . n``, ``n = (sin theta, cos theta,
  0)`` the slope's upward normal, m;
- the *vertical velocity gradient* is the pooled within-segment least-squares slope of ``u``
  against ``h`` over the flowing particles of the slope zone (speed above
  :data:`FLOWING_SPEED`), the zone cut in :data:`GRADIENT_SEGMENT` long segments along the
  slope (by the distance ``a = -(p - (x_t, 0, 0)) . s`` upslope of the break, not by X, which
  would mix heights with positions along the slope):
  ``sum_s sum_i (h_i - h_s)(u_i - u_s) / sum_s sum_i (h_i - h_s)^2`` with ``h_s``, ``u_s`` the
  segment's means. Comparing particles only with others of their own segment keeps the head's
  and the tail's different speeds out of it: it is the slope of ``u ~ h + C(segment)``. Positive
  when the base is slower than the surface, 1/s.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from flowpost.substrate import slope_coordinates

__all__ = ["SlopeFlow", "slope_flow", "slope_axes", "SLOPE_MARGIN", "FLOWING_SPEED",
           "GRADIENT_SEGMENT", "MIN_FLOWING", "FLOW_WINDOW"]

FLOW_WINDOW = (0.4, 1.8)
"""The flow on the slope, s: "t between 0.4 s and 1.8 s" (Sect. 6 [39]); the claims average
over it and Fig. 14 shades it."""

SLOPE_MARGIN = 0.2
"""Distance upslope of the break in slope where the slope zone ends, m (the report's
:data:`flowpost.run_metrics.AWAY_FROM_BREAK`)."""
FLOWING_SPEED = 0.1
"""Speed above which a particle counts as flowing, m/s."""
GRADIENT_SEGMENT = 0.1
"""Length along the slope of the segments of the gradient's fit, m."""
MIN_FLOWING = 30
"""Fewest flowing particles in the slope zone for a gradient (NaN below)."""


class SlopeFlow(NamedTuple):
    """The slope zone of one frame (units in the module's docstring).

    Attributes
    ----------
    angular_speed_mean : float, rad/s
        Mean |omega| of all the particles given (NaN without angular velocities).
    angular_speed_slope : float, rad/s
        Mean |omega| of the particles in the slope zone (NaN when none is there).
    velocity_gradient : float, 1/s
        The vertical gradient of the along-slope velocity (NaN below :data:`MIN_FLOWING` flowing
        particles or without a spread of heights).
    n_flowing : int
        Flowing particles of the slope zone.
    """

    angular_speed_mean: float
    angular_speed_slope: float
    velocity_gradient: float
    n_flowing: int


def slope_axes(slope_angle_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """The downslope unit vector ``s`` and the slope's upward normal ``n``.

    Examples
    --------
    >>> s, n = slope_axes(45.0)
    >>> np.round(s, 4).tolist(), np.round(n, 4).tolist(), float(s @ n)
    ([0.7071, -0.7071, 0.0], [0.7071, 0.7071, 0.0], 0.0)
    """
    theta = math.radians(float(slope_angle_deg))
    return (np.array([math.cos(theta), -math.sin(theta), 0.0]),
            np.array([math.sin(theta), math.cos(theta), 0.0]))


def slope_flow(position, velocity, angular_velocity, slope_angle_deg: float,
               transition_x: float = 0.0, margin: float = SLOPE_MARGIN,
               flowing_speed: float = FLOWING_SPEED,
               segment: float = GRADIENT_SEGMENT) -> SlopeFlow:
    """The mean angular speeds and the vertical velocity gradient of one frame.

    Parameters
    ----------
    position, velocity : (N, 3) ndarray of float, m and m/s
        The particles to measure (e.g. those the eviction kept).
    angular_velocity : (N, 3) ndarray of float, rad/s, or None
    slope_angle_deg : float, degree
        The slope's angle (NaN: no slope, every measure of the zone NaN).
    transition_x : float, m
        X of the break in slope.
    margin : float, m
        The slope zone ends this far upslope of the break.
    flowing_speed : float, m/s
        Speed above which a particle is flowing.
    segment : float, m
        Length along the slope of the gradient's segments.

    Returns
    -------
    SlopeFlow

    Examples
    --------
    A layer sheared at 5 /s on a 45 degree slope, sliding at 1 m/s at its base:

    >>> s, n = slope_axes(45.0)
    >>> rng = np.random.default_rng(0)
    >>> along, h = rng.uniform(0.5, 1.0, 200), rng.uniform(0.0, 0.1, 200)
    >>> p = -along[:, None] * s + h[:, None] * n
    >>> v = (1.0 + 5.0 * h)[:, None] * s
    >>> r = slope_flow(p, v, np.zeros((200, 3)), 45.0)
    >>> round(r.velocity_gradient, 9), r.n_flowing, r.angular_speed_mean
    (5.0, 200, 0.0)
    """
    p = np.asarray(position, dtype=np.float64).reshape(-1, 3)
    v = np.asarray(velocity, dtype=np.float64).reshape(-1, 3)
    w = None if angular_velocity is None else np.asarray(angular_velocity,
                                                         dtype=np.float64).reshape(-1, 3)
    spin = None if w is None else np.linalg.norm(w, axis=1)
    mean_spin = float(spin.mean()) if spin is not None and len(spin) else math.nan
    if not math.isfinite(float(slope_angle_deg)):
        return SlopeFlow(mean_spin, math.nan, math.nan, 0)
    s, _ = slope_axes(slope_angle_deg)
    zone = p[:, 0] < transition_x - margin
    zone_spin = (float(spin[zone].mean()) if spin is not None and zone.any() else math.nan)
    flowing = zone & (np.linalg.norm(v, axis=1) > flowing_speed)
    count = int(flowing.sum())
    if count < MIN_FLOWING:
        return SlopeFlow(mean_spin, zone_spin, math.nan, count)
    # element-wise products and NumPy's pairwise sums, not ``@``: BLAS splits a long dot product
    # over its threads, so the last bits would depend on the process's BLAS thread count (a Dask
    # worker's 1 against a plain process's every CPU)
    u = (v[flowing] * s).sum(axis=1)
    # along the slope (downslope positive, 0 at the break) and the height above it
    along, h = slope_coordinates(p[flowing, 0], p[flowing, 1], slope_angle_deg, transition_x)
    seg = np.floor(-along / segment).astype(np.int64)
    _, which = np.unique(seg, return_inverse=True)
    size = np.bincount(which).astype(np.float64)
    dh = h - (np.bincount(which, h) / size)[which]
    du = u - (np.bincount(which, u) / size)[which]
    sxx = float(np.sum(dh * dh))
    # heights that do not spread (a single layer) leave the slope undefined, not zero
    if not sxx > (1e-6 * segment) ** 2 * count:
        return SlopeFlow(mean_spin, zone_spin, math.nan, count)
    return SlopeFlow(mean_spin, zone_spin, float(np.sum(dh * du)) / sxx, count)
