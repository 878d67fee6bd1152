"""The sections of a scenario, each read from its table with every key checked: shapes, bricks
(an explicit list, a lattice fill of a box, or a placed state file), contact classes, scene,
walls, time and output (keys documented in docs/engine.md).

An unknown key, a wrong type or a non-physical value raises
:class:`~flowpost.engine.run.scenario_types.ScenarioError` naming the key;
:func:`flowpost.engine.run.scenario.load_scenario` reads the sections in turn.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from flowpost.core import quaternion as quat
from flowpost.engine.dem.shapes import brick
from flowpost.engine.dem.system import TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE, ContactParameters
from flowpost.engine.dem.walls import Plane, Rectangle, TriangleMesh, slope_and_plane

from .scenario_types import Bricks, OutputSpec, ScenarioError, SceneSpec, TimeSpec

__all__ = ["check_table", "read_string", "read_shapes", "read_bricks", "read_contact",
           "read_scene", "read_walls", "read_time", "read_output"]


# ---------------------------------------------------------------------------------------------
# Key checking


_NUMBER = (int, float)


def check_table(d, key, allowed, required=()):
    """``d`` if it is a table whose keys are all in ``allowed`` and hold ``required``, at ``key``
    ("" for the top level)."""
    if not isinstance(d, dict):
        raise ScenarioError(f"{key} is a {type(d).__name__}; expected a table")
    for k in d:
        if k not in allowed:
            raise ScenarioError(f"scenario key {key + '.' if key else ''}{k} is unknown; "
                                f"expected one of {', '.join(sorted(allowed))}")
    for k in required:
        if k not in d:
            raise ScenarioError(f"scenario key {key + '.' if key else ''}{k} is missing")
    return d


def _num(d, key, path, default=None, low=None, low_open=False, high=None, high_open=False):
    if key not in d:
        if default is None:
            raise ScenarioError(f"scenario key {path}.{key} is missing")
        return float(default)
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, _NUMBER):
        raise ScenarioError(f"{path}.{key} is a {type(v).__name__} ({v!r}); expected a number")
    v = float(v)
    if not math.isfinite(v):
        raise ScenarioError(f"{path}.{key} is {v}; expected a finite number")
    if low is not None and (v < low or (low_open and v == low)):
        raise ScenarioError(f"{path}.{key} is {v}; expected {'>' if low_open else '>='} {low}")
    if high is not None and (v > high or (high_open and v == high)):
        raise ScenarioError(f"{path}.{key} is {v}; expected {'<' if high_open else '<='} {high}")
    return v


def _int(d, key, path, default, low=None):
    v = d.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int):
        raise ScenarioError(f"{path}.{key} is a {type(v).__name__} ({v!r}); expected an integer")
    if low is not None and v < low:
        raise ScenarioError(f"{path}.{key} is {v}; expected >= {low}")
    return v


def _vec(d, key, path, default=None, length=3):
    if key not in d:
        if default is None:
            raise ScenarioError(f"scenario key {path}.{key} is missing")
        return np.asarray(default, dtype=np.float64)
    v = d[key]
    if (not isinstance(v, list) or len(v) != length
            or not all(isinstance(x, _NUMBER) and not isinstance(x, bool) for x in v)):
        raise ScenarioError(f"{path}.{key} is {v!r}; expected a list of {length} numbers")
    a = np.asarray(v, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        raise ScenarioError(f"{path}.{key} is {v!r}; expected finite numbers")
    return a


def read_string(d, key, path, default):
    """The string ``d[key]`` (``default`` when absent), at ``path``."""
    v = d.get(key, default)
    if not isinstance(v, str):
        raise ScenarioError(f"{path}.{key} is a {type(v).__name__}; expected a string")
    return v


# ---------------------------------------------------------------------------------------------
# Sections


_SHAPE_KEYS = ("length", "width", "height", "sweep_radius", "density")


def read_shapes(data):
    """``[shapes.<name>]``: the shape names and the brick :class:`~flowpost.engine.dem.shapes.Shape`
    of each (default one brick of the paper's size)."""
    raw = data.get("shapes", {"brick": {}})
    check_table(raw, "shapes", set(raw))
    if not raw:
        raise ScenarioError("shapes is empty; expected at least one shape table")
    names, shapes = [], []
    for name, spec in raw.items():
        path = f"shapes.{name}"
        check_table(spec, path, _SHAPE_KEYS)
        kw = {k: _num(spec, k, path, default=v, low=0.0, low_open=True)
              for k, v in (("length", 0.031), ("width", 0.015), ("height", 0.008),
                           ("sweep_radius", 0.001), ("density", 1700.0))}
        try:
            shapes.append(brick(name=name, **kw))
        except ValueError as exc:
            raise ScenarioError(f"{path}: {exc}") from None
        names.append(name)
    return names, shapes


_STATE_KEYS = ("position", "orientation", "velocity", "angular_velocity", "shape")
_FILL_KEYS = ("count", "box_min", "box_max", "spacing", "tilt_deg", "seed", "velocity", "shape")


_STATE_TABLE_KEYS = ("file", "translate", "rotate_axis", "rotate_deg", "remove_at")


def read_bricks(data, names, shapes, base):
    """The bricks, and the placed state they come from (or None)."""
    raw = check_table(data.get("bricks", None) or {}, "bricks", ("list", "fill", "state"))
    if sum(k in raw for k in ("list", "fill", "state")) != 1:
        raise ScenarioError("bricks needs exactly one of bricks.list, bricks.fill or "
                            "bricks.state")
    if "state" in raw:
        return _state(raw["state"], base)
    if "list" in raw:
        items = raw["list"]
        if not isinstance(items, list) or not items:
            raise ScenarioError("bricks.list is empty or not an array of tables")
        sp, pos, q, v, w = [], [], [], [], []
        for k, it in enumerate(items):
            path = f"bricks.list[{k}]"
            check_table(it, path, _STATE_KEYS, required=("position",))
            sp.append(_shape_index(it, path, names))
            pos.append(_vec(it, "position", path))
            qq = _vec(it, "orientation", path, default=(1, 0, 0, 0), length=4)
            if np.linalg.norm(qq) == 0:
                raise ScenarioError(f"{path}.orientation is the zero quaternion")
            q.append(qq / np.linalg.norm(qq))
            v.append(_vec(it, "velocity", path, default=(0, 0, 0)))
            w.append(_vec(it, "angular_velocity", path, default=(0, 0, 0)))
        return Bricks(np.array(sp, dtype=np.int64), np.array(pos), np.array(q), np.array(v),
                      np.array(w)), None
    f = check_table(raw["fill"], "bricks.fill", _FILL_KEYS, required=("count", "box_min", "box_max"))
    return _fill(f, names, shapes), None


def _state(raw, base):
    """``bricks.state``: a state file (``"file.npz"`` or a table with ``file`` and the
    placement ``translate`` m, ``rotate_axis``, ``rotate_deg`` degrees, rotation first), and
    ``remove_at``, a table of removal times (s) of the state's walls by name."""
    from flowpost.engine.dem.saved_state import StateError, read_state, rotation_about

    path = "bricks.state"
    if isinstance(raw, str):
        raw = {"file": raw}
    check_table(raw, path, _STATE_TABLE_KEYS, required=("file",))
    file = Path(read_string(raw, "file", path, ""))
    if not file.is_absolute():
        file = Path(base) / file
    try:
        state = read_state(file)
    except StateError as exc:
        raise ScenarioError(f"{path}.file: {exc}") from None
    R = rotation_about(_vec(raw, "rotate_axis", path, default=(0, 1, 0)),
                       _num(raw, "rotate_deg", path, default=0.0))
    state = state.placed(R, _vec(raw, "translate", path, default=(0, 0, 0)))
    removal = check_table(raw.get("remove_at", {}), f"{path}.remove_at",
                     [w["name"] for w in state.walls])
    for name in removal:
        _num(removal, name, f"{path}.remove_at", low=0.0)
    walls = []
    for w in state.walls:
        w = dict(w)
        if w["name"] in removal:
            w["remove_at"] = float(removal[w["name"]])
        walls.append(w)
    bricks = Bricks(state.species.astype(np.int64), state.position, state.orientation,
                    state.velocity, state.angular_velocity)
    return bricks, (state, walls)


def _shape_index(d, path, names):
    s = read_string(d, "shape", path, names[0])
    if s not in names:
        raise ScenarioError(f"{path}.shape is {s!r}; expected one of {', '.join(names)}")
    return names.index(s)


def _fill(f, names, shapes):
    """Bricks on a lattice in a box, body axes along the lab axes with a random tilt.

    Cells are the outer size times (1 + spacing); cells fill layer by layer from the bottom
    (lowest y), and each brick's tilt is halved until its rotated bounding box fits its cell,
    so the initial bricks never overlap.
    """
    path = "bricks.fill"
    count = _int(f, "count", path, 0, low=1)
    lo = _vec(f, "box_min", path)
    hi = _vec(f, "box_max", path)
    if np.any(hi <= lo):
        raise ScenarioError(f"{path}.box_max must exceed box_min on every axis")
    spacing = _num(f, "spacing", path, default=0.1, low=0.0)
    tilt = math.radians(_num(f, "tilt_deg", path, default=10.0, low=0.0, high=180.0))
    seed = _int(f, "seed", path, 0)
    vel = _vec(f, "velocity", path, default=(0, 0, 0))
    si = _shape_index(f, path, names)
    shape = shapes[si]
    outer = np.array([shape.outer_dimensions[0], shape.outer_dimensions[1],
                      shape.outer_dimensions[2]])
    cell = outer * (1.0 + spacing)
    dims = np.floor((hi - lo) / cell).astype(int)
    capacity = int(np.prod(dims))
    if count > capacity:
        raise ScenarioError(f"{path}.count is {count}; the box holds at most {capacity} bricks "
                            f"at spacing {spacing} (cells {dims.tolist()})")
    rng = np.random.default_rng(seed)
    half_outer = outer / 2
    slack = (cell - outer) / 2
    pos, q = [], []
    for iy in range(dims[1]):
        for ix in range(dims[0]):
            for iz in range(dims[2]):
                if len(pos) == count:
                    break
                centre = lo + cell * (np.array([ix, iy, iz]) + 0.5)
                axis = rng.normal(size=3)
                axis /= np.linalg.norm(axis)
                angle = tilt * rng.random()
                while True:
                    qq = quat.from_axis_angle(axis, angle)
                    ext = np.abs(quat.to_matrix(qq)) @ half_outer
                    if np.all(ext <= cell / 2) or angle < 1e-9:
                        break
                    angle /= 2
                room = np.maximum(cell / 2 - ext, 0.0)
                jitter = (rng.random(3) * 2 - 1) * np.minimum(room, slack)
                pos.append(centre + jitter)
                q.append(qq)
    n = len(pos)
    return Bricks(np.full(n, si, dtype=np.int64), np.array(pos), quat.normalise(np.array(q)),
                  np.tile(vel, (n, 1)), np.zeros((n, 3)))


_CONTACT_KEYS = ("kn", "en2", "kt", "kt_kn", "mu")


def read_contact(data):
    """brick_brick, brick_substrate and the further wall classes ``[contact.<name>]`` (keys
    not given take the scenario's brick_substrate values)."""
    raw = data.get("contact", {})
    check_table(raw, "contact", set(raw) | {"brick_brick", "brick_substrate"})
    out = {}
    extra = [k for k in raw if k not in ("brick_brick", "brick_substrate")]
    for cls in ("brick_brick", "brick_substrate", *extra):
        dflt = {"brick_brick": TABLE1_BRICK_BRICK}.get(cls, out.get("brick_substrate",
                                                                    TABLE1_BRICK_SUBSTRATE))
        if not cls.isidentifier():
            raise ScenarioError(f"contact.{cls}: a class name must be a word of letters, digits "
                                "and underscores")
        path = f"contact.{cls}"
        c = check_table(raw.get(cls, {}), path, _CONTACT_KEYS)
        kn = _num(c, "kn", path, default=dflt.kn, low=0.0, low_open=True)
        en2 = _num(c, "en2", path, default=dflt.en2, low=0.0, low_open=True, high=1.0)
        if "kt" in c and "kt_kn" in c:
            raise ScenarioError(f"{path} has both kt and kt_kn; give one")
        if "kt_kn" in c:
            kt = kn * _num(c, "kt_kn", path, low=0.0, low_open=True)
        else:
            kt = _num(c, "kt", path, default=dflt.kt / dflt.kn * kn, low=0.0, low_open=True)
        mu = _num(c, "mu", path, default=dflt.mu, low=0.0)
        out[cls] = ContactParameters(kn=kn, en2=en2, kt=kt, mu=mu)
    return out["brick_brick"], out["brick_substrate"], {k: out[k] for k in extra}


def read_scene(data):
    """``[scene]``: the slope angle, the break in slope and the extent of the substrate."""
    path = "scene"
    s = check_table(data.get("scene", {}), path,
               ("slope_angle_deg", "transition_x", "extent_x", "extent_z"))
    angle = (_num(s, "slope_angle_deg", path, low=0.0, high=90.0, high_open=True)
             if "slope_angle_deg" in s else None)
    x0 = _num(s, "transition_x", path, default=0.0)
    ex = tuple(_vec(s, "extent_x", path, default=(-1.5, 1.5), length=2))
    ez = tuple(_vec(s, "extent_z", path, default=(-0.5, 0.5), length=2))
    for key, e in (("extent_x", ex), ("extent_z", ez)):
        if e[1] <= e[0]:
            raise ScenarioError(f"scene.{key} is {list(e)}; expected [low, high] with low < high")
    return SceneSpec(angle, x0, ex, ez)


_WALL_COMMON = ("type", "name", "remove_at", "contact")
_WALL_KEYS = {
    "plane": _WALL_COMMON + ("point", "normal"),
    "rectangle": _WALL_COMMON + ("centre", "normal", "u", "half_u", "half_v"),
    "mesh": _WALL_COMMON + ("vertices", "triangles"),
}


def _wall(w, path, default_name, classes):
    """One ``[[walls]]`` table (or a state's wall table) -> Plane, Rectangle or TriangleMesh."""
    if not isinstance(w, dict):
        raise ScenarioError(f"{path} is not a table")
    kind = read_string(w, "type", path, "")
    if kind not in _WALL_KEYS:
        raise ScenarioError(f"{path}.type is {kind!r}; expected one of {', '.join(_WALL_KEYS)}")
    check_table(w, path, _WALL_KEYS[kind])
    name = read_string(w, "name", path, default_name)
    remove_at = _num(w, "remove_at", path, default=math.inf, low=0.0) \
        if "remove_at" in w else math.inf
    contact = read_string(w, "contact", path, "brick_substrate")
    if contact not in classes:
        raise ScenarioError(f"{path}.contact is {contact!r}; expected one of "
                            f"{', '.join(classes)} (add a [contact.{contact}] table)")
    kw = {"name": name, "remove_at": remove_at, "contact": contact}
    try:
        if kind == "plane":
            return Plane(_vec(w, "point", path), _vec(w, "normal", path), **kw)
        if kind == "rectangle":
            return Rectangle(_vec(w, "centre", path), _vec(w, "normal", path), _vec(w, "u", path),
                             _num(w, "half_u", path, low=0.0, low_open=True),
                             _num(w, "half_v", path, low=0.0, low_open=True), **kw)
        for key in ("vertices", "triangles"):
            if key not in w:
                raise ScenarioError(f"scenario key {path}.{key} is missing")
        return TriangleMesh(np.asarray(w["vertices"], dtype=np.float64),
                            np.asarray(w["triangles"]), **kw)
    except ScenarioError:
        raise
    except (ValueError, TypeError) as exc:
        raise ScenarioError(f"{path}: {exc}") from None


def read_walls(data, scene, classes, state_walls=()):
    """The walls: the scene's slope and plane, the ``[[walls]]`` tables and the placed state's
    walls, with unique names and contact classes among ``classes``."""
    raw = data.get("walls", [])
    if not isinstance(raw, list):
        raise ScenarioError("walls is not an array of tables; write [[walls]] entries")
    walls = list(slope_and_plane(scene.slope_angle_deg, scene.transition_x)) \
        if scene.slope_angle_deg is not None else []
    for k, w in enumerate(raw):
        kind = w.get("type", "") if isinstance(w, dict) else ""
        walls.append(_wall(w, f"walls[{k}]", f"{kind}{k}", classes))
    for w in state_walls:
        walls.append(_wall(w, f"bricks.state wall {w.get('name')!r}", "", classes))
    names = [w.name for w in walls]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ScenarioError(f"walls named {', '.join(dup)} appear more than once (the state's "
                            "walls count too); expected unique names")
    return tuple(walls)


def read_time(data):
    """``[time]``: the step, the end and the stop rules."""
    path = "time"
    t = check_table(data.get("time", {}), path, ("dt", "t_max", "stop_kinetic_energy", "stop_after",
                                            "stop_fraction", "stop_hold"))
    dt = _num(t, "dt", path, default=5e-6, low=0.0, low_open=True)
    t_max = _num(t, "t_max", path, default=2.0, low=0.0, low_open=True)
    ek = _num(t, "stop_kinetic_energy", path, default=0.0, low=0.0)
    after = _num(t, "stop_after", path, default=0.0, low=0.0)
    fraction = _num(t, "stop_fraction", path, default=0.0, low=0.0, high=1.0, high_open=True)
    hold = _num(t, "stop_hold", path, default=0.0, low=0.0)
    if dt > t_max:
        raise ScenarioError(f"time.dt is {dt}; expected below time.t_max ({t_max})")
    return TimeSpec(dt, t_max, ek, after, fraction, hold)


def read_output(data, dt):
    """``[output]``: the frame interval, the checkpoints, the segments and the Verlet skin."""
    path = "output"
    o = check_table(data.get("output", {}), path,
               ("interval", "checkpoint_every", "segment_width", "segment_range", "skin"))
    interval = _num(o, "interval", path, default=0.01, low=0.0, low_open=True)
    if interval < dt:
        raise ScenarioError(f"output.interval is {interval}; expected >= time.dt ({dt})")
    every = _int(o, "checkpoint_every", path, 10, low=1)
    width = _num(o, "segment_width", path, default=0.1, low=0.0, low_open=True)
    rng = tuple(_vec(o, "segment_range", path, default=(-1.5, 1.5), length=2))
    if rng[1] <= rng[0]:
        raise ScenarioError(f"output.segment_range is {list(rng)}; expected low < high")
    skin = _num(o, "skin", path, default=0.002, low=0.0, low_open=True)
    return OutputSpec(interval, every, width, rng, skin)
