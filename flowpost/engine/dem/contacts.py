"""Contact detection between two bricks, or a brick and a wall, as plain arrays.

The simulation runs the same kernels inside its step loop; these wrappers expose them for
inspection, tests and plots. Sub-contacts follow the paper's sub-element decomposition
(Sect. 2): vertex-face, vertex-edge and vertex-vertex come out of one clamping test of each
vertex against the other core box, edge-edge contacts are kept when both closest points are
interior to their edges (face-face contact becomes several vertex-face contacts). An edge-edge
contact's overlap is reduced by the largest overlap of the four end vertices against the other
core box, so that it grows from zero where the closest points leave an edge end (where the
vertex contact already holds the same overlap) and the contact force stays continuous.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from flowpost.core import quaternion as quat
from flowpost.core.checks import as_array

from ._box_box_kernels import box_box
from ._contact_kernels import CB_COLS, SCRATCH_ROWS, K, box_wall
from .shapes import Shape
from .walls import compile_walls

__all__ = ["SubContacts", "pair_contacts", "wall_contacts", "feature_kind"]


class SubContacts(NamedTuple):
    """Sub-contacts of one pair.

    Attributes
    ----------
    feature : (M,) ndarray of int
        Feature ids (see :func:`feature_kind`).
    point : (M, 3) ndarray of float, m
        Contact points (middle of the overlap), lab frame.
    normal : (M, 3) ndarray of float
        Unit normals from the second body (or wall) to the first.
    overlap : (M,) ndarray of float, m
        Overlap h_n > 0.
    """

    feature: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    overlap: np.ndarray


def feature_kind(feature: int, wall: bool = False) -> str:
    """Human-readable kind of a feature id.

    Examples
    --------
    >>> feature_kind(3), feature_kind(9), feature_kind(16 + 12 * 2 + 5)
    ('vertex 3 of A / B', 'vertex 1 of B / A', 'edge 2 of A / edge 5 of B')
    """
    if wall:
        if feature < 8:
            return f"vertex {feature} / wall"
        if feature < 20:
            return f"edge {feature - 8} / mesh edge"
        return "mesh edge / face" if feature == 20 else "mesh vertex / box"
    if feature < 8:
        return f"vertex {feature} of A / B"
    if feature < 16:
        return f"vertex {feature - 8} of B / A"
    ea, eb = divmod(feature - 16, 12)
    return f"edge {ea} of A / edge {eb} of B"


def _pose(position, orientation, name):
    x = as_array(position, f"{name} position", shape=(3,))
    q = quat.normalise(as_array(orientation, f"{name} orientation", shape=(4,)))
    return x, np.ascontiguousarray(quat.to_matrix(q))


def _result(m, cf, cb):
    if m > K:
        raise RuntimeError(f"{m} sub-contacts exceed the {K} slots of a pair")
    return SubContacts(cf[:m].copy(), cb[:m, 0:3].copy(), cb[:m, 3:6].copy(), cb[:m, 12].copy())


def pair_contacts(shape_a: Shape, position_a, orientation_a, shape_b: Shape, position_b,
                  orientation_b) -> SubContacts:
    """Sub-contacts between brick A and brick B.

    Parameters
    ----------
    shape_a, shape_b : Shape
    position_a, position_b : (3,) array_like of float, m
    orientation_a, orientation_b : (4,) array_like of float (w, x, y, z)

    Examples
    --------
    >>> from flowpost.engine.dem.shapes import brick
    >>> b = brick()
    >>> c = pair_contacts(b, [0, 0.0079, 0], [1, 0, 0, 0], b, [0, 0, 0], [1, 0, 0, 0])
    >>> len(c.feature), round(float(c.overlap[0]) * 1e6, 3)  # stacked: 8 contacts, 0.1 mm
    (8, 100.0)
    """
    xa, ra = _pose(position_a, orientation_a, "A")
    xb, rb = _pose(position_b, orientation_b, "B")
    cf, cb = np.empty(K, np.int64), np.empty((K, CB_COLS))
    pos = np.stack([xa, xb])
    rot = np.ascontiguousarray(np.stack([ra, rb]))
    half = np.stack([shape_a.half_extents, shape_b.half_extents])
    rad = np.array([shape_a.sweep_radius, shape_b.sweep_radius])
    m = box_box(0, 1, pos, rot, 0, 1, half, rad, np.empty((SCRATCH_ROWS, 7)), cf, cb)
    return _result(m, cf, cb)


def wall_contacts(shape: Shape, position, orientation, wall) -> SubContacts:
    """Sub-contacts between a brick and a wall (Plane, Rectangle or TriangleMesh).

    Examples
    --------
    >>> from flowpost.engine.dem.shapes import brick
    >>> from flowpost.engine.dem.walls import Plane
    >>> c = wall_contacts(brick(), [0, 0.0039, 0], [1, 0, 0, 0], Plane([0, 0, 0], [0, 1, 0]))
    >>> len(c.feature)
    4
    """
    x, r = _pose(position, orientation, "brick")
    wa = compile_walls([wall])
    out = [np.empty((0,), np.int64), np.empty((0, 3)), np.empty((0, 3)), np.empty((0,))]
    parts = []
    for w in range(len(wa.wtype)):
        cf, cb = np.empty(K, np.int64), np.empty((K, CB_COLS))
        m = box_wall(x, r, shape.half_extents, shape.sweep_radius, wa.wtype[w], wa.wdata[w],
                     np.empty((8, 3)), cf, cb)
        parts.append(_result(m, cf, cb))
    if parts:
        out = [np.concatenate([getattr(p, f) for p in parts]) for f in SubContacts._fields]
    return SubContacts(*out)
