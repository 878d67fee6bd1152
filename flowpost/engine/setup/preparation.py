"""The preparation stage of the reference experiment (paper Sect. 3.1 and 3.3): from a settled
packing to the scenario that releases it.

The paper's bricks "were first dropped randomly by gravity into a box. This box was then moved
to its correct position on the inclined plane, and its lower face removed at t = 0". The stage
has three rooms, and this module is its door (every name below is importable from here):

1. the packing (:mod:`flowpost.engine.setup.box_packing`): the bricks dropped in the box and settled,
   kept as a state file with their contact history;
2. the placement (:mod:`flowpost.engine.setup.release_box`): where the box goes on the scene and which
   walls the release removes; and the macro-rough slope (:mod:`flowpost.engine.setup.rough_slope`);
3. the release scenario (here): :func:`state_release_scenario` writes a complete scenario that
   places the state and its box on the scene (``[bricks.state]``) and removes the release's
   walls at ``t = 0`` (:func:`release_scenario` does the same from positions alone, without the
   history); :func:`prepare_scenario` does all three, as ``flowpost prepare`` does.
"""

from __future__ import annotations

import math
import os
import pathlib
import textwrap

import numpy as np

from flowpost.core import quaternion as quat
from flowpost.engine.dem.shapes import Shape, brick
from flowpost.engine.dem.system import TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE
from flowpost.engine.run.toml_text import dump_toml

from .box_packing import (
    BOX_CONTACT,
    BOX_WALLS,
    REFERENCE_BOX,
    REFERENCE_COUNT,
    Packing,
    box_walls,
    default_cache_dir,
    drop_column,
    prepare,
    prepare_state,
    scaled_box,
    settle,
    settle_state,
)
from .release_box import DEFAULT_RELEASE, PLACEMENTS, RELEASES, Placement, box_placement, release_walls
from .rough_slope import undulating_slope, undulation_crest

__all__ = ["Packing", "drop_column", "settle", "prepare", "release_scenario", "scaled_box",
           "REFERENCE_BOX", "REFERENCE_COUNT", "default_cache_dir", "write_scenario",
           "lattice_release_scenario", "undulating_slope", "box_walls", "settle_state",
           "prepare_state", "state_release_scenario", "prepare_scenario", "BOX_CONTACT",
           "BOX_WALLS", "PLACEMENTS", "RELEASES", "DEFAULT_RELEASE", "Placement",
           "box_placement", "release_walls", "undulation_crest"]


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
        Where the box is (:mod:`flowpost.engine.setup.release_box`): lying on the slope, standing on
        it, or held with its floor's centre ``drop_height`` above it.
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
        from flowpost.engine.run.scenario import apply_overrides

        data = apply_overrides(data, list(overrides))
    said = textwrap.fill(where.describe(slope_deg, release), 96)
    return write_scenario(data, output, header=f"{header.rstrip()}\n{said}" if header else said)

