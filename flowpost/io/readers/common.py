"""What the readers of other codes' runs share: option checks and sphere shapes."""

from __future__ import annotations

import numpy as np

from flowpost.io.schema import ShapeRecord
from flowpost.io.wording import ParameterError

__all__ = ["check_options", "species_of_spheres", "sphere_shape"]


def check_options(**options) -> None:
    """Refuse a non-positive ``radius`` (m), ``density`` (kg/m^3) or ``dt`` (s), naming the
    parameter (a :class:`~flowpost.io.wording.ParameterError`)."""
    units = {"radius": "m", "density": "kg/m^3", "dt": "s"}
    for name, value in options.items():
        if value is not None and not float(value) > 0:
            raise ParameterError(f"`{name}` is {value}; expected a value > 0 in {units[name]}",
                                 [name])


def sphere_shape(radius: float, mass: float, name: str = "sphere") -> ShapeRecord:
    """A sphere as a :class:`ShapeRecord`: one vertex at the centre swept by ``radius`` (m).

    Examples
    --------
    >>> s = sphere_shape(0.01, 1.0)
    >>> round(s.volume * 1e6, 4), s.principal_inertia[0]
    (4.1888, np.float64(4e-05))
    """
    volume = 4.0 / 3.0 * np.pi * radius**3
    inertia = np.full(3, 0.4 * mass * radius**2)
    return ShapeRecord(name, np.zeros((1, 3)), np.zeros((0, 2), np.int64),
                       np.zeros((0, 3), np.int64), radius, volume, inertia)


def species_of_spheres(radius: np.ndarray, mass: np.ndarray):
    """Group particles by radius into sphere shapes: (species (N,), shapes)."""
    r = np.round(radius, 12)
    unique, species = np.unique(r, return_inverse=True)
    shapes = []
    for k, rk in enumerate(unique):
        if not rk > 0:
            raise ValueError(f"a particle radius is {rk}; expected > 0")
        m = mass[species == k]
        shapes.append(sphere_shape(float(rk), float(np.nanmean(m)) if np.any(np.isfinite(m))
                                   else np.nan, name=f"sphere r={rk:g}"))
    return species.astype(np.int64), shapes
