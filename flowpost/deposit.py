"""Deposit metrics of a granular avalanche (Mollon et al. 2012, Fig. 3).

The frame of reference is that of docs/architecture.md, "Frame of reference and units": X
horizontal along the flow, Y vertical upwards, Z lateral, X = ``transition_x`` the line where the
slope (X < transition_x, surface y = (transition_x - x) tan(theta)) meets the horizontal plane
(y = 0).

Definitions (written out in docs/algorithms.md, "Deposit metrics"):

* **Deposit.** The particles of the main mass at the final frame: among the ``kept`` particles,
  link two whose centres lie within ``radius`` of each other; the deposit is the largest connected
  group. A lone particle is its own group (this is the eviction of Appendix A1) and so is a small
  cluster that left the flow, so a few stray bricks never move the extents.
* **Points.** Extents are measured on the particles' vertices (their outer surface, e.g. the eight
  corners of a brick) when given, else on their centres.
* **Runout R** = max x of the deposit points - transition_x (the transition line to the front).
* **Length L** = max x - min x of the deposit points.
* **Width W** = max z - min z of the deposit points.
* **Height H** = max over the deposit points of their height above the substrate directly below
  them (y - y_substrate(x)); on the horizontal plane this is y.
* **X_CM** = mass-weighted mean x of the deposit particles' centres at the final frame.
* **Travel angle phi_CM** = atan(dy / dx) of the segment from the centre of mass of the same
  particles at the first frame to their centre of mass at the final frame, dy the drop in height
  and dx the horizontal travel along X.
* **Fahrboeschung phi_ap** = atan(dy / dx) of the segment from the top of the released mass (the
  highest point of all particles at the first frame) to the deposit's farthest point (the deposit
  point of largest x), dy and dx as above.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike

from flowpost.core.checks import as_array, as_points, as_positive
from flowpost.fronts.eviction import linked_groups

__all__ = ["DepositMetrics", "deposit_metrics", "run_deposit_metrics", "main_mass", "substrate_height",
           "METRIC_UNITS"]

METRIC_UNITS = {"runout": "m", "length": "m", "width": "m", "height": "m", "x_cm": "m",
                "travel_angle_deg": "degree", "fahrboeschung_deg": "degree", "n_deposit": "1"}
"""Unit of each field of :class:`DepositMetrics`."""


@dataclass(frozen=True)
class DepositMetrics:
    """The deposit's geometry (Fig. 3); lengths in m, angles in degrees.

    Attributes
    ----------
    runout : float, m
        Transition line to the deposit front (R).
    length : float, m
        Extent of the deposit along X (L).
    width : float, m
        Extent of the deposit along Z (W).
    height : float, m
        Largest height of the deposit above the substrate (H).
    x_cm : float, m
        X of the deposit's centre of mass (X_CM).
    travel_angle_deg : float, degree
        Travel angle of the centre of mass (phi_CM).
    fahrboeschung_deg : float, degree
        Angle from the top of the released mass to the deposit front (phi_ap).
    n_deposit : int
        Number of particles in the deposit.
    """

    runout: float
    length: float
    width: float
    height: float
    x_cm: float
    travel_angle_deg: float
    fahrboeschung_deg: float
    n_deposit: int

    def as_dict(self) -> dict:
        """The metrics as a plain dict (for JSON and CSV)."""
        return asdict(self)


def main_mass(centres, radius: float = 0.03, kept=None) -> np.ndarray:
    """The particles of the largest group linked by centre distances ``<= radius``.

    Parameters
    ----------
    centres : (N, 3) ndarray of float, m
    radius : float, m
        Link distance, > 0 (the eviction radius of Appendix A1, 30 mm in the paper).
    kept : (N,) ndarray of bool, optional
        Candidates (default all); the others are never in the main mass.

    Returns
    -------
    (N,) ndarray of bool
        True for the particles of the largest connected group (ties: the group holding the
        lowest particle index). All False when there is no candidate.

    Notes
    -----
    The groups are :func:`flowpost.fronts.eviction.linked_groups` of the candidates: O(N log N)
    time and O(N) memory however dense the cloud (the links are never listed).

    Examples
    --------
    >>> centres = [[0, 0, 0], [0.02, 0, 0], [0.04, 0, 0], [1, 0, 0], [1.01, 0, 0]]
    >>> main_mass(centres, radius=0.03)
    array([ True,  True,  True, False, False])
    """
    centres = as_points(centres, "centres")
    radius = as_positive(radius, "radius")
    n = len(centres)
    candidates = _mask(kept, n, "kept")
    out = np.zeros(n, dtype=bool)
    index = np.flatnonzero(candidates)
    if len(index) == 0:
        return out
    # the groups numbered by their lowest member: argmax takes the first of the largest
    labels, _ = linked_groups(centres[index], radius)
    sizes = np.bincount(labels)
    out[index[labels == np.argmax(sizes)]] = True
    return out


def substrate_height(x, slope_angle_deg: float | None, transition_x: float = 0.0) -> np.ndarray:
    """Height of the paper's substrate below ``x`` (m): (transition_x - x) tan(theta) on the slope,
    0 on the horizontal plane; 0 everywhere when ``slope_angle_deg`` is None.

    Examples
    --------
    >>> substrate_height([-1.0, 0.5], 45.0)
    array([1., 0.])
    """
    x = np.asarray(x, dtype=np.float64)
    if slope_angle_deg is None:
        return np.zeros_like(x)
    t = math.tan(math.radians(float(slope_angle_deg)))
    return np.where(x < transition_x, (transition_x - x) * t, 0.0)


def deposit_metrics(centres: ArrayLike, initial_centres: ArrayLike, points: ArrayLike | None = None,
                    initial_points: ArrayLike | None = None, mass: ArrayLike | None = None,
                    kept: ArrayLike | None = None, radius: float = 0.03, transition_x: float = 0.0,
                    slope_angle_deg: float | None = None) -> DepositMetrics:
    """Runout, length, width, height, centre of mass and angles of a deposit (Fig. 3).

    The definitions are in this module's docstring and docs/algorithms.md.

    Parameters
    ----------
    centres : (N, 3) ndarray of float, m
        Particle centres at the final frame.
    initial_centres : (N, 3) ndarray of float, m
        The same particles' centres at the first frame (for phi_CM).
    points : (N, V, 3) ndarray of float, m, optional
        The particles' vertices at the final frame (``Run.corners(-1)``); default the centres.
    initial_points : (N, V, 3) ndarray of float, m, optional
        Vertices at the first frame (top of the released mass, for phi_ap); default the centres.
    mass : (N,) ndarray of float, kg, optional
        Weights of the centre of mass (default equal).
    kept : (N,) ndarray of bool, optional
        Candidates for the deposit (e.g. :func:`flowpost.evict_isolated`); default all.
    radius : float, m
        Link distance of :func:`main_mass`.
    transition_x : float, m
        X of the transition line between slope and horizontal plane.
    slope_angle_deg : float, degree, optional
        Slope angle, for the substrate under deposit points on the slope (``H``); None: the
        substrate is y = 0 everywhere.

    Returns
    -------
    DepositMetrics

    Raises
    ------
    ValueError
        Inputs of mismatched shapes, non-finite values, or no particle in the deposit.

    Examples
    --------
    A 0.4 x 0.1 x 0.2 m block of points resting on the plane 0.5 m past the transition line,
    released from a block whose centre of mass was 1 m higher and 1 m behind:

    >>> import numpy as np
    >>> g = np.stack(np.meshgrid(np.linspace(0.5, 0.9, 21), np.linspace(0, 0.1, 6),
    ...              np.linspace(-0.1, 0.1, 11), indexing="ij"), -1).reshape(-1, 3)
    >>> m = deposit_metrics(g, g + [-1.0, 1.0, 0.0])
    >>> round(m.runout, 6), round(m.length, 6), round(m.width, 6), round(m.height, 6)
    (0.9, 0.4, 0.2, 0.1)
    >>> round(m.travel_angle_deg, 6)
    45.0
    """
    centres = as_points(centres, "centres", min_rows=1)
    n = len(centres)
    initial_centres = as_array(initial_centres, "initial_centres", shape=(n, 3))
    if points is None:
        points = centres[:, None, :]
    else:
        points = as_array(points, "points", shape=(n, None, 3))
    if initial_points is None:
        initial_points = initial_centres[:, None, :]
    else:
        initial_points = as_array(initial_points, "initial_points", shape=(n, None, 3))
    weights = np.ones(n) if mass is None else as_array(mass, "mass", shape=(n,))
    if np.any(weights < 0) or weights.sum() <= 0:
        raise ValueError("mass has negative values or sums to 0; expected positive masses in kg")
    transition_x = float(transition_x)

    deposit = main_mass(centres, radius, _mask(kept, n, "kept"))
    if not deposit.any():
        raise ValueError("no particle is kept; expected at least one particle in the deposit")
    pts = points[deposit].reshape(-1, 3)
    x_front = float(pts[:, 0].max())
    y_front = float(pts[np.argmax(pts[:, 0]), 1])
    height = float(np.max(pts[:, 1] - substrate_height(pts[:, 0], slope_angle_deg,
                                                        transition_x)))
    w = weights[deposit]
    cm1 = np.average(centres[deposit], axis=0, weights=w)
    cm0 = np.average(initial_centres[deposit], axis=0, weights=w)
    top = initial_points.reshape(-1, 3)[np.argmax(initial_points[..., 1])]
    return DepositMetrics(
        runout=x_front - transition_x,
        length=float(pts[:, 0].max() - pts[:, 0].min()),
        width=float(pts[:, 2].max() - pts[:, 2].min()),
        height=height,
        x_cm=float(cm1[0]),
        travel_angle_deg=_angle(cm0[1] - cm1[1], cm1[0] - cm0[0]),
        fahrboeschung_deg=_angle(top[1] - y_front, x_front - top[0]),
        n_deposit=int(deposit.sum()),
    )


def _angle(drop: float, travel: float) -> float:
    """atan2(drop, travel) in degrees; NaN when the mass did not move."""
    if drop == 0.0 and travel == 0.0:
        return math.nan
    return math.degrees(math.atan2(float(drop), float(travel)))


def _mask(kept, n: int, name: str) -> np.ndarray:
    if kept is None:
        return np.ones(n, dtype=bool)
    kept = np.asarray(kept)
    if kept.shape != (n,) or kept.dtype != bool:
        raise ValueError(f"{name} has shape {kept.shape} and dtype {kept.dtype}; expected ({n},) "
                         "bool")
    return kept


def run_deposit_metrics(run, radius: float = 0.03, frames=None) -> DepositMetrics:
    """:func:`deposit_metrics` of a run's last frame against its first (vertices from the shapes,
    masses, transition line and slope angle from the file's scene).

    Parameters
    ----------
    run : flowpost.io.Run
    radius : float, m
        Link distance of :func:`main_mass`.
    frames : (F,) array_like of int, optional
        The frames analysed, increasing (``flowpost analyse --frames``): the deposit is their
        last, the release their first with particles. Default every frame.

    Examples
    --------
    >>> import tempfile, os
    >>> from flowpost.data import make_run_file
    >>> from flowpost.io import open_run
    >>> p = make_run_file(os.path.join(tempfile.mkdtemp(), "r.h5"), n_frames=3, n_particles=50)
    >>> with open_run(p) as run:
    ...     m = run_deposit_metrics(run, radius=0.1)
    >>> m.n_deposit
    50
    """
    if run.n_frames < 1:
        raise ValueError(f"{run.path} has no frame; expected at least one for deposit metrics")
    if frames is None:
        frames = np.arange(run.n_frames)
    else:
        frames = np.asarray(frames, dtype=np.int64).reshape(-1)
        if not len(frames) or frames.min() < 0 or frames.max() >= run.n_frames:
            raise ValueError(f"frames is {frames.tolist()}; expected frame indices of {run.path} "
                             f"(0 .. {run.n_frames - 1})")
    # the release is the first frame with particles (LIGGGHTS writes an empty one before insertion)
    filled = frames[run.particles_per_frame[frames] > 0]
    if not len(filled):
        raise ValueError(f"{run.path}: every frame is empty; expected particles for deposit metrics")
    k0, k1 = int(filled[0]), int(frames[-1])
    first, last = run.frame(k0), run.frame(k1)
    # particles of both frames only (another code's dump may gain or lose particles)
    both = np.ones(run.n_particles, bool)
    for fr in (first, last):
        if fr.present is not None:
            both &= fr.present
    has_corners = run.has_corners
    scene = run.scene
    return deposit_metrics(
        last.position[both], first.position[both],
        points=run.corners(k1)[both] if has_corners else None,
        initial_points=run.corners(k0)[both] if has_corners else None,
        mass=run.weights[both], radius=radius, transition_x=float(scene.get("transition_x", 0.0)),
        slope_angle_deg=scene.get("slope_angle_deg"))
