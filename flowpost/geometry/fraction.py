"""Per-particle solid fraction (Mollon et al. 2012, Appendix A3, eq. A1).

The representative volume of a particle is the alpha-shape envelope of the corners of it and its
``n_neighbors`` nearest particles (by centre distance); its solid fraction is the volume of those
particles over the volume of that envelope, ``s = V_m / V_tot``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from flowpost.core.checks import as_alpha, as_array, as_indices, as_int, as_points
from flowpost.geometry import _fraction_kernels as _k
from flowpost.geometry.alpha import triangulate

__all__ = ["solid_fraction", "neighbourhoods", "JITTER"]

#: size of the jitter that makes cospherical corners generic, relative to the particle size
JITTER = 1e-9


def neighbourhoods(centres: np.ndarray, n_neighbors: int, particles=None) -> np.ndarray:
    """Each particle followed by its ``n_neighbors`` nearest others, by centre distance.

    Returns (N, n_neighbors + 1) int64, or one row per entry of ``particles`` (indices into
    ``centres``; the neighbours are still taken among all particles, and each row is the one the
    whole computation gives). Ties at the last distance are broken by the k-d tree.

    Examples
    --------
    >>> import numpy as np
    >>> neighbourhoods(np.array([[0.0, 0, 0], [1, 0, 0], [3, 0, 0]]), 1)
    array([[0, 1],
           [1, 0],
           [2, 1]])
    """
    own = np.arange(len(centres)) if particles is None else np.asarray(particles, np.int64)
    n = len(own)
    _, nb = cKDTree(centres).query(centres[own], k=n_neighbors + 1)
    nb = np.asarray(nb, dtype=np.int64).reshape(n, n_neighbors + 1)
    has_self = (nb == own[:, None]).any(axis=1)
    # coincident centres: the query may list a twin before the particle itself
    nb[~has_self, -1] = own[~has_self]
    # put the particle first
    first = np.argmax(nb == own[:, None], axis=1)
    rows = np.arange(n)
    nb[rows, first] = nb[rows, 0]
    nb[:, 0] = own
    return nb


def solid_fraction(corners: ArrayLike, centres: ArrayLike, particle_volume: ArrayLike,
                   n_neighbors: int = 50, alpha: float = 0.05, method: str = "bowyer-watson", *,
                   particles: ArrayLike | None = None) -> np.ndarray:
    """Solid fraction attached to each particle.

    Definition (paper, eq. A1): for particle i, let P_i be i and its ``n_neighbors`` nearest
    particles by centre distance, and E_i the alpha shape (:func:`flowpost.alpha_shape`) of the
    corners of P_i. Then ``s_i = sum(particle_volume[P_i]) / volume(E_i)``.

    Parameters
    ----------
    corners : (N, V, 3) ndarray of float, m
        Vertices of every particle in the lab frame (8 for a brick; ``Run.corners(i)``).
    centres : (N, 3) ndarray of float, m
        Particle centres, which define the neighbours.
    particle_volume : (N,) ndarray of float, m^3
        Volume of each particle, > 0.
    n_neighbors : int
        Neighbours in each representative volume, 1 <= n_neighbors < N (paper: 50).
    alpha : float, m
        Alpha-shape radius bound, > 0 (paper: 0.05 m).
    method : {"bowyer-watson", "qhull"}
        Triangulation of each neighbourhood: the built-in Numba Bowyer-Watson code, parallel over
        particles (default), or scipy's Qhull, one particle at a time (slower, for checking).
        A neighbourhood the Numba code cannot triangulate cleanly is redone with Qhull, and
        ``alpha = inf`` (convex hulls) always uses Qhull.
    particles : (M,) array of int, optional
        Only these particles' solid fractions (indices into ``centres``), in this order; their
        neighbourhoods are still drawn from all the particles, so each value is the one the whole
        computation gives. For maps, which read only the particles at the corners of the
        tetrahedra they sample (:func:`flowpost.geometry.interpolation.interpolation_nodes`).

    Returns
    -------
    s : (N,) ndarray of float, or (M,) with ``particles``
        Solid fraction; NaN where the envelope has no volume (flat neighbourhood).

    Notes
    -----
    Particles whose centre lies outside E_i but which overlap it are not counted (the paper's
    caveat), so s is an underestimate that shrinks as ``n_neighbors`` grows. For the Numba code,
    corners that coincide within ``JITTER`` times the median particle size are merged and all are
    jittered by up to that much, so that a perfect lattice triangulates robustly; ``s`` changes by
    a relative ~1e-9.

    Examples
    --------
    >>> from flowpost.data import make_packing
    >>> row = make_packing((6, 1, 1), gap=(0.001, 0.0, 0.0))
    >>> s = solid_fraction(row.corners, row.centres, row.volume, n_neighbors=2, alpha=0.05)
    >>> bool(np.allclose(s, 3 * 0.031 / (3 * 0.031 + 2 * 0.001)))
    True
    """
    centres = as_points(centres, "centres")
    n = len(centres)
    corners = as_array(corners, "corners", shape=(n, None, 3))
    particle_volume = as_array(particle_volume, "particle_volume", shape=(n,))
    if np.any(particle_volume <= 0):
        raise ValueError("particle_volume has values <= 0; expected volumes > 0 (m^3)")
    if n < 2:
        raise ValueError(f"centres has {n} rows; expected at least 2 particles")
    n_neighbors = as_int(n_neighbors, "n_neighbors", minimum=1, maximum=n - 1)
    alpha = as_alpha(alpha)
    if method not in ("bowyer-watson", "qhull"):
        raise ValueError(f"method is {method!r}; expected 'bowyer-watson' or 'qhull'")
    if particles is not None:
        particles = as_indices(particles, "particles", n)
    nb = neighbourhoods(centres, n_neighbors, particles)
    if method == "qhull" or not np.isfinite(alpha):
        # alpha = inf is the convex hull, whose large tetrahedra need a true Delaunay
        # triangulation, not one inside a finite enclosing tetrahedron
        volume = np.array([_qhull_volume(corners[row].reshape(-1, 3), alpha) for row in nb])
    else:
        points, ids = _merged_jittered(corners)
        volume, ok = _k.neighbourhood_volumes(points, ids, nb, alpha)
        for i in np.flatnonzero(~ok):
            volume[i] = _qhull_volume(corners[nb[i]].reshape(-1, 3), alpha)
    solid = particle_volume[nb].sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(volume > 0, solid / volume, np.nan)


def _merged(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Distinct corner positions, the row of each particle's corners among them, and the scale.

    Corners closer than the scale (``JITTER`` times the median particle size, but at least 1e-12
    of the largest coordinate, so that it stays far above the rounding of the coordinates
    themselves) are one point.
    """
    flat = corners.reshape(-1, 3)
    size = float(np.median(np.ptp(corners, axis=1).max(axis=1))) if len(corners) else 0.0
    scale = max(JITTER * size, 1e-12 * float(np.abs(flat).max(initial=0.0)), 1e-300)
    keys = np.round(flat / scale).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    ids = inverse.reshape(corners.shape[:2]).astype(np.int64)
    return np.ascontiguousarray(flat[first]), np.ascontiguousarray(ids), scale


def _merged_jittered(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_merged`'s points, each jittered by up to its scale, and the corners' rows."""
    points, ids, scale = _merged(corners)
    rng = np.random.default_rng(20120216)  # fixed: the same input gives the same output
    points = points + rng.uniform(-1.0, 1.0, size=(len(points), 3)) * scale
    return np.ascontiguousarray(points), ids


def _qhull_volume(points: np.ndarray, alpha: float) -> float:
    tri = triangulate(points)
    if tri is None:
        return 0.0
    keep = (tri.radius < alpha) & ~tri.flat
    return float(np.abs(tri.six_v[keep]).sum() / 6.0)
