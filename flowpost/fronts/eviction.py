"""Isolated-particle eviction (Mollon et al. 2012, Appendix A1) and the groups of linked particles.

A particle whose centre has no other particle centre within ``radius`` has left the main flow; it
is evicted from the front, density and envelope computations at that frame. The test is made anew at
every frame, so a particle that rejoins the flow is counted again.

:func:`linked_groups` extends the test from one link to chains of them: the connected groups of
the particles linked by centre distances ``<= radius``, whose largest is the deposit's main mass
(:func:`flowpost.deposit.main_mass`). A lone particle is a group of its own.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from flowpost.core.checks import as_points, as_positive

__all__ = ["evict_isolated", "linked_groups"]

#: side of the cells of :func:`linked_groups` relative to its radius: a cell's diagonal is
#: shorter than the radius by 2^-20 of it, far above the rounding of a squared distance
CELL_SIDE = (1.0 - 2.0**-20) / np.sqrt(3.0)


def evict_isolated(centres: ArrayLike, radius: float = 0.03) -> np.ndarray:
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
    O(N log N), the particles queried in the tree's order (cache-friendly). Coincident centres
    count as neighbours of each other.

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
    # k=2: the nearest hit is the particle itself (distance 0); the second is its nearest other one.
    # Queried in the tree's own order (its leaves'), where successive queries walk the same
    # nodes: half the time of the input's order at 10^5 particles, the same distances.
    tree = cKDTree(centres)
    dist, _ = tree.query(tree.data[tree.indices], k=2)
    kept = np.empty(n, dtype=bool)
    kept[tree.indices] = dist[:, 1] <= radius
    return kept


def linked_groups(centres, radius: float = 0.03) -> tuple[np.ndarray, int]:
    """The connected groups of particles linked by centre distances ``<= radius``.

    Two particles are linked when their centres lie within ``radius`` of each other (the squared
    distance, summed over x, y, z in that order, ``<= radius ** 2``: exactly the test of
    ``scipy.spatial.cKDTree.query_pairs``); a group is a connected component of those links.

    Parameters
    ----------
    centres : (N, 3) ndarray of float, m
    radius : float, m
        Link distance, > 0.

    Returns
    -------
    labels : (N,) ndarray of int64
        Group of each particle, numbered 0, 1, ... in the order of each group's lowest particle
        index (as ``scipy.sparse.csgraph.connected_components`` numbers them).
    n_groups : int

    Notes
    -----
    The links are never listed: their number grows as the square of the particles within a
    radius of each other, O(N^2) for a dense cloud. Cells of side ``radius / sqrt(3)`` are linked
    whole (any two centres of one cell are linked), and neighbouring cells up to two apart are
    joined (union-find) at the first link found between them (``_eviction_kernels``; the
    definitions in docs/algorithms.md, "Deposit metrics"). O(N log N) time and O(N) memory. A
    cloud whose coordinates lie so far from its corner that their rounding is a sizeable part of
    a cell (beyond 2^40 cells) goes to ``cKDTree.query_pairs`` and
    ``scipy.sparse.csgraph.connected_components``, the same links.

    Examples
    --------
    >>> centres = [[0, 0, 0], [0.02, 0, 0], [1, 0, 0], [0.04, 0, 0], [1.01, 0, 0]]
    >>> labels, n = linked_groups(centres, radius=0.03)
    >>> labels.tolist(), n
    ([0, 0, 1, 0, 1], 2)
    """
    # the kernels' module on first use: its helpers' explicit signatures compile on import
    from flowpost.fronts import _eviction_kernels as _k

    centres = as_points(centres, "centres")
    radius = as_positive(radius, "radius")
    n = len(centres)
    if n == 0:
        return np.zeros(0, dtype=np.int64), 0
    side = radius * CELL_SIDE
    lo = centres.min(axis=0)
    span = float(np.max(centres.max(axis=0) - lo)) / side
    if span < 2.0**40:
        cell = np.floor((centres - lo) / side).astype(np.int64)
        order = np.lexsort((cell[:, 2], cell[:, 1], cell[:, 0])).astype(np.int64)
        labels, n_groups, ok = _k.linked_labels(np.ascontiguousarray(centres), cell, order, radius)
        if ok:
            return labels, int(n_groups)
    return _tree_groups(centres, radius)


def _tree_groups(centres: np.ndarray, radius: float) -> tuple[np.ndarray, int]:
    """:func:`linked_groups` from the listed links (memory in the number of links)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(centres)
    pairs = cKDTree(centres).query_pairs(radius, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    n_groups, labels = connected_components(graph, directed=False)
    return labels.astype(np.int64), int(n_groups)
