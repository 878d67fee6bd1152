"""Brick shapes: a box core swept by a sphere (a spheropolyhedron, paper Sect. 2, Fig. 2).

A brick keeps its *outer* dimensions: the core box is the outer box minus ``2 r`` along each axis,
and sweeping a sphere of radius ``r`` over the core gives back the outer length, height and width
with rounded edges and corners. Body axes: length along x, height along y, width along z, so the
identity orientation lies flat on its largest face (paper: 31 x 15 x 8 mm bricks).

Mass properties are exact: the swept box decomposes into the core box, six face slabs of thickness
``r``, twelve quarter cylinders along the edges and eight sphere octants at the corners, each of
which has a closed-form volume and second moment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flowpost.core.checks import as_positive

from ._geometry_kernels import EDGES, VSIGN

__all__ = ["Shape", "brick", "box_vertices", "BOX_EDGES", "BOX_FACES"]

# Vertex k of the core box has coordinates ((2 bx - 1) a_x, (2 by - 1) a_y, (2 bz - 1) a_z)
# with k = bx + 2 by + 4 bz; the contact kernels rely on this numbering, so the sign table and
# the 12 edges (4 along x, 4 along y, 4 along z) are theirs.
_SIGNS = VSIGN
#: The 12 edges of the box as vertex pairs: 4 along x, 4 along y, 4 along z.
BOX_EDGES = EDGES

#: The 6 faces, counter-clockwise seen from outside: -x, +x, -y, +y, -z, +z.
BOX_FACES = np.array(
    [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]],
    dtype=np.int64,
)


def box_vertices(half_extents) -> np.ndarray:
    """The 8 vertices of a box centred on the origin.

    Parameters
    ----------
    half_extents : (3,) array_like of float, m

    Returns
    -------
    (8, 3) ndarray of float, m
        Vertex ``k = bx + 2 by + 4 bz`` at ``(2 b - 1) * half_extents``.

    Examples
    --------
    >>> box_vertices([1.0, 2.0, 3.0])[7]
    array([1., 2., 3.])
    """
    return _SIGNS * np.asarray(half_extents, dtype=np.float64)


def _cuboid_second_moments(dims, centre):
    """Integral of (x^2, y^2, z^2) over a cuboid of size ``dims`` centred at ``centre``."""
    v = dims[0] * dims[1] * dims[2]
    return v, np.array([v * (dims[k] ** 2 / 12.0 + centre[k] ** 2) for k in range(3)])


def swept_box_mass_properties(half_extents, sweep_radius):
    """Volume and per-axis second moments of a box swept by a sphere (uniform unit density).

    Returns ``(volume, m2)`` where ``m2[k]`` is the integral of ``x_k^2`` over the solid, so the
    inertia of a body of density ``rho`` is ``rho * (m2[1] + m2[2], m2[0] + m2[2], m2[0] + m2[1])``.
    """
    a = np.asarray(half_extents, dtype=np.float64)
    r = float(sweep_radius)
    vol = 0.0
    m2 = np.zeros(3)
    # Core box.
    v, s = _cuboid_second_moments(2 * a, np.zeros(3))
    vol += v
    m2 += s
    # Six slabs r thick on the faces.
    for k in range(3):
        dims = 2 * a.copy()
        dims[k] = r
        centre = np.zeros(3)
        centre[k] = a[k] + r / 2
        v, s = _cuboid_second_moments(dims, centre)
        vol += 2 * v
        m2 += 2 * s
    # Twelve quarter cylinders. For an edge along axis k, in the two other axes (u, w) the
    # quarter disc of radius r sits at (a_u + p, a_w + q), p, q >= 0; its area is pi r^2 / 4,
    # first moments r^3 / 3 and second moments pi r^4 / 16 about the edge line.
    area = math.pi * r * r / 4
    first = r**3 / 3
    second = math.pi * r**4 / 16
    for k in range(3):
        length = 2 * a[k]
        u, w = [m for m in range(3) if m != k]
        vol += 4 * area * length
        m2[k] += 4 * area * length**3 / 12
        for m in (u, w):
            m2[m] += 4 * length * (a[m] ** 2 * area + 2 * a[m] * first + second)
    # Eight sphere octants at the corners: volume pi r^3 / 6, first moment pi r^4 / 16 and second
    # moment pi r^5 / 30 along each axis (one eighth of the sphere's 4 pi r^5 / 15).
    vo = math.pi * r**3 / 6
    vol += 8 * vo
    for m in range(3):
        m2[m] += 8 * (a[m] ** 2 * vo + 2 * a[m] * math.pi * r**4 / 16 + math.pi * r**5 / 30)
    return vol, m2


@dataclass(frozen=True)
class Shape:
    """A brick: a box core of half extents ``half_extents`` swept by ``sweep_radius``.

    Attributes
    ----------
    name : str
    half_extents : (3,) ndarray of float, m
        Half sizes of the core box (body frame; the outer size is ``2 * (half + r)``).
    sweep_radius : float, m
    density : float, kg/m^3
    volume : float, m^3
        Volume of the swept solid.
    mass : float, kg
    principal_inertia : (3,) ndarray of float, kg m^2
        About the centre of mass, along the body axes (principal by symmetry).
    """

    name: str
    half_extents: np.ndarray
    sweep_radius: float
    density: float
    volume: float
    mass: float
    principal_inertia: np.ndarray

    @property
    def vertices(self) -> np.ndarray:
        """(8, 3) core-box vertices in the body frame, m."""
        return box_vertices(self.half_extents)

    @property
    def outer_dimensions(self) -> np.ndarray:
        """(3,) outer size along the body axes (length, height, width), m."""
        return 2.0 * (self.half_extents + self.sweep_radius)

    @property
    def bounding_radius(self) -> float:
        """Radius of the sphere about the centre that contains the whole brick, m."""
        return float(np.linalg.norm(self.half_extents) + self.sweep_radius)

    def to_record(self):
        """The shape as the run file stores it (:class:`flowpost.io.ShapeRecord`)."""
        from flowpost.io import ShapeRecord

        return ShapeRecord(
            name=self.name,
            vertices=self.vertices,
            edges=BOX_EDGES.copy(),
            faces=BOX_FACES.copy(),
            sweep_radius=float(self.sweep_radius),
            volume=float(self.volume),
            principal_inertia=np.asarray(self.principal_inertia, dtype=np.float64),
        )


def brick(length: float = 0.031, width: float = 0.015, height: float = 0.008,
          sweep_radius: float = 0.001, density: float = 1700.0, name: str = "brick") -> Shape:
    """A rounded brick with the given outer dimensions.

    Parameters
    ----------
    length, width, height : float, m
        Outer dimensions along body x, z and y (paper: 31 x 15 x 8 mm).
    sweep_radius : float, m
        Radius of the sweeping sphere; must be below half the smallest dimension.
    density : float, kg/m^3
        Paper: 1,700.

    Returns
    -------
    Shape

    Examples
    --------
    >>> b = brick()
    >>> [round(float(x) * 1000, 3) for x in b.half_extents]
    [14.5, 3.0, 6.5]
    >>> round(b.mass * 1000, 3)  # grams: a little less than 1700 * 31 * 15 * 8 mm^3
    6.247
    """
    length = as_positive(length, "length")
    width = as_positive(width, "width")
    height = as_positive(height, "height")
    sweep_radius = as_positive(sweep_radius, "sweep_radius")
    density = as_positive(density, "density")
    smallest = min(length, width, height)
    if not 2 * sweep_radius < smallest:
        raise ValueError(f"sweep_radius is {sweep_radius}; expected below half the smallest "
                         f"outer dimension ({smallest / 2})")
    half = np.array([length, height, width]) / 2 - sweep_radius
    vol, m2 = swept_box_mass_properties(half, sweep_radius)
    inertia = density * np.array([m2[1] + m2[2], m2[0] + m2[2], m2[0] + m2[1]])
    return Shape(name=name, half_extents=half, sweep_radius=float(sweep_radius),
                 density=float(density), volume=float(vol), mass=float(density * vol),
                 principal_inertia=inertia)
