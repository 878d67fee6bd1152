"""Static walls: half-space planes, rectangles and triangulated surfaces.

Each wall names the contact class bricks touch it with (``contact``, default
``brick_substrate``); the energy budget books each class's dissipation under its own names.

Walls have no thickness and no sweep radius: a brick touches a wall when its swept surface (the
core box grown by the sweep radius) reaches it. Planes and rectangles are one-sided: bricks live
on the side the normal points to. A triangulated surface is split into its faces, its unique
edges and its unique vertices, so that every geometric feature is tested exactly once (a brick
vertex against the face interiors, brick vertices and edges against the mesh edges, the mesh
edges against the brick faces and the mesh vertices against the brick).

The slope of the paper (docs/architecture.md, "Frame of reference and units") is two
half-spaces, ``y = -(x - x0) tan(theta)`` for the inclined part and ``y = 0`` for the horizontal
part; their union is exactly the substrate because each plane lies below the other where the
other applies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flowpost.core.checks import as_array, as_positive

from ._contact_kernels import (
    WALL_PLANE,
    WALL_POINT,
    WALL_RECTANGLE,
    WALL_SEGMENT,
    WALL_TRIANGLE,
)

__all__ = ["Plane", "Rectangle", "TriangleMesh", "slope_and_plane", "compile_walls",
           "WallArrays", "wall_table", "moved_table"]

_NDATA = 15


def _unit(v, name):
    v = as_array(v, name, shape=(3,))
    n = float(np.linalg.norm(v))
    if n == 0.0:
        raise ValueError(f"{name} is the zero vector; expected a direction")
    return v / n


@dataclass(frozen=True)
class Plane:
    """Half-space ``n . (x - point) <= 0`` is solid; bricks stay on the side ``n`` points to.

    Attributes
    ----------
    point : (3,) ndarray of float, m
    normal : (3,) ndarray of float (unit)
    name : str
    remove_at : float, s
        Simulation time at which the wall disappears (``inf``: never).
    contact : str
        The contact class bricks touch it with (``brick_substrate``, or a class of the
        scenario's ``[contact.<name>]`` tables such as ``box``).
    """

    point: np.ndarray
    normal: np.ndarray
    name: str = "plane"
    remove_at: float = math.inf
    contact: str = "brick_substrate"

    def __post_init__(self):
        object.__setattr__(self, "point", as_array(self.point, "point", shape=(3,)))
        object.__setattr__(self, "normal", _unit(self.normal, "normal"))


@dataclass(frozen=True)
class Rectangle:
    """A one-sided rectangle: centre, normal, in-plane axis ``u`` and half sizes along u and
    ``v = normal x u``.

    Examples
    --------
    >>> r = Rectangle(centre=[0, 0, 0], normal=[0, 1, 0], u=[1, 0, 0], half_u=0.2, half_v=0.1)
    >>> r.v
    array([ 0.,  0., -1.])
    """

    centre: np.ndarray
    normal: np.ndarray
    u: np.ndarray
    half_u: float
    half_v: float
    name: str = "rectangle"
    remove_at: float = math.inf
    contact: str = "brick_substrate"

    def __post_init__(self):
        object.__setattr__(self, "centre", as_array(self.centre, "centre", shape=(3,)))
        n = _unit(self.normal, "normal")
        u = as_array(self.u, "u", shape=(3,))
        u = u - np.dot(u, n) * n
        if np.linalg.norm(u) < 1e-12:
            raise ValueError("u is parallel to normal; expected an in-plane direction")
        object.__setattr__(self, "normal", n)
        object.__setattr__(self, "u", u / np.linalg.norm(u))
        object.__setattr__(self, "half_u", as_positive(self.half_u, "half_u"))
        object.__setattr__(self, "half_v", as_positive(self.half_v, "half_v"))

    @property
    def v(self) -> np.ndarray:
        return np.cross(self.normal, self.u)


@dataclass(frozen=True)
class TriangleMesh:
    """A triangulated surface; face normals follow the winding (counter-clockwise seen from the
    side where the bricks are).

    Attributes
    ----------
    vertices : (V, 3) ndarray of float, m
    triangles : (T, 3) ndarray of int
    """

    vertices: np.ndarray
    triangles: np.ndarray
    name: str = "mesh"
    remove_at: float = math.inf
    contact: str = "brick_substrate"
    _edges: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        v = as_array(self.vertices, "vertices", shape=(None, 3), min_rows=3)
        t = as_array(self.triangles, "triangles", shape=(None, 3), dtype=np.int64, min_rows=1)
        if t.min() < 0 or t.max() >= len(v):
            raise ValueError(f"triangles index vertices 0..{len(v) - 1}; got {t.min()}..{t.max()}")
        area = np.linalg.norm(np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]), axis=1)
        if np.any(area <= 0):
            raise ValueError(f"triangles has {int(np.sum(area <= 0))} degenerate triangle(s)")
        e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "triangles", t)
        object.__setattr__(self, "_edges", np.unique(e, axis=0))

    @property
    def edges(self) -> np.ndarray:
        """(E, 2) unique edges."""
        return self._edges


def slope_and_plane(slope_angle_deg: float, transition_x: float = 0.0):
    """The paper's substrate: an inclined plane for x < x0 and a horizontal one for x >= x0.

    Examples
    --------
    >>> slope, flat = slope_and_plane(45.0)
    >>> np.round(slope.normal, 4)
    array([0.7071, 0.7071, 0.    ])
    """
    theta = math.radians(float(slope_angle_deg))
    if not 0.0 <= theta < math.pi / 2:
        raise ValueError(f"slope_angle_deg is {slope_angle_deg}; expected in [0, 90)")
    p = [float(transition_x), 0.0, 0.0]
    return (Plane(p, [math.sin(theta), math.cos(theta), 0.0], name="slope"),
            Plane(p, [0.0, 1.0, 0.0], name="horizontal"))


@dataclass(frozen=True)
class WallArrays:
    """Wall elements as the kernels take them.

    ``wtype (W,)``, ``wdata (W, 15)``, bounding boxes ``lo``/``hi (W, 3)``, ``owner (W,)`` the
    index of the user wall each element comes from.
    """

    wtype: np.ndarray
    wdata: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    owner: np.ndarray


def compile_walls(walls) -> WallArrays:
    """Flatten walls into kernel arrays."""
    types, data, lo, hi, owner = [], [], [], [], []

    def add(t, values, pts, k):
        row = np.zeros(_NDATA)
        row[: len(values)] = values
        types.append(t)
        data.append(row)
        pts = np.atleast_2d(pts)
        lo.append(pts.min(axis=0))
        hi.append(pts.max(axis=0))
        owner.append(k)

    big = np.full(3, 1e300)
    for k, w in enumerate(walls):
        if isinstance(w, Plane):
            add(WALL_PLANE, np.concatenate([w.point, w.normal]), np.stack([-big, big]), k)
        elif isinstance(w, Rectangle):
            corners = np.array([w.centre + su * w.half_u * w.u + sv * w.half_v * w.v
                                for su in (-1, 1) for sv in (-1, 1)])
            add(WALL_RECTANGLE, np.concatenate([w.centre, w.normal, w.u, w.v,
                                                [w.half_u, w.half_v]]), corners, k)
        elif isinstance(w, TriangleMesh):
            v, t = w.vertices, w.triangles
            for tri in t:
                p = v[tri]
                n = np.cross(p[1] - p[0], p[2] - p[0])
                add(WALL_TRIANGLE, np.concatenate([p.ravel(), n / np.linalg.norm(n)]), p, k)
            for e in w.edges:
                add(WALL_SEGMENT, np.concatenate([v[e[0]], v[e[1]]]), v[e], k)
            for p in v[np.unique(t)]:
                add(WALL_POINT, p, p, k)
        else:
            raise ValueError(f"walls[{k}] is a {type(w).__name__}; expected Plane, Rectangle "
                             "or TriangleMesh")
    if not types:
        return WallArrays(np.zeros(0, np.int64), np.zeros((0, _NDATA)), np.zeros((0, 3)),
                          np.zeros((0, 3)), np.zeros(0, np.int64))
    return WallArrays(np.array(types, dtype=np.int64), np.ascontiguousarray(data),
                      np.ascontiguousarray(lo), np.ascontiguousarray(hi),
                      np.array(owner, dtype=np.int64))


def wall_table(wall) -> dict:
    """A wall as its scenario ``[[walls]]`` table (what :func:`flowpost.engine.load_scenario` reads).

    Examples
    --------
    >>> wall_table(Plane([0, 0, 0], [0, 1, 0], name="floor", contact="box"))["normal"]
    [0.0, 1.0, 0.0]
    """
    d = {"name": wall.name, "contact": wall.contact}
    if math.isfinite(wall.remove_at):
        d["remove_at"] = float(wall.remove_at)
    if isinstance(wall, Plane):
        d.update(type="plane", point=wall.point.tolist(), normal=wall.normal.tolist())
    elif isinstance(wall, Rectangle):
        d.update(type="rectangle", centre=wall.centre.tolist(), normal=wall.normal.tolist(),
                 u=wall.u.tolist(), half_u=float(wall.half_u), half_v=float(wall.half_v))
    elif isinstance(wall, TriangleMesh):
        d.update(type="mesh", vertices=wall.vertices.tolist(),
                 triangles=wall.triangles.tolist())
    else:
        raise ValueError(f"wall is a {type(wall).__name__}; expected Plane, Rectangle or "
                         "TriangleMesh")
    return d


def moved_table(table: dict, rotation, translation) -> dict:
    """A wall table moved as a rigid body: ``x -> R x + t`` (directions rotated only)."""
    R = np.asarray(rotation, dtype=np.float64)
    t = np.asarray(translation, dtype=np.float64)
    out = dict(table)
    for key in ("point", "centre"):
        if key in out:
            out[key] = (R @ np.asarray(out[key], dtype=np.float64) + t).tolist()
    for key in ("normal", "u"):
        if key in out:
            out[key] = (R @ np.asarray(out[key], dtype=np.float64)).tolist()
    if "vertices" in out:
        out["vertices"] = (np.asarray(out["vertices"], dtype=np.float64) @ R.T + t).tolist()
    return out
