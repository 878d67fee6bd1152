"""The sweep file (paper Sect. 5): base scenarios, cases and seeds, and the runs they make.

What :mod:`flowpost.engine.studies.sweep_runner` runs.

A sweep file (TOML) names one base scenario, or several (``bases``, e.g. one per slope angle),
and the cases, each a list of ``--set`` style overrides::

    name = "sensitivity"

    [sweep]
    bases = { slope45 = "reference-small.toml", slope65 = "reference-small-65.toml" }
    set = ["time.t_max=2.0"]          # applied to every run, before the case's own

    [cases.case0]                     # the reference case: no override
    [cases.case1]
    set = ["contact.brick_brick.en2=0.08"]

The runs are every case on every base, named ``<case>-<base>`` (just ``<case>`` with a single
``base = "file.toml"``). Paths are relative to the sweep file.

``seeds = [0, 1, 2]`` in ``[sweep]`` makes each of those runs once per seed, named
``<run>-seed<k>`` (seed bands, :func:`seed_overrides`): a ``bricks.fill`` scenario gets the seed
as its fill seed (``bricks.fill.seed``, a new random packing); a scenario that starts from a
packing state (``bricks.state``) cannot re-settle its packing cheaply, so the seed draws a small
rigid perturbation of the release instead: the packing and its box shifted by up to
:data:`SEED_SHIFT` (2 mm) along the box's own X and Z (the lab's for an upright box, along and
across the slope for one lying on it) and turned by up to :data:`SEED_TURN_DEG` (0.2 degree)
about the box's vertical axis (uniform draws of ``numpy.random.default_rng([20120215,
seed])``), applied through ``bricks.state.translate``, ``rotate_axis`` and ``rotate_deg``. A state
``file`` whose name holds ``{seed}`` (``packings/state-600-seed{seed}.npz``) takes each seed's own
packing as well.

A case may add seeded runs of its own beside the sweep's, ``seeds = {base = [...]}`` (on those
bases) or ``seeds = [...]`` (on every base)::

    [cases.case0]
    seeds = { slope45 = [1, 2] }      # case0-slope45 (unseeded), case0-slope45-seed1, -seed2

The runs go in the cases' order, each case's bases in the order of ``bases``, each run's seeds
in order. ``order = [...]`` in ``[sweep]`` names runs to go first, in that order (the rest
follow in the file's order): the order a sweep on a few workers runs them in.
"""

from __future__ import annotations

import pathlib
import tomllib
from dataclasses import dataclass

__all__ = ["RunSpec", "Sweep", "load_sweep", "seed_overrides", "SweepError", "SEED_SHIFT",
           "SEED_TURN_DEG"]

SEED_SHIFT = 0.002
"""Largest shift of a seeded state release along lab X and Z, m."""
SEED_TURN_DEG = 0.2
"""Largest turn of a seeded state release about the box's vertical axis, degrees."""
_SEED_STREAM = 20120215


class SweepError(ValueError):
    """A sweep file is malformed (names the key)."""


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: a scenario file and the overrides applied to it."""

    name: str
    case: str
    base: str
    scenario: str
    overrides: tuple
    seed: int | None = None


@dataclass(frozen=True)
class Sweep:
    name: str
    runs: tuple
    path: str

    def __len__(self) -> int:
        return len(self.runs)


def _strings(v, key):
    if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
        raise SweepError(f"{key} is {v!r}; expected a list of \"key.path=value\" strings")
    for x in v:
        if "=" not in x:
            raise SweepError(f"{key} has {x!r}; expected \"key.path=value\"")
    return tuple(v)


def _safe_name(name, key):
    if not name or any(c in name for c in '/\\:*?"<>| ') or name.startswith("."):
        raise SweepError(f"{key} {name!r} cannot name a file; use letters, digits, '-', '_' "
                         "and '.'")
    return name


def _toml_value(v) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(float(v)) if isinstance(v, float) else str(v)


def seed_overrides(scenario, seed: int, overrides=()) -> tuple[str, ...]:
    """The ``--set`` overrides that make run ``seed`` of a seed band (module docstring).

    Parameters
    ----------
    scenario : path-like or dict
        The base scenario (TOML file or its dict).
    seed : int
        Seed, >= 0.
    overrides : sequence of str
        The run's other overrides (applied first; the seed's come after them).

    Returns
    -------
    tuple of str

    Examples
    --------
    >>> seed_overrides({"bricks": {"fill": {"count": 10}}}, 3)
    ('bricks.fill.seed=3',)
    >>> o = seed_overrides({"bricks": {"state": {"file": "s.npz", "translate": [0, 1, 0]}}}, 1)
    >>> [x.split("=")[0] for x in o]
    ['bricks.state.translate', 'bricks.state.rotate_axis', 'bricks.state.rotate_deg']
    """
    import math

    import numpy as np

    from flowpost.core import quaternion as quat
    from flowpost.engine.dem.saved_state import rotation_about
    from flowpost.engine.run.scenario import apply_overrides

    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SweepError(f"seed is {seed!r}; expected an integer >= 0")
    if isinstance(scenario, dict):
        data = scenario
    else:
        try:
            data = tomllib.loads(pathlib.Path(scenario).read_text())
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise SweepError(f"cannot read scenario {scenario} for its seeds: {exc}") from None
    data = apply_overrides(data, overrides)
    bricks = data.get("bricks", {}) if isinstance(data.get("bricks"), dict) else {}
    if "fill" in bricks:
        return (f"bricks.fill.seed={seed}",)
    if "state" not in bricks:
        raise SweepError("seeds need a scenario whose bricks come from bricks.fill (a fill seed) "
                         "or bricks.state (a seeded release perturbation); this one has neither")
    rng = np.random.default_rng([_SEED_STREAM, seed])
    dx, dz = rng.uniform(-SEED_SHIFT, SEED_SHIFT, 2)
    turn = float(rng.uniform(-SEED_TURN_DEG, SEED_TURN_DEG))
    state = bricks["state"]
    table = {"file": state} if isinstance(state, str) else dict(state)
    picked = "{seed}" in str(table.get("file", ""))
    if picked:       # one settled packing per seed: packings/state-600-seed{seed}.npz
        table["file"] = str(table["file"]).replace("{seed}", str(seed))
    placed = rotation_about(table.get("rotate_axis", (0.0, 1.0, 0.0)),
                            float(table.get("rotate_deg", 0.0)))
    # the placement x -> R x + t becomes x -> R R_y(turn) x + t + R (dx, 0, dz): the packing
    # turns about its own (the box's) vertical axis and shifts in the plane of its floor, then
    # is placed as before; a box lying on the slope keeps its gap to the slope
    translate = np.asarray(table.get("translate", (0.0, 0.0, 0.0)), dtype=np.float64)
    translate = translate + placed @ [dx, 0.0, dz]
    q = quat.from_matrix(placed @ rotation_about((0.0, 1.0, 0.0), turn))
    sin_half = float(np.linalg.norm(q[1:]))
    axis = q[1:] / sin_half if sin_half > 0 else np.array([0.0, 1.0, 0.0])
    values = {"translate": [float(v) for v in translate],
              "rotate_axis": [float(v) for v in axis],
              "rotate_deg": math.degrees(2 * math.atan2(sin_half, float(q[0])))}
    if isinstance(state, str):
        return (f"bricks.state={_toml_value({'file': table['file'], **values})}",)
    if picked:
        values = {"file": table["file"], **values}
    return tuple(f"bricks.state.{k}={_toml_value(v)}" for k, v in values.items())


def _seeds(value) -> tuple:
    if not isinstance(value, list) or not value or not all(
            isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in value):
        raise SweepError(f"sweep.seeds is {value!r}; expected a non-empty list of integers >= 0")
    if len(set(value)) != len(value):
        raise SweepError(f"sweep.seeds is {value!r}; a seed appears twice")
    return tuple(value)


def _case_seeds(value, case, bases) -> dict:
    """A case's own seeds (``cases.<case>.seeds``): base -> tuple of seeds."""
    key = f"cases.{case}.seeds"
    if isinstance(value, list):
        value = dict.fromkeys(bases, value)
    if not isinstance(value, dict):
        raise SweepError(f"{key} is {value!r}; expected a list of seeds or a table "
                         "base = [seeds]")
    out = {}
    for b, seeds in value.items():
        if b not in bases:
            raise SweepError(f"{key} names base {b!r}; expected one of "
                             f"{', '.join(repr(x) for x in bases)}")
        try:
            out[b] = _seeds(seeds)
        except SweepError as exc:
            raise SweepError(str(exc).replace("sweep.seeds", f"{key}.{b}")) from None
    return out


def _ordered(runs: list, order, names) -> list:
    """``runs`` with those named in ``order`` (sweep.order) first, in its order."""
    if not isinstance(order, list) or not all(isinstance(x, str) for x in order):
        raise SweepError(f"sweep.order is {order!r}; expected a list of run names")
    unknown = [x for x in order if x not in names]
    if unknown:
        raise SweepError(f"sweep.order names {unknown[0]!r}, which is no run of the sweep; "
                         f"expected names such as {', '.join(list(names)[:3])}")
    if len(set(order)) != len(order):
        twice = next(x for x in order if order.count(x) > 1)
        raise SweepError(f"sweep.order names {twice!r} twice")
    first = {name: k for k, name in enumerate(order)}
    return sorted(runs, key=lambda r: first.get(r.name, len(first)))


def load_sweep(source, check_scenarios: bool = True) -> Sweep:
    """Read and check a sweep file.

    Parameters
    ----------
    source : str, pathlib.Path or dict
        The sweep TOML file (or its parsed dict; relative scenario paths are then taken from
        the current folder).
    check_scenarios : bool
        Load every run's scenario (with its overrides) now, so that a bad key is reported
        before anything runs.

    Returns
    -------
    Sweep

    Examples
    --------
    >>> sw = load_sweep({"sweep": {"base": "s.toml"},
    ...                  "cases": {"a": {}, "b": {"set": ["contact.brick_brick.mu=0.3"]}}},
    ...                 check_scenarios=False)
    >>> [(r.name, r.overrides) for r in sw.runs]
    [('a', ()), ('b', ('contact.brick_brick.mu=0.3',))]
    >>> sw = load_sweep({"sweep": {"base": "s.toml", "order": ["b"]},
    ...                  "cases": {"a": {}, "b": {}}}, check_scenarios=False)
    >>> [r.name for r in sw.runs]
    ['b', 'a']

    Raises
    ------
    SweepError
        A malformed file, naming the key: an unknown key, a bad ``set``, ``seeds`` or
        ``order``, a seed given twice, two runs of one name, a missing scenario.
    """
    if isinstance(source, dict):
        data, root, name, where = source, pathlib.Path.cwd(), "sweep", "sweep"
    else:
        p = pathlib.Path(source)
        try:
            data = tomllib.loads(p.read_text())
        except OSError as exc:
            raise SweepError(f"cannot read sweep file {p}: {exc.strerror}") from None
        except tomllib.TOMLDecodeError as exc:
            raise SweepError(f"{p} is not valid TOML: {exc}") from None
        root, name, where = p.resolve().parent, p.stem, str(p)
    for k in data:
        if k not in ("name", "description", "sweep", "cases"):
            raise SweepError(f"sweep key {k} is unknown; expected name, description, sweep, "
                             "cases")
    name = data.get("name", name)
    sw = data.get("sweep")
    if not isinstance(sw, dict):
        raise SweepError(f"{where} has no [sweep] table; expected one naming base or bases")
    for k in sw:
        if k not in ("base", "bases", "set", "scale", "seeds", "order"):
            raise SweepError(f"sweep key sweep.{k} is unknown; expected base, bases, set, scale, "
                             "seeds, order")
    if ("base" in sw) == ("bases" in sw):
        raise SweepError("sweep needs exactly one of sweep.base or sweep.bases")
    if "base" in sw:
        if not isinstance(sw["base"], str):
            raise SweepError(f"sweep.base is {sw['base']!r}; expected a scenario file name")
        bases = {"": sw["base"]}
    else:
        bases = sw["bases"]
        if not isinstance(bases, dict) or not bases or not all(
                isinstance(v, str) for v in bases.values()):
            raise SweepError("sweep.bases is not a table of name = \"scenario.toml\"")
        for b in bases:
            _safe_name(b, "sweep.bases key")
    common = _strings(sw.get("set", []), "sweep.set")
    seeds = _seeds(sw["seeds"]) if "seeds" in sw else (None,)
    cases = data.get("cases")
    if not isinstance(cases, dict) or not cases:
        raise SweepError(f"{where} has no [cases.<name>] tables; expected at least one case")
    runs = []
    for case, spec in cases.items():
        _safe_name(case, "case name")
        if not isinstance(spec, dict) or any(k not in ("set", "seeds") for k in spec):
            raise SweepError(f"cases.{case} may hold only set = [...] and seeds; got {spec!r}")
        over = _strings(spec.get("set", []), f"cases.{case}.set")
        own = _case_seeds(spec["seeds"], case, bases) if "seeds" in spec else {}
        for b, file in bases.items():
            path = pathlib.Path(file)
            path = path if path.is_absolute() else root / path
            run = f"{case}-{b}" if b else case
            extra_seeds = own.get(b, ())
            twice = set(extra_seeds) & set(seeds)
            if twice:
                raise SweepError(f"cases.{case}.seeds gives seed {min(twice)} on "
                                 f"{b or 'the base'}, which sweep.seeds already runs")
            for seed in (*seeds, *extra_seeds):
                extra = ()
                if seed is not None:
                    if not path.exists():
                        raise SweepError(f"run {run}: scenario {path} does not exist")
                    extra = seed_overrides(path, seed, common + over)
                runs.append(RunSpec(name=run if seed is None else f"{run}-seed{seed}",
                                    case=case, base=b, scenario=str(path),
                                    overrides=common + over + extra, seed=seed))
    names = [r.name for r in runs]
    if len(set(names)) != len(names):
        raise SweepError("two runs of the sweep have the same name; rename a case or a base")
    if "order" in sw:
        runs = _ordered(runs, sw["order"], dict.fromkeys(names))
    if check_scenarios:
        from flowpost.engine.run.scenario import load_scenario

        for r in runs:
            if not pathlib.Path(r.scenario).exists():
                raise SweepError(f"run {r.name}: scenario {r.scenario} does not exist")
            try:
                load_scenario(r.scenario, overrides=r.overrides)
            except ValueError as exc:
                raise SweepError(f"run {r.name}: {exc}") from None
    return Sweep(name=name, runs=tuple(runs), path=where)
