"""The release's packing (paper Sect. 3.1): bricks dropped by gravity into a box, settled.

The paper's bricks "were first dropped randomly by gravity into a box". Here:

1. :func:`drop_column` places ``count`` bricks with uniformly random orientations above the floor
   of a box (random sequential deposition: each brick, at a random ``(x, z)``, is lowered onto
   the bounding boxes of the bricks already placed, so the column starts loose but without
   overlaps);
2. :func:`settle` lets them fall and come to rest under gravity inside the closed box (floor and
   four side walls, Table 1 parameters) with the engine's :class:`flowpost.engine.dem.system.System`;
   :func:`prepare` runs steps 1-2 once per (count, box, shape, contact, seed) and keeps the
   result in a cache directory, so that later calls reuse it;
3. :func:`settle_state` brings the packing to rest at Table 1's brick-brick contact in its closed
   box (the box's walls have a contact class of their own, ``box``: :data:`BOX_CONTACT`), and
   :func:`prepare_state` saves it with its contact history in a state file
   (:mod:`flowpost.engine.dem.saved_state`).

Where the box then goes is :mod:`flowpost.engine.setup.release_box`; the scenario that releases
it, :mod:`flowpost.engine.setup.preparation`.
"""

from __future__ import annotations

import hashlib
import json
import math
import pathlib
from dataclasses import dataclass

import numpy as np

from flowpost.core import quaternion as quat
from flowpost.core.checks import as_int, as_positive
from flowpost.engine.dem.shapes import Shape, brick
from flowpost.engine.dem.system import TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE, ContactParameters, System
from flowpost.engine.dem.walls import Plane, Rectangle

__all__ = ["REFERENCE_BOX", "REFERENCE_COUNT", "SETTLE_MU", "BOX_CONTACT", "BOX_WALLS", "Packing",
           "scaled_box", "drop_column", "settle", "default_cache_dir", "prepare", "box_walls",
           "settle_state", "prepare_state"]

#: The paper's box, m: 0.4 (X, along the flow) x 0.2 (Z, lateral) x 0.6 (Y, height).
REFERENCE_BOX = (0.4, 0.2, 0.6)
#: Bricks of the reference experiment (Sect. 3.3).
REFERENCE_COUNT = 6300
#: Gap left between bounding boxes when the column is built, m.
_GAP = 0.0005
#: Friction while settling (see :func:`prepare`).
SETTLE_MU = 0.05
#: Random (x, z) tried per brick in the column; the lowest resting place wins.
_TRIES = 32
#: The release box's walls (``[contact.box]``): Table 1's brick-substrate stiffnesses and
#: restitution with a smooth wall's friction. The paper does not describe its box; 0.2 is a
#: smooth (varnished or acrylic) wall, low enough that the walls hold back neither the
#: settling nor the release, which removes only the floor.
BOX_CONTACT = ContactParameters(kn=TABLE1_BRICK_SUBSTRATE.kn, en2=TABLE1_BRICK_SUBSTRATE.en2,
                                kt=TABLE1_BRICK_SUBSTRATE.kt, mu=0.2)
#: Names of the box's walls in a state file: floor, then the sides at -X, +X, -Z, +Z.
BOX_WALLS = ("box_floor", "box_back", "box_front", "box_left", "box_right")


@dataclass(frozen=True)
class Packing:
    """A settled packing in a box whose floor centre is the origin.

    Attributes
    ----------
    position : (N, 3) ndarray of float, m
    orientation : (N, 4) ndarray of float
        Unit quaternions (w, x, y, z), body -> lab.
    box : (3,) tuple of float, m
        Inner size along X, Z and Y (length, width, height).
    seed : int
    settle_time : float, s
        Simulated time the settling took.
    kinetic_energy : float, J
        Kinetic energy when the settling stopped.
    """

    position: np.ndarray
    orientation: np.ndarray
    box: tuple
    seed: int
    settle_time: float
    kinetic_energy: float

    @property
    def count(self) -> int:
        return len(self.position)

    def fill_height(self, shape: Shape) -> float:
        """Height of the highest brick point above the floor, m."""
        R = quat.to_matrix(self.orientation)
        ext = np.abs(R[:, 1, :]) @ shape.half_extents + shape.sweep_radius
        return float(np.max(self.position[:, 1] + ext))

    def bulk_solid_fraction(self, shape: Shape) -> float:
        """Brick volume over the box volume below :meth:`fill_height`."""
        lx, lz, _ = self.box
        return float(self.count * shape.volume / (lx * lz * self.fill_height(shape)))


def scaled_box(count: int, box=REFERENCE_BOX, reference_count: int = REFERENCE_COUNT) -> tuple:
    """The box scaled so that ``count`` bricks fill it as 6,300 fill the paper's box.

    Examples
    --------
    >>> [round(x, 4) for x in scaled_box(6300)]
    [0.4, 0.2, 0.6]
    >>> [round(x, 4) for x in scaled_box(600)]
    [0.1827, 0.0913, 0.274]
    """
    count = as_int(count, "count", minimum=1)
    s = (count / reference_count) ** (1.0 / 3.0)
    return tuple(float(s * x) for x in box)


def _outer_half(shape: Shape) -> np.ndarray:
    return shape.half_extents + shape.sweep_radius


def drop_column(shape: Shape, count: int, box, seed: int = 0, max_tilt_deg: float = 15.0):
    """Random, non-overlapping bricks stacked above the floor of a box.

    Each brick lies roughly flat, as a dropped brick lands: a uniformly random turn about the
    vertical, then a tilt about a random horizontal axis by up to ``max_tilt_deg`` (fully random
    orientations make a column about five times taller than the settled packing). At each of
    32 random ``(x, z)`` inside the box it is lowered until its axis-aligned bounding box rests
    on the floor or on the bounding box of a brick placed before (plus a 0.5 mm gap), and the
    lowest of these resting places is kept (plain ballistic deposition at one random place
    builds a column many times too tall).
    Bounding boxes contain the bricks, so no two bricks overlap.

    Parameters
    ----------
    shape : Shape
    count : int
    box : (3,) sequence of float, m
        Inner length (X), width (Z) and height (Y) of the box; the column may be taller than the
        box (it shrinks when it settles).
    seed : int
    max_tilt_deg : float, degrees

    Returns
    -------
    position : (N, 3) ndarray of float, m
        Floor centre at the origin.
    orientation : (N, 4) ndarray of float

    Examples
    --------
    >>> pos, q = drop_column(brick(), 50, (0.1, 0.05, 0.3), seed=1)
    >>> pos.shape, bool(pos[:, 1].min() > 0)
    ((50, 3), True)
    """
    count = as_int(count, "count", minimum=1)
    lx, lz = as_positive(box[0], "box[0]"), as_positive(box[1], "box[1]")
    half = _outer_half(shape)
    rng = np.random.default_rng(seed)
    yaw = quat.from_axis_angle(np.tile([0.0, 1.0, 0.0], (count, 1)),
                               rng.uniform(0, 2 * np.pi, count))
    phi = rng.uniform(0, 2 * np.pi, count)
    axis = np.stack([np.cos(phi), np.zeros(count), np.sin(phi)], axis=1)
    tilt = quat.from_axis_angle(axis, np.radians(max_tilt_deg) * rng.random(count))
    q = quat.normalise(quat.multiply(tilt, yaw))
    ext = np.abs(quat.to_matrix(q)) @ half
    if np.any(2 * ext[:, 0] >= lx) or np.any(2 * ext[:, 2] >= lz):
        raise ValueError(f"box is {lx} x {lz} m; too narrow for a randomly oriented brick of "
                         f"outer size {np.round(2 * half, 4).tolist()} m")
    pos = np.zeros((count, 3))
    for i in range(count):
        x = rng.uniform(-lx / 2 + ext[i, 0], lx / 2 - ext[i, 0], size=_TRIES)
        z = rng.uniform(-lz / 2 + ext[i, 2], lz / 2 - ext[i, 2], size=_TRIES)
        below = ((np.abs(pos[None, :i, 0] - x[:, None]) < ext[None, :i, 0] + ext[i, 0] + _GAP)
                 & (np.abs(pos[None, :i, 2] - z[:, None]) < ext[None, :i, 2] + ext[i, 2] + _GAP))
        tops = np.where(below, (pos[:i, 1] + ext[:i, 1])[None, :], 0.0)
        base = tops.max(axis=1) if i else np.zeros(_TRIES)
        k = int(np.argmin(base))
        pos[i] = (x[k], base[k] + _GAP + ext[i, 1], z[k])
    return pos, q


def _box_walls(box, floor_y=0.0, names=("box_floor", "box_back", "box_front", "box_left",
                                        "box_right")):
    lx, lz, _ = box
    return [Plane([0.0, floor_y, 0.0], [0.0, 1.0, 0.0], name=names[0]),
            Plane([-lx / 2, 0.0, 0.0], [1.0, 0.0, 0.0], name=names[1]),
            Plane([lx / 2, 0.0, 0.0], [-1.0, 0.0, 0.0], name=names[2]),
            Plane([0.0, 0.0, -lz / 2], [0.0, 0.0, 1.0], name=names[3]),
            Plane([0.0, 0.0, lz / 2], [0.0, 0.0, -1.0], name=names[4])]


def settle(shape: Shape, position, orientation, box, brick_brick=TABLE1_BRICK_BRICK,
           brick_substrate=TABLE1_BRICK_SUBSTRATE, dt=4e-5, t_max=2.0, t_min=0.3,
           rest_speed=0.02, check_every=0.01, progress=False):
    """Let bricks fall and come to rest in a closed box.

    Stops when the r.m.s. brick speed (from the translational kinetic energy) is below
    ``rest_speed`` after ``t_min``, or at ``t_max``.

    Parameters
    ----------
    shape : Shape
    position : (N, 3) array_like of float, m
        Floor centre at the origin (as :func:`drop_column` returns).
    orientation : (N, 4) array_like of float
    box : (3,) sequence of float, m
    brick_brick, brick_substrate : ContactParameters
        Walls of the box touch the bricks with ``brick_substrate``.
    dt, t_max, t_min, check_every : float, s
    rest_speed : float, m/s
    progress : bool
        Show a tqdm bar of simulated time.

    Returns
    -------
    position : (N, 3) ndarray, m
    orientation : (N, 4) ndarray
    time : float, s
        Simulated time.
    kinetic_energy : float, J
    """
    n = len(position)
    system = System([shape], np.zeros(n, dtype=np.int64), position, orientation,
                    np.zeros((n, 3)), np.zeros((n, 3)), _box_walls(box), brick_brick,
                    brick_substrate, dt)
    per = max(1, int(round(check_every / dt)))
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=t_max, unit="s", desc=f"settling {n} bricks",
                   bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s [{elapsed}{postfix}]")
    mass = n * shape.mass
    try:
        while system.time < t_max - 0.5 * dt:
            res = system.advance(per)
            if res.unstable:
                raise RuntimeError(f"settling became unstable at t = {system.time:.4g} s; "
                                   f"try a smaller dt than {dt}")
            e = system.energy()
            ek = e["kinetic_x"] + e["kinetic_y"] + e["kinetic_z"]
            if bar is not None:
                bar.update(per * dt)
                bar.set_postfix_str(f"v_rms {math.sqrt(2 * ek / mass):.3g} m/s")
            if system.time >= t_min and math.sqrt(2 * ek / mass) < rest_speed:
                break
    finally:
        if bar is not None:
            bar.close()
    e = system.energy()
    ek = e["kinetic_x"] + e["kinetic_y"] + e["kinetic_z"] + e["kinetic_rotation"]
    return system.pos.copy(), quat.normalise(system.quat), float(system.time), float(ek)


def default_cache_dir() -> pathlib.Path:
    """``$XDG_CACHE_HOME/flowpost/packings`` (``~/.cache/flowpost/packings`` by default)."""
    import os

    root = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return pathlib.Path(root) / "flowpost" / "packings"


def _key(shape, count, box, seed, brick_brick, brick_substrate, dt):
    spec = {"outer": np.round(shape.outer_dimensions, 9).tolist(),
            "r": round(shape.sweep_radius, 9), "rho": shape.density, "count": count,
            "box": [round(float(x), 9) for x in box], "seed": seed, "dt": dt,
            "bb": brick_brick.as_dict(), "bs": brick_substrate.as_dict(), "version": 1}
    return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]


def prepare(count: int, box=None, shape: Shape | None = None, seed: int = 0,
            brick_brick=TABLE1_BRICK_BRICK, brick_substrate=TABLE1_BRICK_SUBSTRATE,
            settle_mu: float | None = SETTLE_MU, dt: float = 4e-5, cache_dir=None,
            progress: bool = False) -> Packing:
    """Drop and settle ``count`` bricks in a box, once per seed (cached).

    Parameters
    ----------
    count : int
    box : (3,) sequence of float, m, optional
        Length (X), width (Z), height (Y); default :func:`scaled_box` of ``count``.
    shape : Shape, optional
        Default :func:`flowpost.engine.dem.shapes.brick` (31 x 15 x 8 mm).
    seed : int
    brick_brick, brick_substrate : ContactParameters
    settle_mu : float or None
        Friction of both contact classes while settling (None: theirs). Bricks that settle
        with the avalanche's friction (0.86 between bricks) stay loose (bulk solid fraction
        0.38 for 600 bricks, seed 0); the paper's packing has 1,000 / 1,700 = 0.59, so the
        preparation lowers the friction, the common way to make a denser DEM packing.
    dt : float, s
        Time step of the settling (preparation only: 40 steps per contact period of a brick
        on the floor).
    cache_dir : path, optional
        Where packings are kept (default :func:`default_cache_dir`); ``False`` disables the cache.
    progress : bool

    Returns
    -------
    Packing
    """
    count = as_int(count, "count", minimum=1)
    seed = as_int(seed, "seed", minimum=0)
    shape = brick() if shape is None else shape
    box = scaled_box(count) if box is None else tuple(float(x) for x in box)
    if len(box) != 3 or min(box) <= 0:
        raise ValueError(f"box is {box!r}; expected three positive sizes (X, Z, Y) in m")
    if settle_mu is not None:
        brick_brick = ContactParameters(brick_brick.kn, brick_brick.en2, brick_brick.kt,
                                        float(settle_mu))
        brick_substrate = ContactParameters(brick_substrate.kn, brick_substrate.en2,
                                            brick_substrate.kt, float(settle_mu))
    path = None
    if cache_dir is not False:
        cache = pathlib.Path(cache_dir) if cache_dir is not None else default_cache_dir()
        path = cache / f"packing-{count}-seed{seed}-"\
            f"{_key(shape, count, box, seed, brick_brick, brick_substrate, dt)}.npz"
        if path.exists():
            with np.load(path) as d:
                return Packing(d["position"], d["orientation"], tuple(d["box"].tolist()), seed,
                               float(d["settle_time"]), float(d["kinetic_energy"]))
    pos, q = drop_column(shape, count, box, seed=seed)
    pos, q, t, ek = settle(shape, pos, q, box, brick_brick, brick_substrate, dt=dt,
                           progress=progress)
    packing = Packing(pos, q, box, seed, t, ek)
    if path is not None:
        # Cached by key: a packing with other parameters never shadows this one.
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, position=pos, orientation=q, box=np.asarray(box), settle_time=t,
                 kinetic_energy=ek)
        tmp.replace(path)
    return packing


def box_walls(box, contact: str = "box"):
    """The closed box of a packing as rectangles: floor centre at the origin, floor normal +Y,
    length along X, width along Z, walls ``box[2]`` high (names :data:`BOX_WALLS`)."""
    lx, lz, ly = (float(x) for x in box)
    mid = ly / 2
    kw = {"contact": contact}
    return [Rectangle([0, 0, 0], [0, 1, 0], [1, 0, 0], lx / 2, lz / 2, name=BOX_WALLS[0], **kw),
            Rectangle([-lx / 2, mid, 0], [1, 0, 0], [0, 1, 0], mid, lz / 2, name=BOX_WALLS[1],
                      **kw),
            Rectangle([lx / 2, mid, 0], [-1, 0, 0], [0, 1, 0], mid, lz / 2, name=BOX_WALLS[2],
                      **kw),
            Rectangle([0, mid, -lz / 2], [0, 0, 1], [1, 0, 0], lx / 2, mid, name=BOX_WALLS[3],
                      **kw),
            Rectangle([0, mid, lz / 2], [0, 0, -1], [1, 0, 0], lx / 2, mid, name=BOX_WALLS[4],
                      **kw)]


def settle_state(packing: Packing, shape: Shape | None = None, brick_brick=TABLE1_BRICK_BRICK,
                 box_contact=BOX_CONTACT, dt=4e-5, t_min=0.1, t_max=1.0, rest_speed=1e-3,
                 check_every=0.01, progress=False) -> System:
    """The second settling stage: a packing brought to rest at the avalanche's friction.

    The bricks of ``packing`` (settled at :data:`SETTLE_MU`) start at rest in their closed box
    (:func:`box_walls`, contact class ``box``) with Table 1's brick-brick contact, as a tapped
    laboratory packing is left to stand, and the system runs until the r.m.s. brick speed is
    below ``rest_speed`` after ``t_min`` (or to ``t_max``). The returned system carries the
    settled contact history; :func:`flowpost.engine.dem.saved_state.save_state` writes it.

    Parameters
    ----------
    packing : Packing
    shape : Shape, optional
    brick_brick, box_contact : ContactParameters
    dt, t_min, t_max, check_every : float, s
    rest_speed : float, m/s
    progress : bool

    Returns
    -------
    System
    """
    shape = brick() if shape is None else shape
    n = packing.count
    system = System([shape], np.zeros(n, dtype=np.int64), packing.position, packing.orientation,
                    np.zeros((n, 3)), np.zeros((n, 3)), box_walls(packing.box), brick_brick,
                    TABLE1_BRICK_SUBSTRATE, dt, wall_contacts={"box": box_contact})
    _run_to_rest(system, n * shape.mass, t_min, t_max, rest_speed, check_every, progress,
                 f"resting {n} bricks")
    return system


def _run_to_rest(system, mass, t_min, t_max, rest_speed, check_every, progress, label):
    per = max(1, int(round(check_every / system.dt)))
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=t_max, unit="s", desc=label,
                   bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s [{elapsed}{postfix}]")
    try:
        while system.time < t_max - 0.5 * system.dt:
            res = system.advance(per)
            if res.unstable:
                raise RuntimeError(f"settling became unstable at t = {system.time:.4g} s; "
                                   f"try a smaller dt than {system.dt}")
            e = system.energy()
            v_rms = math.sqrt(2 * (e["kinetic_x"] + e["kinetic_y"] + e["kinetic_z"]) / mass)
            if bar is not None:
                bar.update(per * system.dt)
                bar.set_postfix_str(f"v_rms {v_rms:.3g} m/s")
            if system.time >= t_min and v_rms < rest_speed:
                break
    finally:
        if bar is not None:
            bar.close()


def prepare_state(count: int, path, box=None, shape: Shape | None = None, seed: int = 0,
                  cache_dir=None, progress: bool = False, command: str = "") -> pathlib.Path:
    """Make a settled packing's state file: :func:`prepare` (random drop, settling at
    :data:`SETTLE_MU`; cached), then :func:`settle_state` (at rest with Table 1's brick-brick
    contact and the box's), written by :func:`flowpost.engine.dem.saved_state.save_state` with its facts in
    ``meta`` (count, seed, box, bulk solid fraction, both settling times, command).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    from flowpost.engine.dem.saved_state import save_state

    shape = brick() if shape is None else shape
    box = scaled_box(count) if box is None else tuple(float(x) for x in box)
    packing = prepare(count, box, shape, seed=seed, cache_dir=cache_dir, progress=progress)
    system = settle_state(packing, shape, progress=progress)
    rested = Packing(system.pos.copy(), quat.normalise(system.quat), box, seed,
                     packing.settle_time + system.time, 0.0)
    meta = {"count": int(count), "seed": int(seed), "box": [float(x) for x in box],
            "settle_mu": SETTLE_MU, "settle_time_low_friction": packing.settle_time,
            "settle_time_at_rest": float(system.time),
            "bulk_solid_fraction": rested.bulk_solid_fraction(shape),
            "fill_height": rested.fill_height(shape),
            "mean_speed": float(np.linalg.norm(system.vel, axis=1).mean()),
            "command": command}
    return save_state(system, path, meta=meta)
