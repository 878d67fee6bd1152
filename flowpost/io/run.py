"""What every run looks like to the analyses, whichever file it came from.

:class:`Run` holds the logic shared by all readers (frames, corners, volumes, the axis remapping);
a reader subclass fills in the metadata and implements ``_read_element(name, j)`` for one frame.
"""

from __future__ import annotations

import pathlib
import tomllib
from typing import NamedTuple

import numpy as np

from flowpost.core.quaternion import from_matrix, rotate, to_matrix
from flowpost.io.schema import PARTICLE_GROUP, TRAJECTORY_ELEMENTS, RunFileError
from flowpost.io.summary import summary_text
from flowpost.io.wording import ParameterError, Spelling

__all__ = ["Frame", "Run", "parse_axes"]

_AXIS = {"x": 0, "y": 1, "z": 2}


class Frame(NamedTuple):
    """One output frame. Arrays are (N, 3) except ``orientation`` (N, 4); ``None`` where the run
    has no such element. ``present`` is ``None`` when every particle is in the frame, else an (N,)
    bool mask (particles absent from this frame have NaN values; a particle whose position is
    not finite is absent)."""

    time: float
    position: np.ndarray
    orientation: np.ndarray | None
    velocity: np.ndarray | None
    angular_velocity: np.ndarray | None
    present: np.ndarray | None = None


def parse_axes(axes) -> np.ndarray | None:
    """The (3, 3) matrix taking input coordinates to flowpost's frame (X flow, Y up, Z lateral).

    Parameters
    ----------
    axes : str or sequence of 3 str, or None
        Which input axis is the flow direction, which points *up* (against gravity) and which is
        lateral, each optionally signed: ``"x,z,y"`` for a code with gravity along -z;
        ``"x,-z,y"`` when gravity is along +z. ``None`` or ``"x,y,z"``: no change.

    Examples
    --------
    >>> parse_axes("x,z,y") @ [1.0, 2.0, 3.0]
    array([1., 3., 2.])
    """
    if axes is None:
        return None
    parts = [p.strip().lower() for p in (axes.split(",") if isinstance(axes, str) else axes)]
    ok = len(parts) == 3 and all(p.lstrip("+-") in _AXIS for p in parts)
    if ok:
        used = sorted(_AXIS[p.lstrip("+-")] for p in parts)
        ok = used == [0, 1, 2]
    if not ok:
        raise ParameterError(f"`axes` is {axes!r}; expected three distinct signed input axes for "
                             "flow, up and lateral, e.g. 'x,z,y' or 'x,-z,y'", ["axes"])
    m = np.zeros((3, 3))
    for row, p in enumerate(parts):
        m[row, _AXIS[p.lstrip("+-")]] = -1.0 if p.startswith("-") else 1.0
    return None if np.array_equal(m, np.eye(3)) else m


def _outer_box(vertices: np.ndarray, sweep_radius: float, faces=None) -> np.ndarray:
    """Body-frame points that capture the extent of a core swept by ``sweep_radius`` (a
    spheropolyhedron, the Minkowski sum of the core and a sphere of that radius).

    - The 8 corners of a centred, axis-aligned box core: the outer box corners, each vertex moved
      by the radius away from the centre along every body axis (the corners of the brick's
      faces' box, paper A2).
    - Any other core that records its faces: points on the rounded surface. First one point per
      vertex, in the vertices' order (so that the faces' vertex indices still name a polygon of
      each face, inflated): the vertex moved by the radius along the mean of the outward normals
      of the core's hull facets that meet it (a direction of its normal cone; a vertex inside the
      hull stays where it is). Then each hull vertex moved by the radius along the outward normal
      of each facet that meets it, on the swept solid's flat faces: their hull alone is the swept
      solid's hull less its rounded edges and corners (a cube core of side a: a^3 + 6 a^2 r +
      6 a r^2 + 4/3 r^3 of the exact a^3 + 6 a^2 r + 3 pi a r^2 + 4/3 pi r^3). A point v + r u,
      u in the normal cone at v, is at distance exactly r from the core: the core lies behind
      the plane through v normal to u. Normals within 10 degrees of one already taken at a
      vertex (the facets of a finely meshed rock) give no further point: the hull then falls
      short of a flat face's plane by at most r (1 - cos 10 deg) = 0.015 r. A flat core (all its
      vertices in one plane): its vertices, then each moved by the radius along both normals of
      its plane.
    - Otherwise (no sweep, no faces recorded, a core of one point or on one line): the vertices
      unchanged.
    """
    v = np.asarray(vertices, dtype=np.float64)
    r = float(sweep_radius)
    if r <= 0 or len(v) < 2:
        return v
    if v.shape == (8, 3):
        half = np.abs(v).max(axis=0)
        signs = np.sign(v)
        if (np.all(half > 0) and np.allclose(np.abs(v), half, rtol=1e-9, atol=0.0)
                and len({tuple(row) for row in signs.astype(int)}) == 8):
            return v + r * signs
    if faces is None or not np.any(np.asarray(faces) >= 0):
        return v
    from scipy.spatial import ConvexHull, QhullError

    sing, axes = np.linalg.svd(v - v.mean(axis=0), full_matrices=False)[1:]
    if not sing[1] > 1e-9 * sing[0]:
        return v                                  # a point or a segment: no face normals
    if len(v) < 4 or not sing[2] > 1e-9 * sing[0]:
        return np.concatenate([v, v + r * axes[2], v - r * axes[2]])
    try:
        hull = ConvexHull(v)
    except QhullError:
        return v
    normals = hull.equations[:, :3]
    cos_merge = np.cos(np.radians(10.0))
    first, points = v.copy(), []
    for i in np.sort(hull.vertices):
        kept = []
        for n in normals[np.flatnonzero((hull.simplices == i).any(axis=1))]:
            if all(n @ m < cos_merge for m in kept):
                kept.append(n)
        kept = np.array(kept)
        mean = kept.sum(axis=0)
        first[i] = v[i] + r * mean / np.linalg.norm(mean)
        points.append(v[i] + r * kept)
    return np.concatenate([first, *points])


class Run:
    """A simulation's output, read on demand: the interface every analysis uses.

    Make one with :func:`flowpost.open_run`. A ``Run`` is a context manager and closes its file
    when garbage-collected.

    Attributes
    ----------
    path : pathlib.Path
    n_frames, n_particles : int
    time : (F,) ndarray of float, s
    step : (F,) ndarray of int
    species : (N,) ndarray of int
    mass : (N,) ndarray of float, kg
    shapes : list of ShapeRecord
    parameters : dict
        ``{"contact": {class: {"kn", "en2", "kt", "mu"}}}`` (empty when unknown).
    scene : dict
        Scene attributes and the substrate arrays (``substrate_vertices`` m, ``substrate_triangles``).
    scenario : str
        The scenario TOML text the run was made from ("" if none).
    schema_version : str
    h5md_version : tuple of int
    creator : (str, str)
        Name and version of the program that wrote the file.
    format : str
        ``"flowpost"``, ``"h5md"`` or ``"lammps-dump"``.
    time_source : str
        Where the times come from when they were not recorded as times (e.g. ``"timestep x 1e-05
        s (timestep 1e-05 in log.liggghts)"``); ``""`` when no time is known (``time`` is NaN:
        only a run opened with ``require_time=False``).
    units_note : str
        Which units of the file were converted to SI (``""`` when it was in SI).
    spelling : Spelling or None
        How :meth:`summary` names the readers' parameters it tells to pass
        (:mod:`flowpost.io.wording`): ``None``, as Python does (``dt (s)``); the command line sets
        its flags (``--dt S``) on the runs it opens.
    """

    format = "flowpost"
    # set by subclasses
    path: pathlib.Path
    n_frames: int
    n_particles: int
    time: np.ndarray
    step: np.ndarray
    species: np.ndarray
    shapes: list
    parameters: dict
    scene: dict
    scenario: str = ""
    schema_version: str = ""
    h5md_version: tuple = ()
    creator: tuple = ("", "")
    time_source: str = "recorded"
    units_note: str = ""
    spelling: Spelling | None = None
    _axes: np.ndarray | None = None
    open_options: dict = {}

    # -- what a subclass provides -------------------------------------------------------------

    def _read_element(self, name: str, j: int) -> np.ndarray | None:
        """(N, k) float64 values of element ``name`` at frame ``j`` in the input's own axes, or
        ``None`` when the run has no such element."""
        raise NotImplementedError

    def has(self, name: str) -> bool:
        """Whether the run has the time-dependent element ``name`` (e.g. ``"orientation"``)."""
        raise NotImplementedError

    def _present(self, j: int) -> np.ndarray | None:
        return None

    def _configure(self, axes=None, **options) -> None:
        """Set the axis remapping (see :func:`parse_axes`) and record the options the run was
        opened with, for :meth:`reopen`; a reader calls it first in its ``__init__``."""
        self._axes = parse_axes(axes)
        self.open_options = {k: v for k, v in dict(axes=axes, **options).items()
                             if v is not None}

    def close(self):
        pass

    # -- frames -------------------------------------------------------------------------------

    def _index(self, i: int) -> int:
        if isinstance(i, bool) or not isinstance(i, int | np.integer):
            raise ValueError(f"frame index is {i!r}; expected an integer")
        j = int(i) + (self.n_frames if i < 0 else 0)
        if not 0 <= j < self.n_frames:
            raise IndexError(f"frame {i} is out of range; {self.path} has {self.n_frames} frames")
        return j

    def _read(self, name: str, j: int) -> np.ndarray | None:
        value = self._read_element(name, j)
        m = self._axes
        if value is None or m is None:
            return value
        if name == "orientation":
            # Body frame unchanged, lab frame turned: R' = M R. When M is a reflection (a
            # left-handed input frame), M R is improper; R' = M R S with S = diag(-1, 1, 1) is a
            # rotation that places the same corners, for shapes symmetric about their body y-z
            # plane (bricks, spheres).
            r = m @ to_matrix(value)
            if np.linalg.det(m) < 0:
                r = r * np.array([-1.0, 1.0, 1.0])
            return from_matrix(r)
        if name == "angular_velocity":
            return np.linalg.det(m) * value @ m.T   # a pseudo-vector
        return value @ m.T

    def frame(self, i: int) -> Frame:
        """Frame ``i`` (negative counts from the end)."""
        j = self._index(i)
        values = [self._read(k, j) for k in TRAJECTORY_ELEMENTS]
        present = self._present(j)
        if present is None:
            # a code that writes absent particles as NaN rows (an H5MD file whose particle
            # count changes): a particle without a finite position is not in the frame
            finite = np.all(np.isfinite(values[0]), axis=1)
            present = None if finite.all() else finite
        return Frame(float(self.time[j]), *values, present)

    def trajectory(self, name: str = "position", frames: slice | None = None) -> np.ndarray:
        """(F', N, k) values of one element over a slice of frames (default all)."""
        if name not in TRAJECTORY_ELEMENTS:
            raise ValueError(f"name is {name!r}; expected one of {list(TRAJECTORY_ELEMENTS)}")
        if not self.has(name):
            raise RunFileError(self.path, f"{PARTICLE_GROUP}/{name}", "missing in this run")
        frames = slice(None) if frames is None else frames
        idx = range(*frames.indices(self.n_frames))
        tail = TRAJECTORY_ELEMENTS[name][0]
        out = np.empty((len(idx), self.n_particles, *tail))
        for k, j in enumerate(idx):
            out[k] = self._read(name, j)
        return out

    def corners(self, i: int, outer: bool = True) -> np.ndarray:
        """(N, V, 3) corners of each particle in the lab frame at frame ``i``, m.

        Each species' body-frame points are rotated by the particle's orientation and moved to
        its centre. For a spheropolyhedron brick (a box core swept by a sphere of radius r) the
        points are, by default, the eight corners of its *outer* box, core half extents + r along
        each body axis: "the eight corners of each of the bricks" (paper, A2), the box that the
        brick's faces lie on (its rounded edges lie inside it, at most r (sqrt(3) - 1) from the
        corner). ``outer=False`` gives the core box's vertices instead (r inside the faces). A
        sharp polyhedron (r = 0) gives its vertices either way. Another swept core that records
        its faces (a Rockable rounded polyhedron) gives points of its rounded surface: each vertex
        moved by r along the mean of its faces' normals (in vertex order, so that face indices
        still name the inflated faces), then along each face's normal; one without faces, its
        vertices. A sphere (a shape of one
        vertex swept by its radius) gives the six points of its surface on the axes, centre +-
        radius along X, Y and Z, so that envelopes wrap the spheres rather than their centres.
        Species with fewer points than the largest repeat their first point (which changes no
        hull). Spheres need no orientation.

        Parameters
        ----------
        i : int
            Frame index (negative counts from the end).
        outer : bool
            Outer box corners of swept boxes (True, default) or their core vertices (False).

        Returns
        -------
        (N, V, 3) ndarray of float, m
        """
        fr = self.frame(i)
        verts, spheres = self._padded_vertices(outer=bool(outer))
        body = verts[self.species]                       # (N, V, 3)
        if fr.orientation is None or np.all(spheres):
            if not np.all(spheres[self.species]):
                raise RunFileError(self.path, f"{PARTICLE_GROUP}/orientation",
                                   "missing: corners of non-spherical particles need "
                                   "orientations (use the centres instead)")
            return fr.position[:, None, :] + body
        return fr.position[:, None, :] + rotate(fr.orientation[:, None, :], body)

    def _padded_vertices(self, outer: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(K, Vmax, 3) body-frame points per species, and which species are spheres (computed
        once per run and ``outer``; read-only)."""
        shapes = tuple(self.shapes)
        cache = self.__dict__.setdefault("_corner_points", {})
        hit = cache.get(bool(outer))
        if hit is not None and len(hit[0]) == len(shapes) and all(
                a is b for a, b in zip(hit[0], shapes, strict=True)):
            return hit[1], hit[2]
        spheres = np.array([len(s.vertices) == 1 and s.sweep_radius > 0 for s in shapes],
                           dtype=bool)
        points = [np.vstack([np.eye(3), -np.eye(3)]) * s.sweep_radius + s.vertices[0] if sph
                  else _outer_box(s.vertices, s.sweep_radius, s.faces) if outer else s.vertices
                  for s, sph in zip(shapes, spheres, strict=True)]
        vmax = max((len(p) for p in points), default=1)
        out = np.empty((len(shapes), vmax, 3))
        for k, p in enumerate(points):
            out[k, : len(p)] = p
            out[k, len(p):] = p[0]
        out.setflags(write=False)
        spheres.setflags(write=False)
        cache[bool(outer)] = (shapes, out, spheres)
        return out, spheres

    @property
    def particles_per_frame(self) -> np.ndarray:
        """(F,) number of particles present in each frame (0 for an empty frame, e.g. the frame
        LIGGGHTS writes before its first insertion)."""
        return np.full(self.n_frames, self.n_particles, dtype=np.int64)

    @property
    def empty_frames(self) -> np.ndarray:
        """Indices of the frames with no particle; analyses skip them (NaN rows)."""
        return np.flatnonzero(self.particles_per_frame == 0)

    @property
    def has_corners(self) -> bool:
        """Whether :meth:`corners` can place the particles' vertices: the run has orientations,
        or every particle is a sphere."""
        spheres = self._padded_vertices()[1]
        return self.has("orientation") or bool(np.all(spheres[self.species]))

    @property
    def weights(self) -> np.ndarray:
        """(N,) masses for mass-weighted averages, kg; the volumes (uniform density) when the run
        records no usable mass (another code's run)."""
        m = np.asarray(self.mass, dtype=np.float64)
        return m if np.all(np.isfinite(m)) and np.all(m > 0) else self.particle_volume

    # -- static data --------------------------------------------------------------------------

    @property
    def particle_volume(self) -> np.ndarray:
        """(N,) volume of each particle, m^3."""
        return np.array([s.volume for s in self.shapes])[self.species]

    @property
    def inertia(self) -> np.ndarray:
        """(N, 3) principal moments of inertia of each particle, kg m^2."""
        return np.array([s.principal_inertia for s in self.shapes])[self.species]

    @property
    def energy_names(self) -> list[str]:
        return []

    @property
    def energy(self):
        """xarray.Dataset over ``time`` of the cumulative energies, J (empty when none)."""
        import xarray as xr

        return xr.Dataset(coords={"time": ("time", self.time, {"units": "s"})})

    @property
    def segment_edges(self):
        """(S + 1,) edges of the dissipation segments along X, m; ``None`` when none."""
        return None

    @property
    def dissipation_by_segment(self):
        """xarray.DataArray (time, x, mechanism) of cumulative dissipation per X segment, J;
        ``None`` when the run has none."""
        return None

    @property
    def scenario_dict(self) -> dict:
        """The scenario parsed as TOML (``{}`` when the run has none)."""
        return tomllib.loads(self.scenario) if self.scenario.strip() else {}

    @property
    def file_size(self) -> int:
        """Size of the file on disk, bytes."""
        return self.path.stat().st_size

    def summary(self, spelling: Spelling | None = None) -> str:
        """The run in words, one ``key  text`` row per line (what ``flowpost info`` prints); the
        parameters it tells to pass in the words of ``spelling``, default :attr:`spelling`."""
        return summary_text(self, spelling)

    def reopen(self) -> Run:
        """A new, independent ``Run`` of the same file read the same way, by the reader that made
        this one (for worker processes: ``open_run(run.path, **run.open_options)`` is the same)."""
        return type(self)(self.path, **self.open_options)

    # -- life cycle ---------------------------------------------------------------------------

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:   # not contextlib: at interpreter exit, module globals may already be None
            self.close()
        except Exception:
            pass

    def __repr__(self):
        span = (f"{self.time[0]:.3g}..{self.time[-1]:.3g}" if self.n_frames else "none")
        return (f"<flowpost.Run {self.path.name} ({self.format}): {self.n_frames} frames, "
                f"{self.n_particles} particles, t = {span} s>")
