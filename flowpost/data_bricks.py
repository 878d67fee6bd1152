"""Seeded synthetic bricks (docs/conventions.md, rule 9): the paper's brick (:data:`BRICK_SIZE`,
:data:`DENSITY`), a box's corners (:func:`brick_corners`), a random cloud of bricks
(:func:`make_brick_cloud`) and a regular packing of them (:func:`make_packing`), as plain arrays
(:class:`BrickCloud`). Body x = length (31 mm), body y = height (8 mm), body z = width (15 mm),
the engine's convention.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from flowpost.core.checks import as_array, as_int
from flowpost.core.quaternion import normalise, rotate
from flowpost.io.schema import BOX_CORNER_SIGNS

__all__ = ["BrickCloud", "BRICK_SIZE", "DENSITY", "brick_corners", "random_quaternions",
           "make_brick_cloud", "make_packing"]

BRICK_SIZE = (0.031, 0.008, 0.015)
"""Outer size of the paper's brick along body x, y, z (length, height, width), m."""
DENSITY = 1700.0
"""Density of the paper's bricks, kg/m^3."""

_DEFAULT_REGION = ((0.0, 0.4), (0.0, 0.2), (0.0, 0.6))


class BrickCloud(NamedTuple):
    """Bricks as plain arrays."""

    centres: np.ndarray      # (N, 3) m
    orientation: np.ndarray  # (N, 4) unit quaternions (w, x, y, z), body -> lab
    corners: np.ndarray      # (N, 8, 3) m
    volume: np.ndarray       # (N,) m^3
    size: tuple               # (3,) outer size along body x, y, z, m


def brick_corners(centres, orientation, size=BRICK_SIZE) -> np.ndarray:
    """(N, 8, 3) corners of boxes of outer ``size`` (m, along body x, y, z) at ``centres`` (m)
    turned by ``orientation`` (unit quaternions w, x, y, z).

    Examples
    --------
    >>> brick_corners([[0, 0, 0]], [[1, 0, 0, 0]], size=(2, 2, 2))[0, 0]
    array([-1., -1., -1.])
    """
    centres = as_array(centres, "centres", shape=(None, 3))
    orientation = as_array(orientation, "orientation", shape=(len(centres), 4))
    half = np.asarray(size, dtype=np.float64) / 2.0
    return centres[:, None, :] + rotate(orientation[:, None, :], BOX_CORNER_SIGNS * half)


def random_quaternions(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 4) unit quaternions (w, x, y, z), uniform over the rotations, drawn from ``rng``."""
    # Normalised 4-D Gaussians are uniform on SO(3) (Shoemake).
    return normalise(rng.standard_normal((n, 4)))


def make_brick_cloud(n: int, region=_DEFAULT_REGION, seed: int = 0, size=BRICK_SIZE) -> BrickCloud:
    """``n`` randomly oriented bricks with centres uniform in a box ``region``.

    Bricks may overlap: this is a cloud of corners for geometric algorithms, not a packing.

    Parameters
    ----------
    n : int
        Number of bricks.
    region : (3, 2) array_like of float, m
        ``[[x_lo, x_hi], [y_lo, y_hi], [z_lo, z_hi]]`` of the centres (default 0.4 x 0.2 x 0.6 m,
        the paper's release box).
    seed : int
    size : (3,) outer brick size along body x, y, z, m.

    Examples
    --------
    >>> cloud = make_brick_cloud(100, seed=1)
    >>> cloud.corners.shape, bool(cloud.centres[:, 0].max() <= 0.4)
    ((100, 8, 3), True)
    """
    n = as_int(n, "n", minimum=0)
    region = as_array(region, "region", shape=(3, 2))
    if np.any(region[:, 1] < region[:, 0]):
        raise ValueError("region has a lower bound above its upper bound; expected [[lo, hi]] * 3")
    rng = np.random.default_rng(seed)
    centres = region[:, 0] + rng.random((n, 3)) * (region[:, 1] - region[:, 0])
    q = random_quaternions(rng, n)
    volume = np.full(n, float(np.prod(size)))
    return BrickCloud(centres, q, brick_corners(centres, q, size), volume, tuple(size))


def make_packing(counts=(4, 10, 8), size=BRICK_SIZE, gap=(0.0, 0.0, 0.0),
                 origin=(0.0, 0.0, 0.0)) -> BrickCloud:
    """A perfect lattice of identical axis-aligned bricks (a regular packing).

    Brick ``(i, j, k)`` has its centre at ``origin + (i, j, k) * (size + gap) + size / 2``, so the
    packing fills ``[origin, origin + counts * (size + gap) - gap]``. With zero gap its solid fraction
    is exactly 1 inside that box; with gaps it is ``prod(size) / prod(size + gap)`` per lattice
    cell.

    Parameters
    ----------
    counts : (3,) ints, bricks along x, y, z.
    size : (3,) outer brick size along body x, y, z, m.
    gap : (3,) gap between neighbouring bricks along x, y, z, m.
    origin : (3,) lower corner of the packing, m.

    Examples
    --------
    >>> p = make_packing((2, 1, 1), size=(1, 1, 1), gap=(0.5, 0, 0))
    >>> p.centres[:, 0]
    array([0.5, 2. ])
    """
    counts = [as_int(c, "counts", minimum=1) for c in counts]
    size = np.asarray(size, dtype=np.float64)
    pitch = size + as_array(gap, "gap", shape=(3,))
    idx = np.stack(np.meshgrid(*[np.arange(c) for c in counts], indexing="ij"), -1).reshape(-1, 3)
    centres = as_array(origin, "origin", shape=(3,)) + idx * pitch + size / 2
    q = np.tile([1.0, 0.0, 0.0, 0.0], (len(centres), 1))
    volume = np.full(len(centres), float(np.prod(size)))
    return BrickCloud(centres, q, brick_corners(centres, q, size), volume, tuple(size))
