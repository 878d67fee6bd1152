"""Parameter sweeps on Dask: many scenarios, one run file each, skip and resume (paper Sect. 5).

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

:func:`run_sweep` sends each run to a Dask cluster as one task (a ``dask.distributed``
``LocalCluster`` by default, or an existing scheduler) which calls :func:`engine.simulate` and
writes ``DIR/<run>.h5``; ``DIR/sweep.json`` records every run's status, and is rewritten as runs
finish. A run that fails is recorded with its error and does not stop the others. Running the
sweep again skips the runs recorded as done (their file still there), resumes the unfinished
ones from their checkpoint (``<run>.h5.checkpoint.npz``), and restarts those that have none.
"""

from __future__ import annotations

import json
import logging
import os
import pathlib
import time
import tomllib
from dataclasses import dataclass

from .threads import idle_cpus, set_threads

__all__ = ["RunSpec", "Sweep", "load_sweep", "run_sweep", "seed_overrides", "SweepError",
           "INDEX_NAME", "SEED_SHIFT", "SEED_TURN_DEG"]

logger = logging.getLogger(__name__)

INDEX_NAME = "sweep.json"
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

    from flowpost import quaternion as quat

    from .scenario import apply_overrides
    from .state import rotation_about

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
        if k not in ("base", "bases", "set", "scale", "seeds"):
            raise SweepError(f"sweep key sweep.{k} is unknown; expected base, bases, set, scale, "
                             "seeds")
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
        if not isinstance(spec, dict) or any(k != "set" for k in spec):
            raise SweepError(f"cases.{case} may hold only set = [...]; got {spec!r}")
        over = _strings(spec.get("set", []), f"cases.{case}.set")
        for b, file in bases.items():
            path = pathlib.Path(file)
            path = path if path.is_absolute() else root / path
            name = f"{case}-{b}" if b else case
            for seed in seeds:
                extra = ()
                if seed is not None:
                    if not path.exists():
                        raise SweepError(f"run {name}: scenario {path} does not exist")
                    extra = seed_overrides(path, seed, common + over)
                runs.append(RunSpec(name=name if seed is None else f"{name}-seed{seed}",
                                    case=case, base=b, scenario=str(path),
                                    overrides=common + over + extra, seed=seed))
    names = [r.name for r in runs]
    if len(set(names)) != len(names):
        raise SweepError("two runs of the sweep have the same name; rename a case or a base")
    if check_scenarios:
        from .scenario import load_scenario

        for r in runs:
            if not pathlib.Path(r.scenario).exists():
                raise SweepError(f"run {r.name}: scenario {r.scenario} does not exist")
            try:
                load_scenario(r.scenario, overrides=r.overrides)
            except ValueError as exc:
                raise SweepError(f"run {r.name}: {exc}") from None
    return Sweep(name=name, runs=tuple(runs), path=where)


# -------------------------------------------------------------------------------------------
# One run (a Dask task: module-level, picklable, returns a record and never raises)


def _run_one(spec: RunSpec, out_dir: str, resume: bool, threads: int) -> dict:
    t0 = time.perf_counter()
    record = {"name": spec.name, "case": spec.case, "base": spec.base, "seed": spec.seed,
              "scenario": spec.scenario, "overrides": list(spec.overrides),
              "output": f"{spec.name}.h5", "resumed": bool(resume)}
    try:
        set_threads(max(1, threads))
        from .scenario import load_scenario
        from .simulate import simulate

        sc = load_scenario(spec.scenario, overrides=spec.overrides)
        out = pathlib.Path(out_dir) / record["output"]
        simulate(sc, out, progress=False, resume=resume, overwrite=True)
        record.update(status="done", error=None)
    except Exception as exc:  # a failed run is reported, not raised: the others go on
        record.update(status="failed", error=f"{type(exc).__name__}: {exc}")
    record["wall_s"] = round(time.perf_counter() - t0, 3)
    return record


# -------------------------------------------------------------------------------------------
# Index


def _read_index(out_dir: pathlib.Path) -> dict:
    p = out_dir / INDEX_NAME
    if not p.exists():
        return {}
    try:
        return json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise SweepError(f"{p} is not a sweep index ({exc}); move it away to start afresh") \
            from None


def _write_index(out_dir: pathlib.Path, index: dict) -> None:
    p = out_dir / INDEX_NAME
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(json.dumps(index, indent=1, sort_keys=True))
    os.replace(tmp, p)


def _plan(spec: RunSpec, previous: dict | None, out_dir: pathlib.Path):
    """'skip', 'resume' or 'start' for one run, given the index entry of the last sweep."""
    import numpy as np

    from .scenario import load_scenario
    from .simulate import checkpoint_path

    out = out_dir / f"{spec.name}.h5"
    same = (previous is not None and previous.get("scenario") == spec.scenario
            and list(previous.get("overrides", [])) == list(spec.overrides))
    if same and previous.get("status") == "done" and out.exists():
        return "skip"
    ckpt = checkpoint_path(out)
    if out.exists() and ckpt.exists():
        # Resume only a checkpoint of this very scenario (a changed sweep starts afresh).
        try:
            with np.load(ckpt) as d:
                toml = str(d["toml"])
            if toml == load_scenario(spec.scenario, overrides=spec.overrides).toml:
                return "resume"
        except (OSError, ValueError, KeyError):
            pass
    return "start"


def run_sweep(sweep, out_dir, scheduler: str | None = None, workers: int | None = None,
              progress: bool = False, client=None) -> dict:
    """Run every run of a sweep as a Dask task.

    Parameters
    ----------
    sweep : Sweep or path
        A :class:`Sweep` or a sweep TOML file.
    out_dir : path
        Folder of the run files and of ``sweep.json``.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); its workers must see
        ``out_dir`` and the scenario files at the same paths. Default: a ``LocalCluster``.
    workers : int, optional
        Worker processes of the ``LocalCluster`` (default: one per two CPUs, at least one).
        Each runs the engine on its share of the idle CPUs (one thread on a remote cluster).
    progress : bool
        Log a line per finished run (INFO on the ``engine.sweep`` logger; ``flowpost sweep``
        prints them).
    client : dask.distributed.Client, optional
        Use this client (its cluster is left running).

    Returns
    -------
    dict
        The index written to ``sweep.json``: ``{"name", "runs": {run: record}}``, each record
        with ``status`` (``done``, ``failed``), ``action`` (``skipped``, ``resumed``,
        ``started``), ``error``, ``output``, ``wall_s``.
    """
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    out_dir = pathlib.Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    old = _read_index(out_dir).get("runs", {})
    index = {"name": sweep.name, "sweep": sweep.path, "runs": {}}
    todo = []
    for spec in sweep.runs:
        action = _plan(spec, old.get(spec.name), out_dir)
        if action == "skip":
            rec = dict(old[spec.name], action="skipped")
        else:
            rec = {"name": spec.name, "case": spec.case, "base": spec.base, "seed": spec.seed,
                   "scenario": spec.scenario, "overrides": list(spec.overrides),
                   "output": f"{spec.name}.h5", "status": "running", "error": None,
                   "action": "resumed" if action == "resume" else "started"}
            todo.append((spec, action == "resume"))
        index["runs"][spec.name] = rec
    _write_index(out_dir, index)
    if not todo:
        return index

    from dask.distributed import Client, LocalCluster, as_completed

    own_cluster = None
    if client is None:
        if scheduler is not None:
            client = Client(scheduler)
        else:
            n = workers if workers is not None else max(1, (os.cpu_count() or 2) // 2)
            if n < 1:
                raise ValueError(f"workers is {n}; expected at least 1")
            own_cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
            client = Client(own_cluster)
        owns_client = True
    else:
        owns_client = False
    try:
        nworkers = max(1, len(client.scheduler_info().get("workers", {})) or 1)
        threads = max(1, idle_cpus() // nworkers) if own_cluster is not None else 1
        futures = [client.submit(_run_one, spec, str(out_dir), resume, threads, pure=False,
                                 key=f"run-{sweep.name}-{spec.name}-{time.time_ns()}")
                   for spec, resume in todo]
        for fut in as_completed(futures):
            try:
                rec = fut.result()
            except Exception as exc:  # the worker died: report, go on
                rec = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
                name = next(s.name for (s, _), f in zip(todo, futures, strict=True) if f is fut)
                rec["name"] = name
            entry = index["runs"][rec["name"]]
            action = entry["action"]
            entry.update(rec)
            entry["action"] = action
            _write_index(out_dir, index)
            if progress:
                msg = entry["status"] if entry["error"] is None else f"failed: {entry['error']}"
                logger.info("%s: %s %s, %s", sweep.name, rec["name"], action, msg)
    finally:
        if owns_client:
            client.close()
        if own_cluster is not None:
            own_cluster.close()
    return index
