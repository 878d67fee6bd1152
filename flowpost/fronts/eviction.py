"""Isolated-particle eviction (Mollon et al. 2012, Appendix A1).

A particle whose centre has no other particle centre within ``radius`` has left the main flow; it
is evicted from the front, density and envelope computations at that frame. The test is made anew at
every frame, so a particle that rejoins the flow is counted again.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from flowpost.core.checks import as_points, as_positive

__all__ = ["evict_isolated"]


def evict_isolated(centres, radius: float = 0.03) -> np.ndarray:
    """Flag the particles that belong to the main flow.

    A particle is kept when at least one *other* particle centre lies at a distance
    ``<= radius`` from its own centre (paper: 30 mm, about one brick length).

    Parameters
    ----------
    centres : (N, 3) ndarray of float, m
        Particle centres at one frame.
    radius : float, m
        Isolation distance, > 0.

    Returns
    -------
    kept : (N,) ndarray of bool
        True for particles kept, False for evicted ones. A single particle is always evicted.

    Notes
    -----
    One k-d tree query of the two nearest centres per particle (scipy.spatial.cKDTree), so
    O(N log N). Coincident centres count as neighbours of each other.

    Examples
    --------
    >>> import numpy as np
    >>> centres = np.array([[0.0, 0, 0], [0.02, 0, 0], [1.0, 0, 0]])
    >>> evict_isolated(centres, radius=0.03)
    array([ True,  True, False])
    """
    centres = as_points(centres, "centres")
    radius = as_positive(radius, "radius")
    n = len(centres)
    if n < 2:
        return np.zeros(n, dtype=bool)
    # k=2: the nearest hit is the particle itself (distance 0); the second is its nearest other one
    dist, _ = cKDTree(centres).query(centres, k=2)
    return dist[:, 1] <= radius
