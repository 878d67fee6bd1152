"""The run-file schema: names, version, shape records and the error raised on a bad file.

The schema is an H5MD 1.1 profile (docs/schema.md). This module holds only the facts
shared by the writer and the reader, so that the two cannot drift apart.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from flowpost.core.checks import as_array, as_nonnegative, as_positive
from flowpost.io.wording import Spelling, spell

SCHEMA_VERSION = "1.0"
H5MD_VERSION = (1, 1)
PARTICLE_GROUP = "/particles/bricks"
H5MD_UNITS_VERSION = (1, 0)
TRAJECTORY_ELEMENTS = {
    # element name -> (trailing shape, unit in the H5MD units module's grammar)
    "position": ((3,), "m"),
    "orientation": ((4,), "1"),
    "velocity": ((3,), "m s-1"),
    "angular_velocity": ((3,), "rad s-1"),
}
#: Gravitational acceleration, m s-2; gravity points along -Y (docs/architecture.md, "Frame of
#: reference and units"). The one home of this number: the analysis, the synthetic data and the
#: engine read it here.
GRAVITY = 9.81
#: Gravity as a vector in flowpost's frame (X flow, Y up, Z lateral), m s-2.
GRAVITY_VECTOR = (0.0, -GRAVITY, 0.0)
ENERGY_NAMES = (
    "potential",
    "kinetic_x",
    "kinetic_y",
    "kinetic_z",
    "kinetic_rotation",
    "elastic",
    "dissipated_bs_normal",
    "dissipated_bs_tangential",
    "dissipated_bb_normal",
    "dissipated_bb_tangential",
)
DISSIPATION_COLUMNS = ("bs_normal", "bs_tangential", "bb_normal", "bb_tangential")
#: The 8 corners of a box, as signs along body x, y, z: corner ``k = bx + 2 by + 4 bz`` (x
#: fastest) has signs ``2 (bx, by, bz) - 1``. The one vertex order of boxes: the engine's
#: bricks, :func:`box_shape` and the synthetic bricks of :mod:`flowpost.data`.
BOX_CORNER_SIGNS = np.array([[(k >> 0) & 1, (k >> 1) & 1, (k >> 2) & 1] for k in range(8)],
                            dtype=np.float64) * 2.0 - 1.0
BOX_CORNER_SIGNS.setflags(write=False)
CONTACT_CLASSES = ("brick_brick", "brick_substrate")
CONTACT_KEYS = ("kn", "en2", "kt", "mu")

__all__ = [
    "SCHEMA_VERSION",
    "H5MD_VERSION",
    "H5MD_UNITS_VERSION",
    "PARTICLE_GROUP",
    "TRAJECTORY_ELEMENTS",
    "ENERGY_NAMES",
    "GRAVITY",
    "GRAVITY_VECTOR",
    "DISSIPATION_COLUMNS",
    "BOX_CORNER_SIGNS",
    "CONTACT_CLASSES",
    "CONTACT_KEYS",
    "RunFileError",
    "ShapeRecord",
]


class RunFileError(ValueError):
    """A run file that cannot be read as the schema says: the message names the file, the path
    inside it and what was expected.

    Parameters
    ----------
    file : path-like
        The file.
    where : str
        The place inside it (an HDF5 path, a line), or ``""``.
    problem : str
        What is wrong and what was expected; where it tells which parameter of the reader to pass
        or leave out, its mentions of ``params`` are marked as :mod:`flowpost.io.wording` says.
    params : iterable of str
        The parameters the problem names (``("dt",)``), for the command line to name its flags.
    """

    def __init__(self, file: str | os.PathLike, where: str, problem: str,
                 params: Iterable[str] = ()) -> None:
        self.file = str(file)
        self.where = where
        self.params = tuple(params)
        self.template = problem
        self.problem = spell(problem, self.params)
        super().__init__(self._text(self.problem))

    def _text(self, problem: str) -> str:
        inside = f" at {self.where}" if self.where else ""
        return f"{self.file}{inside}: {problem}"

    def __reduce__(self):
        # one process's error reaches another (a worker's) as it was raised
        return type(self), (self.file, self.where, self.template, self.params)

    def worded(self, spelling: Spelling | None = None) -> str:
        """The message with ``spelling``'s words for the parameters it names (Python's by
        default; see :mod:`flowpost.io.wording`)."""
        return self._text(spell(self.template, self.params, spelling))


@dataclass(frozen=True, eq=False)
class ShapeRecord:
    """One particle species as the run file stores it (``/parameters/shapes/<k>``).

    Parameters
    ----------
    name : str
        A label, e.g. ``"brick"``.
    vertices : (V, 3) ndarray of float, m
        Vertices of the core polyhedron in the body frame, about the centre of mass (before the
        sphere sweep).
    edges : (E, 2) ndarray of int
        Vertex index pairs.
    faces : (Fc, Vmax) ndarray of int
        Vertex indices of each face, padded with -1.
    sweep_radius : float, m
        Radius of the sphere swept over the core (0 for a sharp polyhedron or a sphere's centre).
    volume : float, m^3
        Volume of the swept solid.
    principal_inertia : (3,) ndarray of float, kg m^2
        Principal moments of inertia of one body about its centre of mass, along the body axes
        (NaN when unknown, for another code's run that records no mass).
    """

    name: str
    vertices: np.ndarray
    edges: np.ndarray
    faces: np.ndarray
    sweep_radius: float
    volume: float
    principal_inertia: np.ndarray

    def __post_init__(self):
        vertices = as_array(self.vertices, f"shape {self.name!r} vertices", shape=(None, 3))
        n_v = len(vertices)
        edges = np.asarray(self.edges, dtype=np.int64).reshape(-1, 2)
        faces = np.asarray(self.faces, dtype=np.int64)
        if faces.size == 0:
            faces = faces.reshape(0, 3)
        if faces.ndim != 2:
            raise ValueError(
                f"shape {self.name!r} faces has shape {faces.shape}; expected (Fc, Vmax) padded with -1"
            )
        for label, idx in (("edges", edges), ("faces", faces[faces >= 0])):
            if idx.size and (idx.min() < 0 or idx.max() >= n_v):
                raise ValueError(
                    f"shape {self.name!r} {label} index vertices outside 0..{n_v - 1}"
                )
        # NaN where another code's run gives no mass to derive it from
        inertia = as_array(self.principal_inertia, f"shape {self.name!r} principal_inertia",
                           shape=(3,), finite=False)
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "edges", edges)
        object.__setattr__(self, "faces", faces)
        object.__setattr__(self, "sweep_radius",
                           as_nonnegative(self.sweep_radius, f"shape {self.name!r} sweep_radius"))
        object.__setattr__(self, "volume", as_positive(self.volume, f"shape {self.name!r} volume"))
        object.__setattr__(self, "principal_inertia", inertia)


def box_shape(length: float, height: float, width: float, density: float = 1700.0,
              name: str = "brick") -> ShapeRecord:
    """A sharp rectangular box (no sweep) as a :class:`ShapeRecord`: body x = length, y = height,
    z = width, the convention of the engine's bricks. For synthetic data and other codes' bricks.

    Examples
    --------
    >>> s = box_shape(0.031, 0.008, 0.015)
    >>> len(s.vertices), round(s.volume * 1e6, 4)
    (8, 3.72)
    """
    half = np.array([length, height, width], dtype=np.float64) / 2.0
    signs = BOX_CORNER_SIGNS
    vertices = signs * half
    edges = [(i, j) for i in range(8) for j in range(i + 1, 8)
             if np.count_nonzero(signs[i] != signs[j]) == 1]
    faces = []
    for axis in range(3):
        for s in (-1, 1):
            idx = [i for i in range(8) if signs[i, axis] == s]
            # order the four vertices around the face
            others = [a for a in range(3) if a != axis]
            ang = [np.arctan2(signs[i, others[1]], signs[i, others[0]]) for i in idx]
            faces.append([idx[k] for k in np.argsort(ang)])
    volume = float(np.prod(2 * half))
    mass = density * volume
    a, b, c = 2 * half
    inertia = mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    return ShapeRecord(name, vertices, np.array(edges), np.array(faces), 0.0, volume, inertia)
