"""Numba kernel of the groups of linked particles (see :func:`flowpost.fronts.eviction.linked_groups`).

Two centres are *linked* when their squared distance, summed axis by axis in the order x, y, z as
``scipy.spatial.cKDTree.query_pairs`` sums it, is at most ``radius ** 2``; the groups are the
connected components of that graph. The kernel never lists the links, whose number grows as the
square of the particles per linking ball (a dense cloud of N particles in a fixed volume has
O(N^2)):

1. The space is cut into cubic cells of side ``h = radius / sqrt(3) (1 - 2^-20)``, so any two
   centres of one cell are linked: a cell is linked whole. Checked, not assumed: the squared
   diagonal of the box of a cell's centres, summed as a pair's distance is, bounds every pair's
   (rounding is monotonic), and a cell whose diagonal exceeds ``radius`` (coordinates so far from
   the cloud's corner that their rounding is a sizeable part of a cell) makes the kernel give up,
   for the caller's k-d tree.
2. Two centres closer than ``radius`` lie in cells at most ``ceil(radius / h) = 2`` apart along
   each axis, so each cell is compared with the 124 cells of its 5 x 5 x 5 block, each pair once.
   Cells already in one group (union-find on cells, path halving, union by size) are skipped;
   so are cells whose boxes are farther apart than ``radius`` (the squared gap, summed the same
   way, is at most any pair's); otherwise their centres are compared pair by pair until one link
   is found.

Time O(N log N) for the sort by cell, plus the pairwise tests of neighbouring cells in different
groups (at most the product of their counts; few, since a dense cell is linked to its neighbours
by the first pairs tested). Memory O(N).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numba import types as nt

from flowpost._config import JIT

_I = nt.int64
_IDX = nt.int64[::1]


@njit(_I(_IDX, _I), **JIT)
def _root(parent, a):
    """The root of ``a`` in the union-find forest ``parent``, halving the path on the way."""
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


@njit(_I(_IDX, _IDX, _IDX, _I, _I, _I), **JIT)
def _first_cell(cx, cy, cz, x, y, z):
    """Index of the first cell whose coordinates are >= (x, y, z) in lexicographic order."""
    lo = 0
    hi = cx.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if cx[mid] < x or (cx[mid] == x and (cy[mid] < y or (cy[mid] == y and cz[mid] < z))):
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(**JIT)
def linked_labels(points, cell, order, radius):
    """Group of each point: ``labels`` (n,) int64, numbered 0, 1, ... in the order of each group's
    lowest point index, the number of groups, and ``ok``: False (and the labels undefined) when a
    cell's centres are not all linked (see the module's docstring).

    points (n, 3) float64; cell (n, 3) int64: the cell of each point (floor of
    ``(points - min) / h``, h the side of the module's cells for ``radius``); order (n,) int64:
    the points sorted by cell, lexicographically (``numpy.lexsort``).
    """
    n = points.shape[0]
    labels = np.full(n, -1, dtype=np.int64)
    if n == 0:
        return labels, 0, True
    r2 = radius * radius
    # cells: runs of equal coordinates in `order`
    start = np.empty(n + 1, dtype=np.int64)
    n_cells = 0
    for k in range(n):
        i = order[k]
        if k == 0:
            new = True
        else:
            j = order[k - 1]
            new = cell[i, 0] != cell[j, 0] or cell[i, 1] != cell[j, 1] or cell[i, 2] != cell[j, 2]
        if new:
            start[n_cells] = k
            n_cells += 1
    start[n_cells] = n
    cx = np.empty(n_cells, dtype=np.int64)
    cy = np.empty(n_cells, dtype=np.int64)
    cz = np.empty(n_cells, dtype=np.int64)
    box_lo = np.empty((n_cells, 3))
    box_hi = np.empty((n_cells, 3))
    pts = np.empty((n, 3))                   # the points in cell order, contiguous per cell
    for c in range(n_cells):
        i0 = order[start[c]]
        cx[c] = cell[i0, 0]
        cy[c] = cell[i0, 1]
        cz[c] = cell[i0, 2]
        for d in range(3):
            box_lo[c, d] = np.inf
            box_hi[c, d] = -np.inf
        for k in range(start[c], start[c + 1]):
            for d in range(3):
                v = points[order[k], d]
                pts[k, d] = v
                box_lo[c, d] = min(box_lo[c, d], v)
                box_hi[c, d] = max(box_hi[c, d], v)
        ex = box_hi[c, 0] - box_lo[c, 0]
        ey = box_hi[c, 1] - box_lo[c, 1]
        ez = box_hi[c, 2] - box_lo[c, 2]
        s = ex * ex
        s += ey * ey
        s += ez * ez
        if s > r2:
            return labels, 0, False
    parent = np.arange(n_cells, dtype=np.int64)
    size = np.ones(n_cells, dtype=np.int64)
    for a in range(n_cells):
        for dx in range(-2, 3):
            for dy in range(-2, 3):
                b = _first_cell(cx, cy, cz, cx[a] + dx, cy[a] + dy, cz[a] - 2)
                while b < n_cells and cx[b] == cx[a] + dx and cy[b] == cy[a] + dy \
                        and cz[b] <= cz[a] + 2:
                    if b > a:
                        ra = _root(parent, a)
                        rb = _root(parent, b)
                        if ra != rb:
                            gx = max(0.0, box_lo[b, 0] - box_hi[a, 0], box_lo[a, 0] - box_hi[b, 0])
                            gy = max(0.0, box_lo[b, 1] - box_hi[a, 1], box_lo[a, 1] - box_hi[b, 1])
                            gz = max(0.0, box_lo[b, 2] - box_hi[a, 2], box_lo[a, 2] - box_hi[b, 2])
                            gap2 = gx * gx
                            gap2 += gy * gy
                            gap2 += gz * gz
                            linked = False
                            if gap2 <= r2:
                                for k in range(start[a], start[a + 1]):
                                    for q in range(start[b], start[b + 1]):
                                        ex = pts[k, 0] - pts[q, 0]
                                        ey = pts[k, 1] - pts[q, 1]
                                        ez = pts[k, 2] - pts[q, 2]
                                        s = ex * ex
                                        s += ey * ey
                                        s += ez * ez
                                        if s <= r2:
                                            linked = True
                                            break
                                    if linked:
                                        break
                            if linked:
                                if size[ra] < size[rb]:
                                    ra, rb = rb, ra
                                parent[rb] = ra
                                size[ra] += size[rb]
                    b += 1
    # groups numbered by their lowest point index
    group = np.full(n_cells, -1, dtype=np.int64)
    point_cell = np.empty(n, dtype=np.int64)
    for c in range(n_cells):
        for k in range(start[c], start[c + 1]):
            point_cell[order[k]] = c
    n_groups = 0
    for i in range(n):
        r = _root(parent, point_cell[i])
        if group[r] < 0:
            group[r] = n_groups
            n_groups += 1
        labels[i] = group[r]
    return labels, n_groups, True
