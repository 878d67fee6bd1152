"""A seeded synthetic 1-D moving mass (docs/conventions.md, rule 9): particle x positions over time
between a tail and a front of known motion, with stray particles ahead of it
(:func:`make_moving_front`, :class:`MovingFront`), to check the x-density fronts of Appendix A1
against exact ones.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from flowpost.core.checks import as_int, as_nonnegative, as_positive

__all__ = ["MovingFront", "make_moving_front"]


class MovingFront(NamedTuple):
    """Particle x positions over time between a tail and a front of known motion."""

    time: np.ndarray     # (F,) s
    x: np.ndarray        # (F, N + n_stray) m: the mass's particles, then the strays
    tail: np.ndarray     # (F,) m, exact tail position
    front: np.ndarray    # (F,) m, exact front position
    v_tail: float        # m/s, initial tail speed (the speed, when there is no acceleration)
    v_front: float       # m/s, initial front speed
    tail_speed: np.ndarray | None = None    # (F,) m/s, exact tail velocity
    front_speed: np.ndarray | None = None   # (F,) m/s, exact front velocity


def _end_motion(time, x0, v0, accel, decel):
    """Position and velocity of a point that starts at ``x0`` (m) with speed ``v0`` (m/s),
    accelerates at ``accel`` (m/s^2) while X < 0 (the slope) and decelerates at ``decel``
    (m/s^2) once X >= 0 (the plane) until it stops (``decel = 0``: it keeps its speed)."""
    if x0 >= 0.0:
        t1 = 0.0
    else:
        # root of x0 + v0 t + accel t^2 / 2 = 0 in the form that stays finite when accel = 0
        root = math.sqrt(v0 * v0 - 2.0 * accel * x0)
        t1 = -2.0 * x0 / (v0 + root) if v0 + root > 0.0 else math.inf
    on_slope = time < t1
    s1 = np.where(on_slope, time, 0.0)
    x = x0 + v0 * s1 + 0.5 * accel * s1 * s1
    v = v0 + accel * s1
    if math.isfinite(t1):
        v1 = v0 + accel * t1
        s = time - t1
        if decel > 0.0:
            s = np.minimum(s, max(v1, 0.0) / decel)
        x = np.where(on_slope, x, v1 * s - 0.5 * decel * s * s)
        v = np.where(on_slope, v, v1 - decel * s)
    return x, v


def make_moving_front(n_particles: int = 3000, n_frames: int = 60, dt: float = 0.02,
                      x_tail0: float = -0.6, x_front0: float = -0.2, v_tail: float = 0.5,
                      v_front: float = 1.5, seed: int = 0, accel=0.0, decel=0.0,
                      n_stray: int = 0, stray_spread: float = 0.0) -> MovingFront:
    """A 1-D mass whose tail and front move with known speeds, and stray particles ahead of it.

    Each particle keeps a random fraction ``u`` in [0, 1] of the mass's length:
    ``x = tail(t) + u (front(t) - tail(t))``. Without acceleration, ``tail(t) = x_tail0 +
    v_tail t`` and ``front(t) = x_front0 + v_front t``. With ``accel`` and ``decel`` each end
    follows the paper's kinematics: it accelerates on the slope (X < 0) and decelerates on the
    plane (X >= 0) until it stops. The x-density is uniform between tail and front, about
    ``n_particles * w / (front - tail)`` per segment of width w, and zero outside but for the
    strays, so a threshold well below that level is crossed exactly at the tail and the front.

    Parameters
    ----------
    n_particles, n_frames : int
        Particles of the mass; frames.
    dt : float, s
        Frame interval.
    x_tail0, x_front0 : float, m
        Initial tail and front.
    v_tail, v_front : float, m/s
        Initial tail and front speeds.
    seed : int
    accel : float or (float, float), m/s^2
        Acceleration of (tail, front) while on the slope (X < 0), >= 0.
    decel : float or (float, float), m/s^2
        Deceleration of (tail, front) on the plane (X >= 0) until rest, >= 0.
    n_stray : int
        Stray particles ahead of the front, moving with it.
    stray_spread : float, m
        The strays are spread over ``(front, front + stray_spread]``, one in each of
        ``n_stray`` equal intervals at a random place, so that no segment of width w holds
        more than ``floor(w n_stray / stray_spread) + 1`` of them: they stay below a threshold
        above that and never form a front of their own.

    Returns
    -------
    MovingFront
        ``time``, ``x`` (mass, then strays), the exact ``tail`` and ``front`` and their
        velocities ``tail_speed`` and ``front_speed``.

    Examples
    --------
    >>> m = make_moving_front(n_particles=100, n_frames=3, dt=0.1)
    >>> bool(np.all(m.x >= m.tail[:, None] - 1e-12)), m.front[-1].round(6)
    (True, np.float64(0.1))
    >>> m = make_moving_front(n_frames=200, dt=0.01, x_tail0=-2.2, x_front0=-1.8, v_tail=0.0,
    ...                       v_front=0.0, accel=(4.0, 7.0), decel=4.5, n_stray=30,
    ...                       stray_spread=0.3)
    >>> round(float(m.front_speed.max()), 1), m.x.shape
    (5.0, (200, 3030))
    """
    n_particles = as_int(n_particles, "n_particles", minimum=1)
    n_frames = as_int(n_frames, "n_frames", minimum=1)
    dt = as_positive(dt, "dt")
    n_stray = as_int(n_stray, "n_stray", minimum=0)
    stray_spread = as_nonnegative(stray_spread, "stray_spread")
    if n_stray and stray_spread == 0.0:
        raise ValueError(f"stray_spread is 0 with n_stray = {n_stray}; expected a spread > 0 m")
    a_tail, a_front = _per_end(accel, "accel")
    d_tail, d_front = _per_end(decel, "decel")
    steady = a_tail == a_front == d_tail == d_front == 0.0
    if x_front0 <= x_tail0 or (steady and v_front < v_tail):
        raise ValueError("expected x_front0 > x_tail0 and v_front >= v_tail (the mass spreads)")
    rng = np.random.default_rng(seed)
    u = rng.random(n_particles)
    time = np.arange(n_frames) * dt
    tail, tail_speed = _end_motion(time, float(x_tail0), float(v_tail), a_tail, d_tail)
    front, front_speed = _end_motion(time, float(x_front0), float(v_front), a_front, d_front)
    if np.any(front <= tail):
        k = int(np.argmax(front <= tail))
        raise ValueError(f"the tail reaches the front at t = {time[k]:.4g} s; expected "
                         "parameters that keep the tail behind the front (a slower tail)")
    x = tail[:, None] + u[None, :] * (front - tail)[:, None]
    if n_stray:
        ahead = stray_spread * (np.arange(n_stray) + 1.0 - rng.random(n_stray)) / n_stray
        x = np.hstack([x, front[:, None] + ahead[None, :]])
    return MovingFront(time, x, tail, front, float(v_tail), float(v_front), tail_speed,
                       front_speed)


def _per_end(value, name: str) -> tuple[float, float]:
    """(tail, front) from a scalar or a pair, both >= 0."""
    pair = np.broadcast_to(np.asarray(value, dtype=float), (2,)) if np.ndim(value) == 0 \
        else np.asarray(value, dtype=float)
    if pair.shape != (2,):
        raise ValueError(f"{name} is {value!r}; expected a number or (tail, front) in m/s^2")
    return (as_nonnegative(pair[0], f"{name}[0]"), as_nonnegative(pair[1], f"{name}[1]"))
