"""The per-frame part of :func:`flowpost.analyse`: what is computed on one frame alone.

On frame ``i``: isolated-particle eviction (A1), the alpha envelope of the kept particles' corners
and its volume (A2, Fig. 7), the kept particles' volume, the kinetic energies, the mean angular
speeds and the vertical velocity gradient on the slope (:mod:`flowpost.slope_flow`) and, on the
frames that ask for them, the symmetry-plane maps of speed, angular speed and per-particle solid fraction
(A3-A4, Fig. 8) and the envelope's surface. :class:`FrameTask` holds the settings and is the
picklable frame function that :func:`flowpost.analysis._frames.map_frames` maps over the frames; each call
returns a :class:`FrameResult` of small arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["FrameTask", "FrameResult", "analyse_frame", "FIELD_NAMES", "FIELD_NEIGHBOURS"]

FIELD_NAMES = ("speed", "angular_speed", "particle_solid_fraction")
"""The symmetry-plane maps, in the order they are interpolated together."""
FIELD_NEIGHBOURS = 50
"""Neighbours of a particle in its solid fraction (A3) on the maps."""


@dataclass
class FrameResult:
    """What one frame gives the analysis.

    Attributes
    ----------
    i : int
        Frame index.
    kept_bits : (ceil(N / 8),) ndarray of uint8
        ``numpy.packbits`` of the particles kept by the eviction (False for absent ones): an
        eighth of a bool array, since the analysis holds one per frame (:attr:`kept` unpacks it).
    n_particles : int
        Particles of the run (N).
    n_kept : int
        Particles kept.
    n_present : int
        Particles present in the frame.
    volume : float, m^3
        Alpha-envelope volume (NaN for an empty frame).
    n_components : int
        Connected regions of the envelope.
    particle_volume : float, m^3
        Volume of the kept particles.
    empty : bool
        The frame holds no particle.
    energy : dict of str to float, J, optional
        Kinetic and potential energies of the present particles (when the run has velocities).
    surface : ((P, 3) ndarray, (M, 3) ndarray), optional
        The envelope's boundary vertices (m) and triangles, when asked for.
    fields : dict of str to (Y, X) ndarray, optional
        The symmetry-plane maps (:data:`FIELD_NAMES`), when asked for.
    slope : flowpost.slope_flow.SlopeFlow, optional
        The kept particles' mean angular speeds and vertical velocity gradient on the slope
        (when the run has velocities).
    x_range : (float, float), m
        Smallest and largest x of the kept centres (NaN without any): the x-density's segments
        (:func:`flowpost.fronts.density.default_x_range` over every frame).
    crossings : (float, float), m
        ``window_crossings`` of the kept centres (:func:`flowpost.fronts.front.window_crossings`:
        the unsmoothed tail and front; NaN where no segment holds the threshold).
    """

    i: int
    kept_bits: np.ndarray
    n_particles: int
    n_kept: int
    n_present: int
    volume: float
    n_components: int
    particle_volume: float
    empty: bool = False
    energy: dict | None = None
    surface: tuple | None = None
    fields: dict | None = None
    slope: object | None = None
    x_range: tuple = (np.nan, np.nan)
    crossings: tuple = (np.nan, np.nan)

    @property
    def kept(self) -> np.ndarray:
        """(N,) bool: the particles kept by the eviction."""
        return np.unpackbits(self.kept_bits, count=self.n_particles).astype(bool)


@dataclass(frozen=True)
class FrameTask:
    """The per-frame settings of an analysis; ``task(i)`` analyses frame ``i``.

    Attributes
    ----------
    path : str
        The run file (absolute); opened in the process that runs the task.
    options : dict
        Options of :func:`flowpost.open_run` (other codes' runs: ``dt``, ``axes``, ...).
    alpha : float, m
        Alpha radius of the envelope.
    evict_radius : float, m
        Isolation distance of the eviction.
    bin_width : float, m
        Segment of the x-density and of the tail and front's sliding segment.
    threshold : float
        Particles per segment of the tail and front.
    grid : ((X,) ndarray, (Y,) ndarray), optional
        The maps' grid on the plane z = 0, m.
    field_frames : frozenset of int
        Frames that get the maps.
    surface_frames : frozenset of int
        Frames that return the envelope's surface.
    """

    path: str
    options: dict = field(default_factory=dict)
    alpha: float = 0.05
    evict_radius: float = 0.03
    bin_width: float = 0.01
    threshold: float = 5.0
    grid: tuple | None = None
    field_frames: frozenset = frozenset()
    surface_frames: frozenset = frozenset()

    def __call__(self, i: int) -> FrameResult:
        from flowpost.analysis._frames import OPEN_RUNS

        run = OPEN_RUNS.get(self.path, self.options)
        return analyse_frame(run, i, self.alpha, self.evict_radius,
                             grid=self.grid if i in self.field_frames else None,
                             surface=i in self.surface_frames, bin_width=self.bin_width,
                             threshold=self.threshold)


def analyse_frame(run, i: int, alpha: float, evict_radius: float, grid=None,
                  surface: bool = False, bin_width: float = 0.01,
                  threshold: float = 5.0) -> FrameResult:
    """Everything computed on frame ``i`` of an open ``run`` alone.

    Examples
    --------
    >>> import tempfile, os
    >>> from flowpost.data import make_run_file
    >>> from flowpost.io import open_run
    >>> p = make_run_file(os.path.join(tempfile.mkdtemp(), "r.h5"), n_frames=2, n_particles=40)
    >>> with open_run(p) as run:
    ...     r = analyse_frame(run, 0, alpha=0.05, evict_radius=0.03)
    >>> r.n_present, r.volume > 0
    (40, True)
    """
    from flowpost.energy import frame_energies
    from flowpost.fronts.eviction import evict_isolated
    from flowpost.fronts.front import window_crossings
    from flowpost.geometry.alpha import alpha_shape
    from flowpost.slope_flow import slope_flow

    fr = run.frame(i)
    n = run.n_particles
    # particles absent from this frame (another code's dump whose atom count changes) are
    # neither kept nor evicted: they are not there
    present = np.ones(n, bool) if fr.present is None else fr.present
    kept = np.zeros(n, bool)
    if not present.any():
        # an empty frame (LIGGGHTS writes one before its first insertion): a NaN row
        return FrameResult(i=i, kept_bits=np.packbits(kept), n_particles=n, n_kept=0,
                           n_present=0, volume=np.nan, n_components=0, particle_volume=np.nan,
                           empty=True)
    kept[present] = evict_isolated(fr.position[present], evict_radius)
    points = run.corners(i) if run.has_corners else fr.position[:, None, :]
    envelope = alpha_shape(points[kept].reshape(-1, 3), alpha)
    x = fr.position[kept, 0]
    out = FrameResult(i=i, kept_bits=np.packbits(kept), n_particles=n, n_kept=int(kept.sum()),
                      n_present=int(present.sum()), volume=envelope.volume,
                      n_components=envelope.n_components,
                      particle_volume=float(run.particle_volume[kept].sum()))
    if len(x):
        out.x_range = (float(x.min()), float(x.max()))
        lo, hi = window_crossings([x], width=bin_width, threshold=threshold)
        out.crossings = (float(lo[0]), float(hi[0]))
    if surface:
        faces = envelope.boundary_faces
        used, inverse = np.unique(faces, return_inverse=True)
        out.surface = (envelope.points[used], inverse.reshape(faces.shape))
    del envelope           # its triangulation is the frame's largest memory: gone before the maps
    if fr.velocity is not None:
        spin = [None if a is None else a[present] for a in (fr.angular_velocity, fr.orientation)]
        out.energy = frame_energies(run.mass[present], run.inertia[present],
                                    fr.position[present], fr.velocity[present], *spin)
        scene = run.scene
        omega = None if fr.angular_velocity is None else fr.angular_velocity[kept]
        out.slope = slope_flow(fr.position[kept], fr.velocity[kept], omega,
                               float(scene.get("slope_angle_deg", np.nan)),
                               float(scene.get("transition_x", 0.0)))
    if grid is not None:
        out.fields = plane_fields(run, fr, kept, points, alpha, grid)
    return out


def plane_fields(run, fr, kept, points, alpha, grid) -> dict:
    """Speed, angular speed and solid fraction of the kept particles, interpolated on the
    symmetry plane z = 0 at the grid points (NaN outside the particles' envelope)."""
    from flowpost.geometry.alpha import alpha_shape
    from flowpost.geometry.fraction import solid_fraction
    from flowpost.geometry.interpolation import interpolate, interpolation_nodes

    gx, gy = grid
    xx, yy = np.meshgrid(gx, gy)
    query = np.column_stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)])
    centres = fr.position[kept]
    nan = np.full(xx.shape, np.nan)
    if len(centres) < 5:
        return dict.fromkeys(FIELD_NAMES, nan)
    values = {}
    if fr.velocity is not None:
        values["speed"] = np.linalg.norm(fr.velocity[kept], axis=1)
    if fr.angular_velocity is not None:
        values["angular_speed"] = np.linalg.norm(fr.angular_velocity[kept], axis=1)
    n_neighbours = min(FIELD_NEIGHBOURS, len(centres) - 1)
    # the solid fraction (a triangulation per particle) only where the maps read it: at the
    # corners of the tetrahedra that hold the grid points, a few bricks either side of the plane
    shape = alpha_shape(centres, alpha)
    nodes = interpolation_nodes(centres, query, alpha, shape=shape)
    fraction = np.full(len(centres), np.nan)
    if len(nodes):
        fraction[nodes] = solid_fraction(points[kept], centres, run.particle_volume[kept],
                                         n_neighbors=n_neighbours, alpha=alpha, particles=nodes)
    values["particle_solid_fraction"] = fraction
    # one interpolation for the three fields, on the shape already built
    stacked = np.column_stack([values.get(name, np.full(len(centres), np.nan))
                               for name in FIELD_NAMES])
    maps = np.asarray(interpolate(centres, stacked, query, alpha, shape=shape), dtype=np.float64)
    return {name: maps[:, k].reshape(xx.shape) for k, name in enumerate(FIELD_NAMES)}
