"""Seeded synthetic run files (docs/conventions.md, rule 9): a schema-valid run of bricks with
exact energies (:func:`make_run_file`), another code's H5MD run of spheres, some of which leave
mid-run (:func:`make_sphere_run`), and the substrate they lie on, the paper's slope and plane
with, optionally, a sinusoidal relief (:func:`make_rough_slope`).
"""

from __future__ import annotations

import math

import numpy as np

from flowpost.core.checks import as_int, as_nonnegative, as_positive
from flowpost.core.quaternion import from_axis_angle, multiply, rotate
from flowpost.data_bricks import BRICK_SIZE, DENSITY, random_quaternions
from flowpost.io.schema import DISSIPATION_COLUMNS, ENERGY_NAMES, GRAVITY, box_shape

__all__ = ["make_run_file", "make_sphere_run", "make_rough_slope"]


def _scene(slope_angle_deg: float = 45.0) -> dict:
    """The paper's substrate for plots: a 45 degree slope (X < 0) joined to a plane (X >= 0)."""
    t = math.tan(math.radians(slope_angle_deg))
    x0, x1, z0, z1 = -1.5, 1.5, -0.5, 0.5
    v = np.array([[x0, -x0 * t, z0], [0, 0, z0], [0, 0, z1], [x0, -x0 * t, z1],
                  [x1, 0, z0], [x1, 0, z1]])
    tri = np.array([[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]])
    return {"slope_angle_deg": slope_angle_deg, "transition_x": 0.0,
            "substrate_vertices": v, "substrate_triangles": tri}


def make_rough_slope(amplitude: float, wavelength: float, slope_angle_deg: float = 45.0,
                     s_range=(-1.5, 0.0), z_range=(-0.5, 0.5), per_wave: int = 12,
                     clearance: float = 0.001) -> tuple[np.ndarray, np.ndarray]:
    """A triangulated sinusoidal relief across a slope (the macro-roughness of case B, Sect. 6,
    Fig. 11a), as the engine's mesh walls are: a profile extruded across Z.

    At distance s along the slope (downslope positive, 0 at the transition line X = 0) the relief
    lies ``h(s) = clearance + amplitude (1 - cos(2 pi s / wavelength)) / 2`` above the slope
    plane, along its upward normal: troughs ``clearance`` above it, peaks ``amplitude`` higher.
    The vertices are at the multiples of ``wavelength / per_wave`` in ``s_range``, so that, for
    an even ``per_wave``, every trough and peak is one.

    Parameters
    ----------
    amplitude : float, m
        Peak to trough.
    wavelength : float, m
    slope_angle_deg : float, degree
    s_range : (float, float), m
        Extent along the slope (default 1.5 m upslope of the transition line to it).
    z_range : (float, float), m
        Extent across.
    per_wave : int
        Segments per wavelength.
    clearance : float, m
        Height of the troughs above the slope plane.

    Returns
    -------
    vertices : (V, 3) ndarray of float, m
    triangles : (T, 3) ndarray of int

    Examples
    --------
    >>> v, tri = make_rough_slope(0.016, 0.062, s_range=(-0.62, 0.0))
    >>> v.shape, tri.shape        # 10 waves of 12 segments, two vertices and triangles each
    ((242, 3), (240, 3))
    """
    amplitude = as_positive(amplitude, "amplitude")
    wavelength = as_positive(wavelength, "wavelength")
    clearance = as_nonnegative(clearance, "clearance")
    per_wave = as_int(per_wave, "per_wave", minimum=2)
    lo, hi = (float(v) for v in s_range)
    if not hi > lo:
        raise ValueError(f"s_range is {s_range!r}; expected (low, high) with low < high, m")
    # samples at multiples of wavelength / per_wave from the transition line: for an even
    # per_wave every trough and every peak is a vertex
    d = wavelength / per_wave
    k = np.arange(math.ceil(lo / d - 1e-9), math.floor(hi / d + 1e-9) + 1)
    if len(k) < 2:
        raise ValueError(f"s_range is {s_range!r}; expected at least one segment of "
                         f"{d:.4g} m (wavelength / per_wave)")
    s = k * d
    n = len(s) - 1
    h = clearance + 0.5 * amplitude * (1.0 - np.cos(2.0 * np.pi * s / wavelength))
    th = math.radians(as_positive(slope_angle_deg, "slope_angle_deg"))
    # downslope direction (cos, -sin), upward normal (sin, cos)
    x = s * math.cos(th) + h * math.sin(th)
    y = -s * math.sin(th) + h * math.cos(th)
    z0, z1 = (float(v) for v in z_range)
    vertices = np.empty((2 * len(s), 3))
    vertices[0::2] = np.column_stack([x, y, np.full(len(s), z0)])
    vertices[1::2] = np.column_stack([x, y, np.full(len(s), z1)])
    k = 2 * np.arange(n)[:, None]
    triangles = np.concatenate([k + [0, 2, 1], k + [1, 2, 3]]).astype(np.int64)
    return vertices, triangles


def make_run_file(path, n_frames: int = 20, n_particles: int = 200, seed: int = 0,
                  dt: float = 0.01, overwrite: bool = False, energy: bool = True,
                  nominal_volume: float | None = None, relief=None, name: str = "synthetic"):
    """Write a schema-valid synthetic run file through :class:`flowpost.io.RunWriter`.

    Bricks start in a 0.2 x 0.1 x 0.2 m block centred on (-0.3, 0.4, 0) and move along +X with
    speeds that decay linearly to zero at the last frame (``v = v0 (1 - t / T)``,
    ``x = x0 + v0 (t - t^2 / (2 T))``), each turning at a constant angular velocity. The energies are
    exact for this motion (potential constant, kinetic from the velocities) and the lost kinetic
    energy is booked as dissipation (60/20/15/5 % BS friction/BB friction/BS normal/BB normal), so
    the energy balance closes exactly.

    Parameters
    ----------
    path : path-like
    n_frames, n_particles : int
    seed : int
    dt : float, s, between frames.
    overwrite : bool
    energy : bool
        Write ``/observables/energy`` and the segment dissipation (False: a file without energies).
    nominal_volume : float, m^3, optional
        Record this nominal release volume in ``/parameters/scene`` (as the engine does).
    relief : (float, float), optional
        ``(amplitude, wavelength)`` in m: add a sinusoidal relief (:func:`make_rough_slope`) on
        the slope to the scene's substrate mesh, as the engine adds a scenario's mesh wall
        (case B). The bricks' motion is the same.
    name : str
        The scenario's ``name`` (what comparison figures label the run with).

    Returns
    -------
    pathlib.Path

    Examples
    --------
    >>> import tempfile, os
    >>> p = make_run_file(os.path.join(tempfile.mkdtemp(), "r.h5"), n_frames=2, n_particles=5)
    >>> p.suffix
    '.h5'
    """
    import json
    import pathlib

    from flowpost.io.writer import RunWriter

    n_frames = as_int(n_frames, "n_frames", minimum=1)
    n_particles = as_int(n_particles, "n_particles", minimum=1)
    dt = as_positive(dt, "dt")
    as_nonnegative(seed, "seed")
    rng = np.random.default_rng(seed)
    shape = box_shape(*BRICK_SIZE, density=DENSITY)
    mass = np.full(n_particles, DENSITY * shape.volume)
    inertia = shape.principal_inertia
    p0 = np.array([-0.3, 0.4, 0.0]) + (rng.random((n_particles, 3)) - 0.5) * [0.2, 0.1, 0.2]
    v0 = 1.0 + rng.random(n_particles)                   # m/s along X
    q0 = random_quaternions(rng, n_particles)
    axis = rng.standard_normal((n_particles, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    spin = 2.0 + 3.0 * rng.random(n_particles)           # rad/s
    t_end = max(dt * (n_frames - 1), dt)

    edges = np.round(np.arange(-1.0, 1.0 + 1e-9, 0.1), 10)
    shares = {"bs_tangential": 0.60, "bb_tangential": 0.20, "bs_normal": 0.15, "bb_normal": 0.05}
    # a JSON string is a TOML basic string
    scenario = ("# synthetic run written by flowpost.data.make_run_file\n"
                f"name = {json.dumps(str(name))}\n"
                f"seed = {seed}\nn_particles = {n_particles}\nn_frames = {n_frames}\n")
    parameters = {
        "contact": {"brick_brick": {"kn": 1e5, "en2": 0.13, "kt": 0.27e5, "mu": 0.86},
                    "brick_substrate": {"kn": 1e5, "en2": 0.53, "kt": 0.42e5, "mu": 0.46}},
        "scene": _scene(),
    }
    if relief is not None:
        if np.ndim(relief) != 1 or len(relief) != 2:
            raise ValueError(f"relief is {relief!r}; expected (amplitude, wavelength) in m")
        rv, rt = make_rough_slope(*relief)
        scene = parameters["scene"]
        scene["substrate_triangles"] = np.concatenate(
            [scene["substrate_triangles"], rt + len(scene["substrate_vertices"])])
        scene["substrate_vertices"] = np.concatenate([scene["substrate_vertices"], rv])
    if nominal_volume is not None:
        parameters["scene"]["nominal_volume"] = as_positive(nominal_volume, "nominal_volume")
        parameters["scene"]["nominal_volume_source"] = "given to make_run_file"
    path = pathlib.Path(path)
    writer = RunWriter(path, [shape], np.zeros(n_particles, np.int64), mass, parameters,
                       scenario, segment_edges=edges if energy else None,
                       energy_names=ENERGY_NAMES if energy else (), overwrite=overwrite)
    with writer:
        ek0 = None
        seg_cum = np.zeros((len(edges) - 1, 4))
        e_prev = x_prev = None
        share = np.array([shares[c] for c in DISSIPATION_COLUMNS])
        for i in range(n_frames):
            t = i * dt
            frac = 1.0 - t / t_end          # speeds and spins decay linearly to zero
            travelled = t - t * t / (2 * t_end)
            pos = p0.copy()
            pos[:, 0] += v0 * travelled
            vel = np.zeros((n_particles, 3))
            vel[:, 0] = v0 * frac
            omega = axis * (spin * frac)[:, None]
            q = multiply(from_axis_angle(axis, spin * travelled), q0)
            ek, e_part = _kinetic(mass, vel, omega, q, inertia)
            if ek0 is None:
                ek0 = sum(ek.values())
                e_prev, x_prev = e_part, pos[:, 0]
            lost = ek0 - sum(ek.values())
            energies = {"potential": float(np.sum(mass * GRAVITY * pos[:, 1])), "elastic": 0.0,
                        **ek}
            for col in DISSIPATION_COLUMNS:
                energies["dissipated_" + col] = lost * shares[col]
            # each particle's loss since the previous frame goes to the segment under its midpoint
            mid = 0.5 * (x_prev + pos[:, 0])
            where = np.clip(np.searchsorted(edges, mid, side="right") - 1, 0, len(edges) - 2)
            seg_cum = seg_cum + np.bincount(where, e_prev - e_part,
                                            minlength=len(edges) - 1)[:, None] * share
            e_prev, x_prev = e_part, pos[:, 0]
            writer.append_frame(i, t, pos, q, vel, omega,
                                energy=energies if energy else None,
                                dissipation_by_segment=seg_cum if energy else None)
    return path


def make_sphere_run(path, n_frames: int = 16, n_particles: int = 400, radius: float = 0.005,
                    n_removed: int = 40, seed: int = 0, dt: float = 0.05,
                    slope_angle_deg: float = 45.0, overwrite: bool = False):
    """Write another code's sphere run as an H5MD file (the layout of LAMMPS ``dump h5md``, with
    masses and angular velocities), in which some particles leave the domain mid-run.

    Spheres of one radius start in a block on a slope (X < 0, surface y = -x tan(theta)) and slide
    down it onto the horizontal plane (X >= 0): each keeps its height ``h`` above the substrate,
    ``y = max(-x tan(theta), 0) + h``, and moves along +X at a speed that decays linearly to
    zero at the last frame (``x = x0 + v0 (t - t^2 / (2 T))``), rolling about -Z
    (``omega_z = -v_x / radius``). ``n_removed`` of them, chosen at random, leave the domain at
    the middle frame: from then on their rows are NaN, as a code writes absent particles. The file
    records no particle size and no scene: open it with ``open_run(path, radius=radius)``
    (``--radius``).

    Parameters
    ----------
    path : path-like
    n_frames, n_particles : int
    radius : float, m
        Radius of every sphere.
    n_removed : int
        Particles that leave at frame ``n_frames // 2`` (0 <= n_removed < n_particles).
    seed : int
    dt : float, s, between frames.
    slope_angle_deg : float, degree
    overwrite : bool

    Returns
    -------
    pathlib.Path

    Examples
    --------
    >>> import tempfile, os
    >>> from flowpost.io import open_run
    >>> p = make_sphere_run(os.path.join(tempfile.mkdtemp(), "s.h5"), n_frames=4,
    ...                     n_particles=10, n_removed=3)
    >>> with open_run(p, radius=0.005) as run:
    ...     run.frame(0).present is None, int(run.frame(-1).present.sum())
    (True, 7)
    """
    import pathlib

    import h5py

    n_frames = as_int(n_frames, "n_frames", minimum=1)
    n_particles = as_int(n_particles, "n_particles", minimum=1)
    radius = as_positive(radius, "radius")
    n_removed = as_int(n_removed, "n_removed", minimum=0)
    if n_removed >= n_particles:
        raise ValueError(f"n_removed is {n_removed}; expected fewer than n_particles "
                         f"({n_particles})")
    dt = as_positive(dt, "dt")
    as_nonnegative(seed, "seed")
    path = pathlib.Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; pass overwrite=True to replace it")
    rng = np.random.default_rng(seed)
    tan = math.tan(math.radians(slope_angle_deg))
    x0 = -0.35 + 0.2 * rng.random(n_particles)
    z = (rng.random(n_particles) - 0.5) * 0.2
    h = radius + 0.06 * rng.random(n_particles)
    v0 = 1.0 + rng.random(n_particles)                   # m/s along X
    removed = rng.choice(n_particles, n_removed, replace=False)
    t_end = max(dt * (n_frames - 1), dt)
    time = np.arange(n_frames) * dt
    pos = np.empty((n_frames, n_particles, 3))
    vel = np.zeros((n_frames, n_particles, 3))
    for i, t in enumerate(time):
        x = x0 + v0 * (t - t * t / (2 * t_end))
        vx = v0 * (1.0 - t / t_end)
        on_slope = x < 0.0
        pos[i] = np.column_stack([x, np.where(on_slope, -x * tan, 0.0) + h, z])
        vel[i, :, 0] = vx
        vel[i, :, 1] = np.where(on_slope, -vx * tan, 0.0)
    omega = np.zeros_like(vel)
    omega[..., 2] = -vel[..., 0] / radius
    gone = slice(n_frames // 2, None)
    for a in (pos, vel, omega):
        a[gone, removed] = np.nan
    mass = np.full(n_particles, DENSITY * 4.0 / 3.0 * math.pi * radius**3)
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as f:
        f.create_group("h5md").attrs["version"] = [1, 1]
        f["h5md"].create_group("creator").attrs["name"] = "flowpost.data.make_sphere_run"
        g = f.create_group("particles/all")
        g.create_group("box").attrs["dimension"] = 3
        for name, value, unit in (("position", pos, "m"), ("velocity", vel, "m s-1"),
                                  ("angular_velocity", omega, "rad s-1")):
            e = g.create_group(name)
            e["value"] = value
            e["value"].attrs["unit"] = unit
            e["step"] = np.arange(n_frames)
            e["time"] = time
        g["mass"] = mass
    return path


def _kinetic(mass, vel, omega, q, inertia):
    """Kinetic energy per lab axis and in rotation (J), and each particle's total (N,) J."""
    from flowpost.core.quaternion import conjugate

    body_omega = rotate(conjugate(q), omega)
    trans = 0.5 * mass[:, None] * vel**2
    rot = 0.5 * np.sum(body_omega**2 * inertia, axis=1)
    totals = {"kinetic_x": float(trans[:, 0].sum()), "kinetic_y": float(trans[:, 1].sum()),
              "kinetic_z": float(trans[:, 2].sum()), "kinetic_rotation": float(rot.sum())}
    return totals, trans.sum(axis=1) + rot
