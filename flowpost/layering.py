"""Initial layering of the released mass and whether it survives into the deposit (Sect. 6 [37],
Fig. 13).

Each particle's height is measured from the scene's idealised substrate (docs/architecture.md,
"Frame of reference and units"): for x < x_t the distance along the slope's upward normal
n = (sin theta, cos theta, 0) from the slope plane y = (x_t - x) tan(theta), on the horizontal
plane beyond x_t the altitude y (the distance to the substrate's nearest point, so just above the
break the slope's; see :func:`height_above_substrate`). An undulating substrate mesh (case B,
``substrate_vertices``) is ignored: heights are from the mean plane it undulates about, so they
are the same for runs A and B.

- :func:`height_above_substrate`: that height of any points;
- :func:`initial_height`: each particle's height at the first frame in which it is present;
- :func:`initial_layers`: the release cut into equal-thickness layers of that height, 0 at the
  bottom (the grey levels of Fig. 13);
- :func:`layering_correlation`: Spearman's rank correlation between the initial heights and the
  heights in a later frame: 1 when the deposit keeps the release's stacking order, about 0 when
  the flow mixed it, -1 when it turned it over.

A scene without a slope angle (NaN or absent: another code's run) is taken as the horizontal
plane y = 0 at every x, as :func:`flowpost.deposit.substrate_height` does; the heights are then
the altitudes.
"""

from __future__ import annotations

import math

import numpy as np

from flowpost.core.checks import as_array, as_int

__all__ = ["height_above_substrate", "initial_height", "initial_layers", "height_layers",
           "layering_correlation", "scene_slope"]


def scene_slope(run) -> tuple[float, float]:
    """``(slope_angle_deg, transition_x)`` of a run's scene: the angle in degrees (NaN when the
    scene records none) and the transition line in m (0 when it records none).

    Examples
    --------
    >>> class R: scene = {"slope_angle_deg": 45.0}
    >>> scene_slope(R())
    (45.0, 0.0)
    """
    scene = getattr(run, "scene", None) or {}
    theta = scene.get("slope_angle_deg")
    xt = scene.get("transition_x")
    theta = math.nan if theta is None else float(np.asarray(theta))
    xt = 0.0 if xt is None or not np.isfinite(float(np.asarray(xt))) else float(np.asarray(xt))
    return theta, xt


def height_above_substrate(position, slope_angle_deg, transition_x: float = 0.0) -> np.ndarray:
    """Height of points above the idealised substrate of the scene: their distance to its
    nearest point, m, negative below it.

    For x < x_t that is the distance from the slope plane y = (x_t - x) tan(theta) along its
    upward normal n = (sin theta, cos theta, 0), ``h_s = (x - x_t) sin(theta) + y cos(theta)``;
    beyond x_t the altitude y above the horizontal plane, except in the thin wedge above the
    break in slope, 0 <= x - x_t < y tan(theta / 2), where the slope is nearer and the height
    is h_s. So the height is continuous across the break: a point y above the transition line
    is at y cos(theta) on both sides. An undulating substrate mesh is ignored: heights are from
    the mean plane.
    Without a slope angle (None or NaN) the substrate is the plane y = 0.

    Parameters
    ----------
    position : (N, 3) array_like of float, m
        Points; rows that are NaN (absent particles) give NaN.
    slope_angle_deg : float or None, degree
        The slope's angle theta.
    transition_x : float, m
        X of the transition line x_t.

    Returns
    -------
    (N,) ndarray of float, m
        Negative below the substrate.

    Examples
    --------
    >>> h = height_above_substrate([[-1.0, 1.0 + 2 ** 0.5, 0.0], [0.5, 0.2, 0.0],
    ...                             [0.0, 0.2, 0.0]], 45.0)
    >>> [round(float(v), 6) for v in h]   # 2^0.5 m above the slope; 0.2 m above the plane; the break
    [1.0, 0.2, 0.141421]
    """
    p = as_array(position, "position", shape=(None, 3), finite=False)
    x, y = p[:, 0], p[:, 1]
    theta = math.nan if slope_angle_deg is None else float(slope_angle_deg)
    xt = float(transition_x)
    if not math.isfinite(xt):
        raise ValueError(f"transition_x is {transition_x!r}; expected a finite X in m")
    if not math.isfinite(theta):
        return y.copy()
    t = math.radians(theta)
    slope = (x - xt) * math.sin(t) + y * math.cos(t)
    with np.errstate(invalid="ignore"):
        # beyond the break the slope is nearer only where its foot lies on it (s <= 0)
        foot_on_slope = (x - xt) * math.cos(t) - y * math.sin(t) <= 0
        beyond = np.where(foot_on_slope, np.minimum(y, slope), y)
        return np.where(x < xt, slope, beyond)


def initial_height(run, frames=None) -> np.ndarray:
    """Each particle's :func:`height_above_substrate` at the first frame in which it is present,
    m, with the slope angle and transition line of ``run.scene``.

    A run whose particles appear later (a dump whose rows or ids are inserted mid-run) gets each
    particle's height at its own first frame.

    Parameters
    ----------
    run : flowpost.io.Run
    frames : (F,) array_like of int, optional
        The frames searched, in this order (``flowpost analyse --frames``); default all.

    Returns
    -------
    (N,) ndarray of float, m
        NaN for a particle that is never present.

    Examples
    --------
    >>> import tempfile, os
    >>> from flowpost.data import make_run_file
    >>> from flowpost.io import open_run
    >>> p = make_run_file(os.path.join(tempfile.mkdtemp(), "r.h5"), n_frames=2, n_particles=5)
    >>> with open_run(p) as run:
    ...     h = initial_height(run)
    >>> h.shape, bool(np.all(np.isfinite(h)))
    ((5,), True)
    """
    theta, xt = scene_slope(run)
    out = np.full(run.n_particles, np.nan)
    missing = np.ones(run.n_particles, bool)
    counts = run.particles_per_frame
    for i in range(run.n_frames) if frames is None else np.asarray(frames, np.int64).reshape(-1):
        if counts[i] == 0:
            continue                    # an empty frame (before a LIGGGHTS insertion)
        pos = run.frame(i).position
        here = missing & np.all(np.isfinite(pos), axis=1)
        if here.any():
            out[here] = height_above_substrate(pos[here], theta, xt)
            missing &= ~here
        if not missing.any():
            break
    return out


def height_layers(height, n_layers: int = 8) -> np.ndarray:
    """Layer index of each height: equal-width bins from the lowest finite height (layer 0) to
    the highest (layer ``n_layers - 1``, which holds the highest itself); -1 for NaN.

    Parameters
    ----------
    height : (N,) array_like of float, m
    n_layers : int
        Number of layers (>= 1).

    Returns
    -------
    (N,) ndarray of int

    Examples
    --------
    >>> height_layers([0.0, 0.24, 0.26, 1.0, np.nan], n_layers=4).tolist()
    [0, 0, 1, 3, -1]
    """
    h = as_array(height, "height", shape=(None,), finite=False)
    n_layers = as_int(n_layers, "n_layers", minimum=1)
    out = np.full(len(h), -1, dtype=np.int64)
    ok = np.isfinite(h)
    if not ok.any():
        return out
    lo, hi = float(h[ok].min()), float(h[ok].max())
    if hi <= lo:
        out[ok] = 0
        return out
    k = np.floor((h[ok] - lo) / (hi - lo) * n_layers).astype(np.int64)
    out[ok] = np.clip(k, 0, n_layers - 1)
    return out


def initial_layers(run, n_layers: int = 8) -> np.ndarray:
    """The release cut into ``n_layers`` layers of equal thickness of :func:`initial_height`
    over the particles present at some frame: 0 the lowest, ``n_layers - 1`` the top.

    Parameters
    ----------
    run : flowpost.io.Run
    n_layers : int
        Number of layers (>= 1; Fig. 13 shows 8 grey levels).

    Returns
    -------
    (N,) ndarray of int
        Layer of each particle; -1 for a particle never present.

    Examples
    --------
    >>> import tempfile, os
    >>> from flowpost.data import make_run_file
    >>> from flowpost.io import open_run
    >>> p = make_run_file(os.path.join(tempfile.mkdtemp(), "r.h5"), n_frames=2, n_particles=50)
    >>> with open_run(p) as run:
    ...     layers = initial_layers(run, n_layers=4)
    >>> int(layers.min()), int(layers.max())
    (0, 3)
    """
    return height_layers(initial_height(run), n_layers)


def layering_correlation(run, frame=-1, frames=None) -> float:
    """Spearman's rank correlation between each particle's :func:`initial_height` and its
    :func:`height_above_substrate` at ``frame``, over the particles present at both.

    1 when the deposit keeps the release's stacking order (a block that slides without mixing),
    near 0 when the flow mixed the layers, -1 when it turned them over (paper [37], Fig. 13:
    "neither the increase in mu* nor the undulations disturb the general organization of the
    deposit").

    Parameters
    ----------
    run : flowpost.io.Run
    frame : int
        Frame index (default the last: the deposit; negative counts from the end).
    frames : (F,) array_like of int, optional
        The frames the initial heights are searched in (:func:`initial_height`); default all.

    Returns
    -------
    float
        In [-1, 1]; NaN with fewer than 3 particles in common, or when every height of either
        frame is the same.

    Examples
    --------
    >>> import tempfile, os
    >>> from flowpost.data import make_run_file
    >>> from flowpost.io import open_run
    >>> p = make_run_file(os.path.join(tempfile.mkdtemp(), "r.h5"), n_frames=3, n_particles=40)
    >>> with open_run(p) as run:      # the synthetic bricks slide a little along X
    ...     rho = layering_correlation(run)
    >>> 0.9 < rho <= 1.0
    True
    """
    from scipy.stats import spearmanr

    if isinstance(frame, bool) or not isinstance(frame, int | np.integer):
        raise ValueError(f"frame is {frame!r}; expected a frame index (int)")
    theta, xt = scene_slope(run)
    h0 = initial_height(run, frames)
    h1 = height_above_substrate(run.frame(int(frame)).position, theta, xt)
    ok = np.isfinite(h0) & np.isfinite(h1)
    if ok.sum() < 3 or np.ptp(h0[ok]) == 0 or np.ptp(h1[ok]) == 0:
        return math.nan
    return float(spearmanr(h0[ok], h1[ok]).statistic)
