"""The preparation stage of the reference experiment (paper Sect. 3.1 and 3.3).

The paper's bricks "were first dropped randomly by gravity into a box. This box was then moved
to its correct position on the inclined plane, and its lower face removed at t = 0". This module
does the same in three steps:

1. :func:`drop_column` places ``count`` bricks with uniformly random orientations above the floor
   of a box (random sequential deposition: each brick, at a random ``(x, z)``, is lowered onto
   the bounding boxes of the bricks already placed, so the column starts loose but without
   overlaps);
2. :func:`settle` lets them fall and come to rest under gravity inside the closed box (floor and
   four side walls, Table 1 parameters) with the engine's :class:`flowpost.engine.system.System`;
3. :func:`settle_state` brings the packing to rest at Table 1's brick-brick contact in its closed
   box (the box's walls have a contact class of their own, ``box``: :data:`BOX_CONTACT`), and
   :func:`prepare_state` saves it with its contact history in a state file
   (:mod:`flowpost.engine.state`);
4. :func:`state_release_scenario` writes a complete scenario that places the state and its box
   on the scene (``[bricks.state]``) and removes the release's walls at ``t = 0``.
   (:func:`release_scenario` does the same from positions alone, without the history.)

:func:`prepare` runs steps 1-2 once per (count, box, shape, contact, seed) and keeps the result
in a cache directory, so that later calls reuse it.

Placement (the paper says only "this box was then moved to its correct position on the inclined
plane" and "positioned at a height of 1 m above the inclined plane"; docs/scenarios.md, "The
release"). The packing settles in the box with its floor horizontal; the box is then placed,
with the packing as one rigid body, in one of three ways (``placement``, :func:`box_placement`),
each at the same launch height for every slope angle (the paper's Sect. 5):

- ``"lying"`` (the default): the box lies on the inclined plane, turned by minus the slope
  angle about Z, its floor parallel to the slope and ``clearance`` (5 mm) from it along the
  normal (from the crests of an undulating slope), its floor's centre ``base_height`` (1 m)
  above the horizontal plane, so at ``x = transition_x + (clearance - base_height cos(theta)) /
  sin(theta)``. The experiment the paper models released its material "from a wooden
  container on the tilting panel" (Manzella and Labiouse 2009), and this start gives the
  paper's dissipation shares at full size (docs/validation.md). It is released by removing all
  walls at t = 0 (``release="all"``) or the floor and the downslope face (``"gate"``).
- ``"upright"``: the box keeps the orientation it was filled in, walls vertical, long side
  (0.4 m) along X, and stands on the inclined plane: its floor's centre ``base_height`` (1 m)
  above the horizontal plane, its floor's upslope edge ``clearance`` (5 cm) vertically above
  the slope, so at ``x = transition_x + length / 2 - (base_height - clearance) / tan(theta)``;
  only its floor is removed (``release="floor"``, the text's "its lower face removed at t = 0").
- ``"above-slope"``: upright, the floor's centre ``drop_height`` (1 m) vertically above the
  slope and ``base_height`` (1.6 m) above the horizontal plane, so at
  ``x = transition_x - (base_height - drop_height) / tan(theta)``: a 1 m free fall onto the slope.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import pathlib
import textwrap
from dataclasses import dataclass

import numpy as np

from flowpost import quaternion as quat
from flowpost.checks import as_int, as_nonnegative, as_positive

from .shapes import Shape, brick
from .system import TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE, ContactParameters, System
from .toml_text import dump_toml
from .walls import Plane, Rectangle

__all__ = ["Packing", "drop_column", "settle", "prepare", "release_scenario", "scaled_box",
           "REFERENCE_BOX", "REFERENCE_COUNT", "default_cache_dir", "write_scenario",
           "lattice_release_scenario", "undulating_slope", "box_walls", "settle_state",
           "prepare_state", "state_release_scenario", "prepare_scenario", "BOX_CONTACT",
           "BOX_WALLS", "PLACEMENTS", "RELEASES", "DEFAULT_RELEASE", "Placement",
           "box_placement", "release_walls", "undulation_crest"]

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
        Default :func:`flowpost.engine.shapes.brick` (31 x 15 x 8 mm).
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
    settled contact history; :func:`flowpost.engine.state.save_state` writes it.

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
    contact and the box's), written by :func:`flowpost.engine.state.save_state` with its facts in
    ``meta`` (count, seed, box, bulk solid fraction, both settling times, command).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    from .state import save_state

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


#: Height of the floor centre above the horizontal plane, m, for each placement of the release
#: box (module docstring): lying on the slope, standing on it, or held 1 m above it. The first
#: is the default.
BASE_HEIGHT = {"lying": 1.0, "upright": 1.0, "above-slope": 1.6}
#: The placements, the default first.
PLACEMENTS = tuple(BASE_HEIGHT)
#: Default gap, m, between the box's floor and the slope: lying, along the slope's normal
#: (5 mm, the floor parallel to the slope); upright, vertically below the floor's upslope edge.
CLEARANCE = {"lying": 0.005, "upright": 0.05}
#: The releases: the walls removed at t = 0. ``all``: the box lifted off the mass; ``gate``: the
#: floor and the downslope face (+X in the box's frame), the box opened at its lower end;
#: ``floor``: only the floor, the paper's words ("its lower face removed at t = 0").
RELEASES = {"all": BOX_WALLS, "gate": ("box_floor", "box_front"), "floor": ("box_floor",)}
#: The release of each placement unless one is given. Lying, the floor holds nothing up (the
#: slope does), so all walls go, as in the full-size run that meets the paper's shares
#: (docs/validation.md); upright and above the slope, the floor, as the paper says.
DEFAULT_RELEASE = {"lying": "all", "upright": "floor", "above-slope": "floor"}


@dataclass(frozen=True)
class Placement:
    """Where the release box is put: the rigid motion ``x -> R x + origin`` from the box's own
    frame (floor centre at the origin, floor horizontal, long side along +X, the downslope
    face at +X) to the lab.

    Attributes
    ----------
    name : str
        One of :data:`PLACEMENTS`.
    rotate_deg : float, degrees
        The turn about +Z (0 upright and above the slope; minus the slope angle lying, so that
        the floor is parallel to the slope).
    origin : (3,) ndarray of float, m
        The floor centre in the lab.
    gap : float, m
        Lying: the floor's distance from the slope (its crests on an undulating one) along the
        normal; upright: the vertical gap under the floor's upslope edge; above the slope: the
        floor centre's height above the slope.
    standoff : float, m
        Lying: the height of the surface the floor clears (an undulating slope's crests) above
        the mean slope plane, along its normal; 0 on a plane.
    """

    name: str
    rotate_deg: float
    origin: np.ndarray
    gap: float
    standoff: float = 0.0

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) rotation matrix, box frame -> lab."""
        from .state import rotation_about

        return rotation_about((0.0, 0.0, 1.0), self.rotate_deg)

    def along_slope(self, slope_angle_deg: float, transition_x: float = 0.0) -> float:
        """Distance up the slope, m, from the break in slope to the floor centre's foot."""
        theta = math.radians(slope_angle_deg)
        x, y = self.origin[0] - transition_x, self.origin[1]
        return float(-x * math.cos(theta) + y * math.sin(theta))

    def describe(self, slope_angle_deg: float, release: str) -> str:
        """The placement and the release in words, for a scenario file's header."""
        x, y = self.origin[0], self.origin[1]
        if self.name == "lying":
            off = (f"{self.gap * 1e3:g} mm from it along the normal" if not self.standoff else
                   f"{self.gap * 1e3:g} mm from its crests along the normal "
                   f"({(self.gap + self.standoff) * 1e3:g} mm from the mean plane)")
            where = (f"the box is turned by {self.rotate_deg:g} degrees about Z to lie on the "
                     f"{slope_angle_deg:g} degree slope, its floor parallel to the slope and "
                     f"{off}, its floor's centre {y:g} m above the horizontal plane "
                     f"(X = {x:.5f} m)")
        elif self.name == "upright":
            where = (f"the box, upright, long side along X, stands on the {slope_angle_deg:g} "
                     f"degree slope: its floor's centre {y:g} m above the horizontal plane "
                     f"(X = {x:.5f} m), its floor's upslope edge {self.gap * 1e2:g} cm above "
                     "the slope")
        else:
            where = (f"the box, upright, long side along X, is held with its floor's centre "
                     f"{self.gap:g} m vertically above the {slope_angle_deg:g} degree slope and "
                     f"{y:g} m above the horizontal plane (X = {x:.5f} m)")
        gone = ("all five walls are removed at t = 0" if release == "all" else
                "the floor and the downslope face are removed at t = 0 (a gate)"
                if release == "gate" else "only the floor is removed at t = 0")
        return (f"Placement {self.name} (flowpost prepare --placement {self.name}): {where}. "
                f"Release {release} (--release {release}): {gone}.")


def box_placement(placement: str, box, slope_angle_deg: float = 45.0,
                  base_height: float | None = None, clearance: float | None = None,
                  drop_height: float = 1.0, transition_x: float = 0.0,
                  standoff: float = 0.0) -> Placement:
    """Place the release box on the scene, for any slope angle (module docstring).

    Parameters
    ----------
    placement : {"lying", "upright", "above-slope"}
    box : (3,) sequence of float, m
        Inner length (X), width (Z) and height (Y) of the box.
    slope_angle_deg : float, degrees
    base_height : float, m, optional
        Height of the floor centre above the horizontal plane (default :data:`BASE_HEIGHT`).
    clearance : float, m, optional
        Lying: the floor's distance from the slope along its normal; upright: the vertical gap
        under the floor's upslope edge (default :data:`CLEARANCE`). Not above the slope.
    drop_height : float, m
        Above the slope only: the floor centre's height above the slope below it.
    transition_x : float, m
        X of the break in slope (the slope is ``y = -(x - transition_x) tan(theta)``).
    standoff : float, m
        Lying only: how far the surface the floor must clear stands above the mean slope plane
        along its normal (an undulating slope's crests: :func:`undulation_crest`).

    Returns
    -------
    Placement

    Raises
    ------
    ValueError
        An unknown placement, or a box that would reach past the break in slope or cut it.

    Examples
    --------
    >>> p = box_placement("lying", (0.4, 0.6, 0.2), 45.0)
    >>> p.rotate_deg, [round(float(c), 5) for c in p.origin]
    (-45.0, [-0.99293, 1.0, 0.0])
    >>> [round(float(c), 4) for c in box_placement("upright", (0.4, 0.2, 0.6), 45.0).origin]
    [-0.75, 1.0, 0.0]
    """
    if placement not in PLACEMENTS:
        raise ValueError(f"placement is {placement!r}; expected one of {PLACEMENTS}")
    theta = math.radians(float(slope_angle_deg))
    if not 0.0 < theta < math.pi / 2:
        raise ValueError(f"slope_angle_deg is {slope_angle_deg}; expected in (0, 90)")
    lx = float(box[0])
    height = as_positive(BASE_HEIGHT[placement] if base_height is None else base_height,
                         "base_height")
    tan = math.tan(theta)
    if placement == "lying":
        gap = as_positive(CLEARANCE["lying"] if clearance is None else clearance, "clearance")
        standoff = as_nonnegative(standoff, "standoff")
        # the floor centre (x, h) at distance gap + standoff from y = -(x - xt) tan(theta)
        # along the unit normal (sin, cos): (x - xt) sin + h cos = gap + standoff. Written to
        # 10 um (the 5 mm gap to 0.2 %), as the scenario files give it.
        x0 = round(transition_x + (gap + standoff - height * math.cos(theta)) / math.sin(theta), 5)
        out = Placement("lying", -float(slope_angle_deg), np.array([x0, height, 0.0]), gap,
                        standoff)
        if out.along_slope(slope_angle_deg, transition_x) - lx / 2 <= 0.0:
            raise ValueError(f"the box ({lx} m long) lying on the {slope_angle_deg} degree "
                             f"slope at {height} m reaches past the break in slope; raise "
                             "base_height")
        return out
    if placement == "upright":
        gap = as_positive(CLEARANCE["upright"] if clearance is None else clearance, "clearance")
        if height <= gap:
            raise ValueError(f"base_height ({height} m) must exceed clearance ({gap} m): the "
                             "floor stands above the slope")
        x0 = transition_x + lx / 2 - (height - gap) / tan
        if x0 + lx / 2 > transition_x:
            raise ValueError(f"the box ({lx} m long) standing on the {slope_angle_deg} degree "
                             f"slope at {height} m reaches past the break in slope; raise "
                             "base_height")
    else:
        if clearance is not None:
            raise ValueError("clearance is for the lying and upright placements; above the "
                             "slope the floor's height is drop_height")
        gap = as_positive(drop_height, "drop_height")
        if height <= gap:
            raise ValueError(f"base_height ({height} m) must exceed drop_height ({gap} m): the "
                             "floor is above the slope")
        x0 = transition_x - (height - gap) / tan
    # The box's upslope end must stay clear of the slope.
    if height <= -(x0 - lx / 2 - transition_x) * tan:
        raise ValueError(f"the box ({lx} m long) cuts the {slope_angle_deg} degree slope; raise "
                         "drop_height or base_height")
    return Placement(placement, 0.0, np.array([x0, height, 0.0]), gap)


def release_walls(release: str, placement: str) -> tuple:
    """The box walls removed at t = 0 by ``release`` (:data:`RELEASES`; None: the placement's
    :data:`DEFAULT_RELEASE`), checked against the placement."""
    release = DEFAULT_RELEASE[placement] if release is None else release
    if release not in RELEASES:
        raise ValueError(f"release is {release!r}; expected one of {tuple(RELEASES)}")
    if placement == "lying" and release == "floor":
        raise ValueError("release 'floor' keeps the downslope face of a lying box, which then "
                         "holds the mass on the slope; expected 'all' or 'gate'")
    return release, RELEASES[release]


def release_scenario(packing: Packing, slope_angle_deg: float = 45.0, drop_height: float = 1.0,
                     base_height: float | None = None, transition_x: float = 0.0,
                     name="reference", placement: str = "lying", clearance: float | None = None,
                     release: str | None = None, standoff: float = 0.0,
                     shape: Shape | None = None, contact=None, dt=5e-6, t_max=3.0,
                     output_interval=0.01, stop_kinetic_energy=0.0, stop_after=0.0,
                     extent_x=(-1.5, 1.5), extent_z=None, box_height=None, digits=8,
                     box_contact=BOX_CONTACT) -> dict:
    """A scenario dict: the packing's box placed on the scene (:func:`box_placement`), some of
    its walls removed at t = 0 (``release``).

    Parameters
    ----------
    packing : Packing
    slope_angle_deg : float, degrees
    drop_height : float, m
        ``placement="above-slope"`` only: vertical distance from the floor centre to the slope
        below it (paper: 1 m).
    base_height : float, m, optional
        Height of the floor centre above the horizontal plane, the same for every slope
        (default :data:`BASE_HEIGHT` of the placement: 1 m on the slope, 1.6 m above it).
    transition_x : float, m
    name : str
    placement : {"lying", "upright", "above-slope"}
        Where the box is (module docstring): lying on the slope, standing on it, or held with
        its floor's centre ``drop_height`` above it.
    clearance : float, m, optional
        Lying: the floor's distance from the slope along its normal (5 mm); upright: the
        vertical gap under the floor's upslope edge (5 cm).
    release : {"all", "gate", "floor"}, optional
        The walls removed at t = 0 (:data:`RELEASES`; default :data:`DEFAULT_RELEASE`).
    standoff : float, m
        Lying: the height of the surface the floor clears above the mean slope plane.
    shape : Shape, optional
        The packing's brick shape (default the paper's brick).
    contact : dict, optional
        ``{"brick_brick": {...}, "brick_substrate": {...}}`` tables (default Table 1).
    dt, t_max, output_interval, stop_kinetic_energy, stop_after : float
        The scenario's ``[time]`` and ``[output]`` keys.
    extent_x, extent_z : (2,) sequence of float, m
        Substrate extent drawn in plots (``extent_z`` defaults to 3 box widths each side).
    box_height : float, m, optional
        Height of the side walls (default the packing's box height).
    digits : int
        Decimals kept for positions (m) and quaternions; 8 keeps rounding (10 nm) far below the
        contact overlaps (about 1 um under the bricks' weight).
    box_contact : ContactParameters
        The box walls' contact class ``box`` (:data:`BOX_CONTACT`).

    Returns
    -------
    dict
        Loadable with :func:`flowpost.engine.load_scenario`.

    Examples
    --------
    >>> from flowpost import engine
    >>> p = Packing(np.array([[0.0, 0.005, 0.0]]), np.array([[1.0, 0, 0, 0]]),
    ...             (0.1, 0.05, 0.2), 0, 0.0, 0.0)
    >>> sc = engine.load_scenario(release_scenario(p, 45.0, placement="upright"))
    >>> [round(float(x), 4) for x in sc.bricks.position[0]]  # floor centre at (-0.9, 1.0, 0)
    [-0.9, 1.005, 0.0]
    >>> sc = engine.load_scenario(release_scenario(p, 45.0, placement="above-slope"))
    >>> [round(float(x), 4) for x in sc.bricks.position[0]]  # floor centre at (-0.6, 1.6, 0)
    [-0.6, 1.605, 0.0]
    """
    lx, lz, ly = packing.box
    ly = float(box_height) if box_height is not None else ly
    where = box_placement(placement, (lx, lz, ly), slope_angle_deg, base_height, clearance,
                          drop_height, transition_x, standoff)
    _, removed = release_walls(release, placement)
    shape = brick() if shape is None else shape
    R = where.rotation
    pos = packing.position @ R.T + where.origin
    q = quat.normalise(quat.multiply(quat.from_matrix(R)[None, :], packing.orientation)) \
        if where.rotate_deg else quat.normalise(packing.orientation)
    bl = [{"position": [round(float(v), digits) for v in p],
           "orientation": [round(float(v), digits) for v in qq]} for p, qq in zip(pos, q,
                                                                                  strict=True)]

    def rect(nm, centre, normal, u, hu, hv):
        # a wall of the box in its own frame, placed with the bricks
        d = {"type": "rectangle", "name": nm,
             "centre": [float(c) for c in R @ np.asarray(centre, float) + where.origin],
             "normal": [float(c) for c in R @ np.asarray(normal, float)],
             "u": [float(c) for c in R @ np.asarray(u, float)],
             "half_u": float(hu), "half_v": float(hv), "contact": "box"}
        if nm in removed:
            d["remove_at"] = 0.0
        return d

    # The box's walls touch the bricks with their own class: with the slope's friction on them
    # (0.46, 0.6 in case 8 and case A) the packing jammed in its box (the 600-brick box of
    # case 8 never emptied).
    mid = ly / 2
    walls = [
        rect("box_floor", (0, 0, 0), (0, 1, 0), (1, 0, 0), lx / 2, lz / 2),
        rect("box_back", (-lx / 2, mid, 0), (1, 0, 0), (0, 1, 0), ly / 2, lz / 2),
        rect("box_front", (lx / 2, mid, 0), (-1, 0, 0), (0, 1, 0), ly / 2, lz / 2),
        rect("box_left", (0, mid, -lz / 2), (0, 0, 1), (1, 0, 0), lx / 2, ly / 2),
        rect("box_right", (0, mid, lz / 2), (0, 0, -1), (1, 0, 0), lx / 2, ly / 2),
    ]
    ez = extent_z if extent_z is not None else (-3 * lz, 3 * lz)
    o = shape.outer_dimensions
    data = {
        "name": name,
        "shapes": {"brick": {"length": float(o[0]), "width": float(o[2]), "height": float(o[1]),
                             "sweep_radius": float(shape.sweep_radius),
                             "density": float(shape.density)}},
        "contact": contact if contact is not None else {
            "brick_brick": {"kn": TABLE1_BRICK_BRICK.kn, "en2": TABLE1_BRICK_BRICK.en2,
                            "kt_kn": TABLE1_BRICK_BRICK.kt / TABLE1_BRICK_BRICK.kn,
                            "mu": TABLE1_BRICK_BRICK.mu},
            "brick_substrate": {"kn": TABLE1_BRICK_SUBSTRATE.kn,
                                "en2": TABLE1_BRICK_SUBSTRATE.en2,
                                "kt_kn": TABLE1_BRICK_SUBSTRATE.kt / TABLE1_BRICK_SUBSTRATE.kn,
                                "mu": TABLE1_BRICK_SUBSTRATE.mu}},
        "scene": {"slope_angle_deg": float(slope_angle_deg), "transition_x": float(transition_x),
                  "extent_x": [float(extent_x[0]), float(extent_x[1])],
                  "extent_z": [float(ez[0]), float(ez[1])]},
        "walls": walls,
        "time": {"dt": float(dt), "t_max": float(t_max),
                 "stop_kinetic_energy": float(stop_kinetic_energy),
                 "stop_after": float(stop_after)},
        "output": {"interval": float(output_interval), "segment_width": 0.1,
                   "segment_range": [float(extent_x[0]), float(extent_x[1])]},
        "bricks": {"list": bl},
    }
    data["contact"] = dict(data["contact"])
    data["contact"].setdefault("box", {"kn": box_contact.kn, "en2": box_contact.en2,
                                       "kt_kn": box_contact.kt / box_contact.kn,
                                       "mu": box_contact.mu})
    return data


def write_scenario(data: dict, path, header: str = "") -> pathlib.Path:
    """Write a scenario dict as TOML with a ``#`` comment header."""
    path = pathlib.Path(path)
    lines = [f"# {line}".rstrip() for line in header.strip().splitlines()] if header else []
    text = "\n".join(lines) + ("\n" if lines else "") + dump_toml(data) + "\n"
    path.write_text(text)
    return path


def lattice_release_scenario(count: int = REFERENCE_COUNT, box=REFERENCE_BOX, seed: int = 0,
                             spacing: float = 0.15, tilt_deg: float = 10.0, **kwargs) -> dict:
    """Like :func:`release_scenario`, with the bricks on the engine's lattice fill of the box
    instead of a settled packing (``bricks.fill``: a few lines of TOML for any count).

    The lattice stands in for a prepared packing where one is too costly to make or too large
    to keep as a ``bricks.list``; with the default spacing, 6,300 bricks fill 0.48 m of the
    0.6 m box, a bulk solid fraction of 0.60 (the paper's packing: 0.59), but in ordered layers.

    Examples
    --------
    >>> from flowpost import engine
    >>> sc = engine.load_scenario(lattice_release_scenario(60, (0.1, 0.05, 0.3),
    ...                                                    placement="upright"))
    >>> sc.bricks.count
    60
    """
    if kwargs.get("placement", "lying") == "lying":
        raise ValueError("the lattice fill is an axis-aligned box: expected placement "
                         "'upright' or 'above-slope', not 'lying'")
    stub = Packing(np.zeros((0, 3)), np.zeros((0, 4)), tuple(float(x) for x in box), seed,
                   0.0, 0.0)
    data = release_scenario(stub, **kwargs)
    floor = next(w for w in data["walls"] if w["name"] == "box_floor")
    x0, y0, _ = floor["centre"]
    lx, lz, ly = stub.box
    eps = 1e-4  # keep the lattice clear of the walls
    data["bricks"] = {"fill": {"count": int(count), "box_min": [x0 - lx / 2 + eps, y0 + eps,
                                                                -lz / 2 + eps],
                               "box_max": [x0 + lx / 2 - eps, y0 + ly - eps, lz / 2 - eps],
                               "spacing": float(spacing), "tilt_deg": float(tilt_deg),
                               "seed": int(seed)}}
    return data


def state_release_scenario(state_file, box, relative_to=None, stop_fraction=1e-3,
                           stop_hold=0.05, box_contact=BOX_CONTACT, **kwargs) -> dict:
    """Like :func:`release_scenario`, with the bricks continuing a state file
    (``[bricks.state]``): the state and its closed box are placed as one rigid body, turned
    and translated as :func:`box_placement` puts the box, and the release's walls are removed
    at t = 0. The box's walls keep their own contact class (``[contact.box]``,
    :data:`BOX_CONTACT`).

    Parameters
    ----------
    state_file : str or pathlib.Path
        Written as given, or relative to ``relative_to`` (the scenario's folder) when given.
    box : (3,) sequence of float, m
        The state's box (its ``meta["box"]``): length (X), width (Z), height (Y).
    stop_fraction, stop_hold : float
        The stop rule: kinetic energy below ``stop_fraction`` of its peak for ``stop_hold`` s
        (after ``stop_after``).
    box_contact : ContactParameters
    **kwargs
        As :func:`release_scenario` (placement, release, slope, heights, contact, time and
        output keys).

    Examples
    --------
    >>> d = state_release_scenario("packings/state.npz", (0.1, 0.05, 0.2), slope_angle_deg=45.0,
    ...                            placement="upright")
    >>> d["bricks"]["state"]["translate"], d["bricks"]["state"]["remove_at"]
    ([-0.9, 1.0, 0.0], {'box_floor': 0.0})
    >>> d = state_release_scenario("packings/state.npz", (0.4, 0.6, 0.2), slope_angle_deg=45.0)
    >>> s = d["bricks"]["state"]
    >>> s["translate"], s["rotate_deg"], sorted(s["remove_at"]) == sorted(BOX_WALLS)
    ([-0.99293, 1.0, 0.0], -45.0, True)
    """
    stub = Packing(np.zeros((0, 3)), np.zeros((0, 4)), tuple(float(x) for x in box), 0, 0.0, 0.0)
    data = release_scenario(stub, box_contact=box_contact, **kwargs)
    floor = next(w for w in data["walls"] if w["name"] == "box_floor")
    removed = [w["name"] for w in data["walls"] if w.get("remove_at") == 0.0]
    # the turn about Z that laid the floor's +X axis along u (0 unless lying)
    turn = float(np.degrees(np.arctan2(-floor["u"][1], floor["u"][0])))
    # The box's walls come with the state (placed with it).
    data["walls"] = [w for w in data["walls"] if w["name"] not in BOX_WALLS]
    f = pathlib.Path(state_file)
    if relative_to is not None:
        f = pathlib.Path(os.path.relpath(f, relative_to))
    table = {"file": f.as_posix(),
             "translate": [round(float(c), 12) for c in floor["centre"]]}
    if turn:
        table.update(rotate_axis=[0.0, 0.0, 1.0], rotate_deg=round(-turn, 9))
    table["remove_at"] = {name: 0.0 for name in removed}
    data["bricks"] = {"state": table}
    data["time"]["stop_fraction"] = float(stop_fraction)
    data["time"]["stop_hold"] = float(stop_hold)
    data["time"].pop("stop_kinetic_energy", None)
    return data


def undulation_crest(amplitude: float, clearance: float = 0.001) -> float:
    """Height, m, of an :func:`undulating_slope`'s crests above its mean plane, along the
    normal: ``clearance + 2 amplitude``.

    Examples
    --------
    >>> round(undulation_crest(0.008), 6)
    0.017
    """
    return float(clearance + 2.0 * amplitude)


def undulating_slope(slope_angle_deg: float = 45.0, amplitude: float = 0.008,
                     wavelength: float = 0.062, length: float = 1.5, extent_z=(-0.4, 0.4),
                     clearance: float = 0.001, per_wave: int = 12,
                     transition_x: float = 0.0) -> dict:
    """A macro-rough slope (paper Sect. 6, Fig. 11a) as a ``[[walls]]`` mesh table.

    The surface is the mean slope plane raised by ``clearance + amplitude (1 - cos(2 pi u /
    wavelength))`` along its normal, ``u`` the distance up the slope from the transition line:
    ridges run across the slope (along Z). Peak to trough is ``2 amplitude``. The mesh lies at
    least ``clearance`` above the mean plane everywhere, so the scene's smooth slope plane (kept,
    as the run file's slope angle) is never touched through it.

    Parameters
    ----------
    slope_angle_deg : float, degrees
    amplitude, wavelength, length, clearance : float, m
        ``length`` is measured along the slope from the transition line (rounded up to whole
        segments, so that vertices sample the sinusoid at fixed phases).
    extent_z : (2,) sequence of float, m
    per_wave : int
        Segments per wavelength.
    transition_x : float, m

    Returns
    -------
    dict
        ``{"type": "mesh", "name": "rough_slope", "vertices": [...], "triangles": [...]}``.

    Examples
    --------
    >>> w = undulating_slope(length=0.124, per_wave=4)
    >>> len(w["vertices"]), len(w["triangles"])
    (18, 16)
    """
    theta = math.radians(float(slope_angle_deg))
    du = wavelength / per_wave
    n_seg = max(1, int(math.ceil(length / du - 1e-9)))
    u = du * np.arange(n_seg + 1)
    off = clearance + amplitude * (1.0 - np.cos(2 * np.pi * u / wavelength))
    # Point up the slope at distance u, then along the outward normal (sin, cos).
    x = transition_x - u * math.cos(theta) + off * math.sin(theta)
    y = u * math.sin(theta) + off * math.cos(theta)
    verts, tris = [], []
    for k in range(n_seg + 1):
        verts.append([float(x[k]), float(y[k]), float(extent_z[0])])
        verts.append([float(x[k]), float(y[k]), float(extent_z[1])])
    for k in range(n_seg):
        a, b, c, d = 2 * k, 2 * k + 1, 2 * k + 2, 2 * k + 3
        # Counter-clockwise seen from above the slope (normal pointing out of it).
        tris.append([a, c, b])
        tris.append([b, c, d])
    return {"type": "mesh", "name": "rough_slope",
            "vertices": [[round(v, 9) for v in p] for p in verts], "triangles": tris}


def prepare_scenario(output, count: int = 600, seed: int = 0, slope_deg: float = 45.0,
                     name: str | None = None, dt: float = 5e-6, t_max: float = 3.0,
                     stop_after: float = 1.0, stop_fraction: float = 1e-3,
                     stop_hold: float = 0.05, state=None, lattice: bool = False,
                     rough=None, overrides=(), cache_dir=None, header: str = "",
                     progress: bool = False, command: str = "", placement: str = "lying",
                     clearance: float | None = None, release: str | None = None,
                     box=REFERENCE_BOX) -> pathlib.Path:
    """Write a release scenario (``flowpost prepare``): the bricks of a settled packing's state
    file (made by :func:`prepare_state` unless ``state`` exists) in their box on the scene, or,
    with ``lattice``, the engine's lattice fill. The header ends with the placement and the
    release in words (:meth:`Placement.describe`).

    Parameters
    ----------
    output : path-like
        The scenario TOML file to write; a state file is named relative to its folder.
    count, seed : int
        Bricks and the packing's random seed.
    slope_deg : float, degree
        Slope angle.
    name : str, optional
        The scenario's name (default: the file's stem).
    dt, t_max, stop_after : float, s
        Time step, end time and earliest stop.
    stop_fraction, stop_hold : float
        Stop once the kinetic energy stays below this fraction of its peak for ``stop_hold`` s.
    state : path-like, optional
        The packing's state file (made unless it exists). Exactly one of ``state`` and
        ``lattice``.
    lattice : bool
        The lattice fill instead of a settled packing.
    rough : (float, float), optional
        ``(amplitude, wavelength)``, m: an undulating slope (:func:`undulating_slope`), as wide
        as the scene and reaching a wavelength past the box's upslope end; a lying box's floor
        clears its crests by ``clearance``.
    overrides : sequence of str
        ``KEY=VALUE`` overrides of the written scenario.
    cache_dir : path-like, optional
        Cache folder of the low-friction packings (:func:`prepare`).
    header : str
        Comment text for the top of the file.
    progress : bool
        Progress bars while a state is made.
    command : str
        The command line, kept in a new state file's ``meta``.
    placement : {"lying", "upright", "above-slope"}
        Where the box is (:func:`box_placement`): lying on the slope, its floor parallel to it;
        standing on it; both with the floor's centre 1 m above the horizontal plane; or, upright,
        its floor's centre 1 m above the slope.
    clearance : float, m, optional
        Lying: the floor's distance from the slope (its crests) along the normal (5 mm);
        upright: the vertical gap under the floor's upslope edge (5 cm).
    release : {"all", "gate", "floor"}, optional
        The walls removed at t = 0 (:data:`RELEASES`; default :data:`DEFAULT_RELEASE`).
    box : (3,) sequence of float, m
        The box at the paper's 6,300 bricks, as length along X, width along Z, height (default
        :data:`REFERENCE_BOX`, the 0.6 m side vertical), scaled to ``count`` bricks by
        :func:`scaled_box`. ``(0.4, 0.6, 0.2)`` reads the paper's "0.4 x 0.2 x 0.6 m" as X, Y
        (height), Z: a shallow box (docs/scenarios.md).

    Returns
    -------
    pathlib.Path
        ``output``.
    """
    if lattice == (state is not None):
        raise ValueError("give exactly one of --state STATE.npz and --lattice")
    output = pathlib.Path(output)
    shape = brick()
    given = tuple(float(x) for x in box)
    if len(given) != 3 or not all(math.isfinite(x) and x > 0 for x in given):
        raise ValueError(f"box is {list(box)}; expected three positive lengths in m (length "
                         "along X, width along Z, height)")
    box = scaled_box(count, given)
    standoff = undulation_crest(rough[0]) if rough and placement == "lying" else 0.0
    where = box_placement(placement, box, slope_deg, clearance=clearance, standoff=standoff)
    release, _ = release_walls(release, placement)
    common = dict(slope_angle_deg=slope_deg, name=name or output.stem, dt=dt, t_max=t_max,
                  stop_after=stop_after, placement=placement, clearance=clearance,
                  release=release, standoff=standoff)
    if lattice:
        data = lattice_release_scenario(count, box, seed=seed, **common)
        data["time"].pop("stop_kinetic_energy", None)
        data["time"].update(stop_fraction=stop_fraction, stop_hold=stop_hold)
    else:
        state = pathlib.Path(state)
        if not state.exists():
            prepare_state(count, state, box, shape, seed=seed, cache_dir=cache_dir,
                          progress=progress, command=command)
        data = state_release_scenario(state, box, relative_to=output.parent,
                                      stop_fraction=stop_fraction, stop_hold=stop_hold,
                                      **common)
    if rough:
        # up the slope a wavelength past the box's upslope end, across the whole scene, so
        # that the mass meets the undulations wherever it goes
        reach = where.along_slope(slope_deg) + box[0] / 2 + rough[1]
        data["walls"].append(undulating_slope(slope_deg, amplitude=rough[0],
                                              wavelength=rough[1], length=max(1.5, reach),
                                              extent_z=data["scene"]["extent_z"]))
    if overrides:
        from .scenario import apply_overrides

        data = apply_overrides(data, list(overrides))
    said = textwrap.fill(where.describe(slope_deg, release), 96)
    return write_scenario(data, output, header=f"{header.rstrip()}\n{said}" if header else said)

