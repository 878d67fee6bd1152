"""Scenario files: TOML -> validated, frozen dataclasses (keys documented in docs/engine.md).

``load_scenario(path)`` reads a TOML file (or takes a dict), applies ``--set`` style overrides,
checks every key (unknown keys, wrong types and non-physical values are errors that name the
key) and builds the bricks (an explicit list or a lattice fill of a box). The complete scenario
text, overrides included, travels with the result (``Scenario.toml``) so that a run file records
exactly what made it.
"""

from __future__ import annotations

import copy
import math
import os
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flowpost.core import quaternion as quat

from .shapes import Shape, brick
from .system import TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE, ContactParameters
from .toml_text import dump_toml
from .walls import Plane, Rectangle, TriangleMesh, slope_and_plane

__all__ = ["Scenario", "Bricks", "TimeSpec", "OutputSpec", "SceneSpec", "ScenarioError",
           "load_scenario", "apply_overrides"]


class ScenarioError(ValueError):
    """A scenario key is unknown, of the wrong type or non-physical."""


# ---------------------------------------------------------------------------------------------
# Result types


@dataclass(frozen=True)
class Bricks:
    """Initial state of the bricks. Arrays: (N,) species, (N, 3) position m, (N, 4) orientation,
    (N, 3) velocity m/s, (N, 3) angular_velocity rad/s (lab)."""

    species: np.ndarray
    position: np.ndarray
    orientation: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray

    @property
    def count(self) -> int:
        return len(self.position)


@dataclass(frozen=True)
class TimeSpec:
    """``[time]``: step and end, s; the stop rules (docs/engine.md): the kinetic energy below
    ``stop_kinetic_energy`` J, or below ``stop_fraction`` of its peak for ``stop_hold`` s, either
    only after ``stop_after`` s."""

    dt: float
    t_max: float
    stop_kinetic_energy: float
    stop_after: float
    stop_fraction: float = 0.0
    stop_hold: float = 0.0


@dataclass(frozen=True)
class OutputSpec:
    interval: float
    checkpoint_every: int
    segment_width: float
    segment_range: tuple[float, float]
    skin: float

    @property
    def segment_edges(self) -> np.ndarray:
        lo, hi = self.segment_range
        n = max(1, int(round((hi - lo) / self.segment_width)))
        return lo + self.segment_width * np.arange(n + 1)


@dataclass(frozen=True)
class SceneSpec:
    """The substrate as the paper describes it, for the run file's ``/parameters/scene``."""

    slope_angle_deg: float | None
    transition_x: float
    extent_x: tuple[float, float]
    extent_z: tuple[float, float]


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``wall_contacts`` holds the wall classes besides brick_substrate
    (``[contact.<name>]``); ``state`` the placed :class:`flowpost.engine.state.State` the bricks start
    from (``[bricks.state]``), whose walls are part of ``walls``, or None."""

    name: str
    shapes: tuple[Shape, ...]
    bricks: Bricks
    brick_brick: ContactParameters
    brick_substrate: ContactParameters
    scene: SceneSpec
    walls: tuple
    time: TimeSpec
    output: OutputSpec
    toml: str
    data: dict
    wall_contacts: dict = field(default_factory=dict)
    state: object = None


# ---------------------------------------------------------------------------------------------
# Key checking


_NUMBER = (int, float)


def _table(d, key, allowed, required=()):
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


def _str(d, key, path, default):
    v = d.get(key, default)
    if not isinstance(v, str):
        raise ScenarioError(f"{path}.{key} is a {type(v).__name__}; expected a string")
    return v


# ---------------------------------------------------------------------------------------------
# Sections


_SHAPE_KEYS = ("length", "width", "height", "sweep_radius", "density")


def _shapes(data):
    raw = data.get("shapes", {"brick": {}})
    _table(raw, "shapes", set(raw))
    if not raw:
        raise ScenarioError("shapes is empty; expected at least one shape table")
    names, shapes = [], []
    for name, spec in raw.items():
        path = f"shapes.{name}"
        _table(spec, path, _SHAPE_KEYS)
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


def _bricks(data, names, shapes, base):
    """The bricks, and the placed state they come from (or None)."""
    raw = _table(data.get("bricks", None) or {}, "bricks", ("list", "fill", "state"))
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
            _table(it, path, _STATE_KEYS, required=("position",))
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
    f = _table(raw["fill"], "bricks.fill", _FILL_KEYS, required=("count", "box_min", "box_max"))
    return _fill(f, names, shapes), None


def _state(raw, base):
    """``bricks.state``: a state file (``"file.npz"`` or a table with ``file`` and the
    placement ``translate`` m, ``rotate_axis``, ``rotate_deg`` degrees, rotation first), and
    ``remove_at``, a table of removal times (s) of the state's walls by name."""
    from .state import StateError, read_state, rotation_about

    path = "bricks.state"
    if isinstance(raw, str):
        raw = {"file": raw}
    _table(raw, path, _STATE_TABLE_KEYS, required=("file",))
    file = Path(_str(raw, "file", path, ""))
    if not file.is_absolute():
        file = Path(base) / file
    try:
        state = read_state(file)
    except StateError as exc:
        raise ScenarioError(f"{path}.file: {exc}") from None
    R = rotation_about(_vec(raw, "rotate_axis", path, default=(0, 1, 0)),
                       _num(raw, "rotate_deg", path, default=0.0))
    state = state.placed(R, _vec(raw, "translate", path, default=(0, 0, 0)))
    removal = _table(raw.get("remove_at", {}), f"{path}.remove_at",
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
    s = _str(d, "shape", path, names[0])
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


def _contact(data):
    """brick_brick, brick_substrate and the further wall classes ``[contact.<name>]`` (keys
    not given take the scenario's brick_substrate values)."""
    raw = data.get("contact", {})
    _table(raw, "contact", set(raw) | {"brick_brick", "brick_substrate"})
    out = {}
    extra = [k for k in raw if k not in ("brick_brick", "brick_substrate")]
    for cls in ("brick_brick", "brick_substrate", *extra):
        dflt = {"brick_brick": TABLE1_BRICK_BRICK}.get(cls, out.get("brick_substrate",
                                                                    TABLE1_BRICK_SUBSTRATE))
        if not cls.isidentifier():
            raise ScenarioError(f"contact.{cls}: a class name must be a word of letters, digits "
                                "and underscores")
        path = f"contact.{cls}"
        c = _table(raw.get(cls, {}), path, _CONTACT_KEYS)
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


def _scene(data):
    path = "scene"
    s = _table(data.get("scene", {}), path,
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
    kind = _str(w, "type", path, "")
    if kind not in _WALL_KEYS:
        raise ScenarioError(f"{path}.type is {kind!r}; expected one of {', '.join(_WALL_KEYS)}")
    _table(w, path, _WALL_KEYS[kind])
    name = _str(w, "name", path, default_name)
    remove_at = _num(w, "remove_at", path, default=math.inf, low=0.0) \
        if "remove_at" in w else math.inf
    contact = _str(w, "contact", path, "brick_substrate")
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


def _walls(data, scene, classes, state_walls=()):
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


def _time(data):
    path = "time"
    t = _table(data.get("time", {}), path, ("dt", "t_max", "stop_kinetic_energy", "stop_after",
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


def _output(data, dt):
    path = "output"
    o = _table(data.get("output", {}), path,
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


# ---------------------------------------------------------------------------------------------
# Public


def apply_overrides(data: dict, overrides: Sequence[str] | None) -> dict:
    """Return a copy of a scenario dict with ``key.path=value`` overrides applied.

    Values are parsed as TOML values (``0.6``, ``[0, 1, 0]``, ``"name"``); a bare word that is
    not valid TOML is taken as a string. List items are addressed by index (``walls.0.remove_at``).

    Examples
    --------
    >>> apply_overrides({"contact": {}}, ["contact.brick_substrate.mu=0.6"])
    {'contact': {'brick_substrate': {'mu': 0.6}}}
    """
    out = copy.deepcopy(data)
    for item in overrides or ():
        if not isinstance(item, str) or "=" not in item:
            raise ScenarioError(f"override {item!r} is not of the form key.path=value")
        key, text = item.split("=", 1)
        key = key.strip()
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        parts = key.split(".")
        if not key or any(not p for p in parts):
            raise ScenarioError(f"override {item!r} has an empty key")
        node = out
        for depth, p in enumerate(parts[:-1]):
            here = ".".join(parts[: depth + 1])
            if isinstance(node, list):
                if not p.isdigit() or int(p) >= len(node):
                    raise ScenarioError(f"override {item!r}: {here} is not an item of the list")
                node = node[int(p)]
            else:
                nxt = node.setdefault(p, {})
                if not isinstance(nxt, dict | list):
                    raise ScenarioError(f"override {item!r}: {here} is a value, not a table")
                node = nxt
        last = parts[-1]
        if isinstance(node, list):
            if not last.isdigit() or int(last) >= len(node):
                raise ScenarioError(f"override {item!r}: {key} is not an item of the list")
            node[int(last)] = value
        else:
            node[last] = value
    return out


def load_scenario(source: str | os.PathLike | dict,
                  overrides: Sequence[str] | None = None) -> Scenario:
    """Load and validate a scenario.

    Parameters
    ----------
    source : str, pathlib.Path or dict
        A TOML file, or the already parsed dict.
    overrides : sequence of str, optional
        ``key.path=value`` items (the CLI's ``--set``), applied before validation.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Naming the offending key.

    Examples
    --------
    >>> sc = load_scenario({"bricks": {"list": [{"position": [0, 0.1, 0]}]},
    ...                     "scene": {"slope_angle_deg": 45.0}},
    ...                    overrides=["time.dt=1e-5"])
    >>> sc.bricks.count, sc.time.dt, sc.brick_substrate.mu
    (1, 1e-05, 0.46)
    """
    if isinstance(source, dict):
        data, name, base = source, "scenario", Path.cwd()
    else:
        p = Path(source)
        try:
            text = p.read_text()
        except OSError as exc:
            raise ScenarioError(f"cannot read scenario {p}: {exc.strerror}") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"{p} is not valid TOML: {exc}") from None
        name, base = p.stem, p.parent
    data = apply_overrides(data, overrides)
    _table(data, "", ("name", "shapes", "bricks", "contact", "scene", "walls", "time",
                      "output"))
    name = _str(data, "name", "", name) if "name" in data else name
    names, shapes = _shapes(data)
    bricks, placed = _bricks(data, names, shapes, base)
    bb, bs, extra = _contact(data)
    scene = _scene(data)
    state, state_walls = placed if placed is not None else (None, ())
    walls = _walls(data, scene, ("brick_substrate", *extra), state_walls)
    unused = sorted(set(extra) - {w.contact for w in walls})
    if unused:
        raise ScenarioError(f"contact.{unused[0]} is a class no wall names (contact = "
                            f"\"{unused[0]}\"); expected brick_brick, brick_substrate or a wall's "
                            "class (a misspelt name?)")
    tspec = _time(data)
    ospec = _output(data, tspec.dt)
    return Scenario(name=name, shapes=tuple(shapes), bricks=bricks, brick_brick=bb,
                    brick_substrate=bs, scene=scene, walls=walls, time=tspec, output=ospec,
                    toml=dump_toml(data), data=data, wall_contacts=extra, state=state)
