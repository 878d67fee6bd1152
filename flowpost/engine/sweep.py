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
``LocalCluster`` by default, or an existing scheduler) which calls :func:`flowpost.engine.simulate` and
writes ``DIR/<run>.h5``; ``DIR/sweep.json`` records every run's status, and is rewritten as runs
finish. A run that fails is recorded with its error and does not stop the others.

``DIR/results.json`` (:data:`RESULTS_NAME`) holds one *row* per finished or failed run, written
(atomically: a temporary file, then ``os.replace``) as soon as the run ends: its ``name``,
``case``, ``base``, ``seed``, ``status`` (``done``, ``failed``), ``error``, ``wall_s``,
``engine_version`` and, when :func:`run_sweep` is given a ``metrics`` function (``flowpost
sweep`` gives :func:`flowpost.sensitivity.run_row`), what that function returns for the run
file: it is called on the worker right after the run, so the row costs no second pass. The
engine never imports the analysis (DESIGN.md section 1): the function is handed to it.

Running the sweep again skips the runs that have a ``done`` row (made by the same metrics
function), measures without re-running those whose simulation finished but whose row is missing
or was made by another function, resumes the unfinished ones from their checkpoint
(``<run>.h5.checkpoint.npz``), and restarts those that have none and the failed ones. To redo a
run, delete its row. :func:`sweep_status` tells which runs are done, running, failed and left
without running anything (``flowpost sweep --status``).
"""

from __future__ import annotations

import json
import logging
import math
import os
import pathlib
import time
import tomllib
from dataclasses import dataclass
from typing import NamedTuple

from flowpost.cpus import available_cpus

from .threads import default_threads, set_threads

__all__ = ["RunSpec", "Sweep", "RunState", "load_sweep", "run_sweep", "sweep_status",
           "read_results", "seed_overrides", "SweepError", "INDEX_NAME", "RESULTS_NAME",
           "SEED_SHIFT", "SEED_TURN_DEG"]

logger = logging.getLogger(__name__)

INDEX_NAME = "sweep.json"
RESULTS_NAME = "results.json"
"""The sweep's rows, one per finished or failed run, in its folder."""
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
            run = f"{case}-{b}" if b else case
            for seed in seeds:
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


def _function_name(fn) -> str | None:
    """``module.qualname`` of a metrics function (what a row records it was made by)."""
    import functools

    if fn is None:
        return None
    if isinstance(fn, functools.partial):      # the same function with other arguments
        args = [repr(a) for a in fn.args] + [f"{k}={v!r}" for k, v in fn.keywords.items()]
        return f"{_function_name(fn.func)}({', '.join(args)})"
    return f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', type(fn).__name__)}"


def _run_one(spec: RunSpec, out_dir: str, resume: bool, threads: int, metrics=None,
             simulate_run: bool = True) -> dict:
    t0 = time.perf_counter()
    out = pathlib.Path(out_dir) / f"{spec.name}.h5"
    record = {"name": spec.name, "case": spec.case, "base": spec.base, "seed": spec.seed,
              "scenario": spec.scenario, "overrides": list(spec.overrides),
              "output": out.name, "resumed": bool(resume)}
    try:
        if simulate_run:
            set_threads(max(1, threads))
            from .scenario import load_scenario
            from .simulate import simulate

            sc = load_scenario(spec.scenario, overrides=spec.overrides)
            simulate(sc, out, progress=False, resume=resume, overwrite=True)
        record.update(status="done", error=None, simulated=True)
    except Exception as exc:  # a failed run is reported, not raised: the others go on
        record.update(status="failed", error=f"{type(exc).__name__}: {exc}", simulated=False)
    record["wall_s"] = round(time.perf_counter() - t0, 3)
    if record["simulated"]:
        # a resumed run's time is all its stretches', which the run file keeps (None: a run
        # resumed from a checkpoint older than that attribute, whose earlier time is unknown)
        from .simulate import run_wall_time

        total = run_wall_time(out)
        record["wall_s"] = None if total is None or not math.isfinite(total) else round(total, 3)
    if record["simulated"] and metrics is not None:
        t1 = time.perf_counter()
        try:
            record["row"] = dict(metrics(str(out)))
        except Exception as exc:  # the run is kept; its row says why it has no metrics
            record.update(status="failed",
                          error=f"measuring {out.name} failed: {type(exc).__name__}: {exc}")
        record["measure_s"] = round(time.perf_counter() - t1, 3)
    return record


# -------------------------------------------------------------------------------------------
# Index and results


def _read_json(p: pathlib.Path, what: str) -> dict:
    if not p.exists():
        return {}
    try:
        data = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise SweepError(f"{p} is not a {what} ({exc}); move it away to start afresh") \
            from None
    if not isinstance(data, dict):
        raise SweepError(f"{p} is not a {what} (not a JSON object); move it away to start "
                         "afresh")
    return data


def _read_index(out_dir: pathlib.Path) -> dict:
    return _read_json(out_dir / INDEX_NAME, "sweep index")


def read_results(out_dir) -> dict:
    """The rows of ``DIR/results.json`` by run name (``{}`` when there is none).

    Raises
    ------
    SweepError
        The file is there but is not a sweep's results.
    """
    p = pathlib.Path(out_dir) / RESULTS_NAME
    rows = _read_json(p, "sweep's results file").get("rows", [])
    if not isinstance(rows, list) or not all(isinstance(r, dict) and "name" in r for r in rows):
        raise SweepError(f"{p} has no list of rows with names; move it away to start afresh")
    return {r["name"]: r for r in rows}


def _write_json(p: pathlib.Path, data: dict) -> None:
    """Write ``data`` to ``p`` atomically: a reader sees the old file or the new one, never a
    part (NaN and infinities are written as null)."""
    def plain(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [plain(x) for x in v]
        return v

    tmp = p.with_name(f"{p.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(plain(data), indent=1, allow_nan=False))
    os.replace(tmp, p)


def _write_index(out_dir: pathlib.Path, index: dict) -> None:
    _write_json(out_dir / INDEX_NAME, index)


def _write_results(out_dir: pathlib.Path, sweep: Sweep, rows: dict, metrics_name) -> None:
    ordered = [rows[r.name] for r in sweep.runs if r.name in rows]
    _write_json(out_dir / RESULTS_NAME, {"name": sweep.name, "sweep": sweep.path,
                                         "metrics": metrics_name, "rows": ordered})


def _row(record: dict, metrics_name, previous_wall=None) -> dict:
    """A run's row: who it is, its status, its metrics, then the bookkeeping."""
    from flowpost.version import __version__

    row = {k: record.get(k) for k in ("name", "case", "base", "seed", "status", "error")}
    row.update(record.get("row", {}))
    row.setdefault("engine_version", __version__)
    row["wall_s"] = previous_wall if previous_wall is not None else record.get("wall_s")
    row.update(output=record.get("output"), scenario=record.get("scenario"),
               overrides=list(record.get("overrides", [])),
               resumed=bool(record.get("resumed", False)), metrics=metrics_name,
               finished=time.strftime("%Y-%m-%dT%H:%M:%S%z"))
    return row


def _same(spec: RunSpec, entry: dict | None) -> bool:
    return (entry is not None and entry.get("scenario") == spec.scenario
            and list(entry.get("overrides", [])) == list(spec.overrides))


def _plan(spec: RunSpec, previous: dict | None, out_dir: pathlib.Path, row=None,
          metrics_name=None):
    """'skip', 'measure', 'resume' or 'start' for one run, given its index entry and its row
    from the last sweep."""
    import numpy as np

    from .scenario import load_scenario
    from .simulate import checkpoint_path

    out = out_dir / f"{spec.name}.h5"
    if (_same(spec, row) and row.get("status") == "done"
            and (metrics_name is None or row.get("metrics") == metrics_name)):
        return "skip"
    simulated = ((_same(spec, previous)
                  and previous.get("simulated", previous.get("status") == "done"))
                 or (_same(spec, row) and row.get("status") == "done"))
    if simulated and out.exists():
        return "measure" if metrics_name is not None else "skip"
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
              progress: bool = False, client=None, metrics=None) -> dict:
    """Run every run of a sweep as a Dask task.

    Parameters
    ----------
    sweep : Sweep or path
        A :class:`Sweep` or a sweep TOML file.
    out_dir : path
        Folder of the run files, of ``sweep.json`` and of ``results.json``.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); its workers must see
        ``out_dir`` and the scenario files at the same paths. Default: a ``LocalCluster``.
    workers : int, optional
        Worker processes of the ``LocalCluster`` (default: one per two CPUs, at least one).
        Each runs the engine on its share of the CPUs (:func:`flowpost.engine.threads.default_threads`;
        one thread on a remote cluster).
    progress : bool
        Log a line per finished run (INFO on the ``flowpost.engine.sweep`` logger; ``flowpost sweep``
        prints them).
    client : dask.distributed.Client, optional
        Use this client (its cluster is left running).
    metrics : callable, optional
        ``metrics(run_file: str) -> dict``, called on the worker as soon as a run is written;
        its keys join the run's row in ``results.json``. It must be picklable (a module-level
        function, e.g. :func:`flowpost.sensitivity.run_row`). If it raises, the run file is
        kept and the row is ``failed`` with the error (the next sweep only measures it again).

    Returns
    -------
    dict
        The index written to ``sweep.json``: ``{"name", "runs": {run: record}}``, each record
        with ``status`` (``done``, ``failed``), ``action`` (``skipped``, ``measured``,
        ``resumed``, ``started``), ``error``, ``output``, ``wall_s``.
    """
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    out_dir = pathlib.Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    old = _read_index(out_dir).get("runs", {})
    rows = read_results(out_dir)
    metrics_name = _function_name(metrics)
    index = {"name": sweep.name, "sweep": sweep.path, "runs": {}}
    todo = []
    for spec in sweep.runs:
        previous, row = old.get(spec.name), rows.get(spec.name)
        action = _plan(spec, previous, out_dir, row, metrics_name)
        if action == "skip":
            rec = dict(previous) if _same(spec, previous) else {
                k: row.get(k) for k in ("name", "case", "base", "seed", "scenario", "overrides",
                                        "output", "status", "error", "wall_s")}
            rec.update(status="done", error=None, simulated=True, action="skipped")
            if not _same(spec, row) or row.get("status") != "done":
                rows[spec.name] = _row(rec, metrics_name)    # an index from before the rows
        else:
            rec = {"name": spec.name, "case": spec.case, "base": spec.base, "seed": spec.seed,
                   "scenario": spec.scenario, "overrides": list(spec.overrides),
                   "output": f"{spec.name}.h5", "status": "running", "error": None,
                   "action": {"resume": "resumed", "measure": "measured"}.get(action,
                                                                              "started")}
            if action == "measure":
                rec["wall_s"] = (previous or {}).get("wall_s", (row or {}).get("wall_s"))
            todo.append((spec, action))
        index["runs"][spec.name] = rec
    rows = {k: v for k, v in rows.items() if k in index["runs"]}
    _write_index(out_dir, index)
    _write_results(out_dir, sweep, rows, metrics_name)
    if not todo:
        return index

    from dask.distributed import Client, LocalCluster, as_completed

    own_cluster = None
    if client is None:
        if scheduler is not None:
            client = Client(scheduler)
        else:
            n = workers if workers is not None else max(1, available_cpus() // 2)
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
        threads = max(1, default_threads() // nworkers) if own_cluster is not None else 1
        # in the sweep's order (Dask runs the higher priority first)
        futures = {client.submit(_run_one, spec, str(out_dir), action == "resume", threads,
                                 metrics, action != "measure", pure=False,
                                 priority=len(todo) - k,
                                 key=f"run-{sweep.name}-{spec.name}-{time.time_ns()}"): spec
                   for k, (spec, action) in enumerate(todo)}
        for fut in as_completed(list(futures)):
            spec = futures[fut]
            entry = index["runs"][spec.name]
            try:
                rec = fut.result()
            except Exception as exc:  # the worker died: report, go on
                rec = {"name": spec.name, "status": "failed", "simulated": False,
                       "error": f"{type(exc).__name__}: {exc}"}
            action = entry["action"]
            wall = entry.get("wall_s") if action == "measured" else None
            measured = rec.pop("row", {})
            entry.update(rec)
            entry["action"] = action
            if wall is not None:
                entry["measure_s"], entry["wall_s"] = rec.get("wall_s"), wall
            rows[spec.name] = _row({**entry, "row": measured}, metrics_name, previous_wall=wall)
            _write_results(out_dir, sweep, rows, metrics_name)
            _write_index(out_dir, index)
            if progress:
                msg = entry["status"] if entry["error"] is None else f"failed: {entry['error']}"
                logger.info("%s: %s %s, %s", sweep.name, spec.name, action, msg)
    finally:
        if owns_client:
            client.close()
        if own_cluster is not None:
            own_cluster.close()
    return index


# -------------------------------------------------------------------------------------------
# Where a sweep stands


class RunState(NamedTuple):
    """Where one run of a sweep stands: ``state`` is ``done``, ``running``, ``failed`` or
    ``left``; ``note`` says more (the error, the checkpoint, the lock's process)."""

    name: str
    state: str
    note: str


def _lock_note(lock: pathlib.Path) -> tuple[bool, str]:
    """(a live process holds it here, a note) for a run file's lock ``<run>.h5.lock``."""
    try:
        pid = int(lock.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return False, "a lock file without a PID"
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False, f"lock of PID {pid}, not running on this machine"
    except PermissionError:
        pass
    return True, f"being written by PID {pid}"


def _checkpoint_note(ckpt: pathlib.Path) -> str:
    import numpy as np

    try:
        with np.load(ckpt) as d:
            return f"checkpoint after {int(d['frames'])} frames"
    except (OSError, ValueError, KeyError):
        return "a checkpoint that cannot be read"


def sweep_status(sweep, out_dir) -> list[RunState]:
    """Which runs of a sweep are done, running, failed and left, from its folder; runs nothing.

    - ``done``: a ``done`` row in ``results.json`` (or, in a folder from before the rows, the
      index's ``done`` with the run file there);
    - ``failed``: a ``failed`` row, and no live process writing the run again;
    - ``running``: no row, and a checkpoint or a lock file (``<run>.h5.lock``, which a killed
      run leaves behind): the note says whether a process on this machine holds it, or the run
      was interrupted (the next sweep resumes it from its checkpoint, or restarts it);
    - ``left``: nothing yet.

    Parameters
    ----------
    sweep : Sweep or path
    out_dir : path

    Returns
    -------
    list of RunState
        In the sweep's order.
    """
    from .simulate import checkpoint_path

    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep, check_scenarios=False)
    out_dir = pathlib.Path(out_dir)
    index = _read_index(out_dir).get("runs", {}) if out_dir.is_dir() else {}
    rows = read_results(out_dir) if out_dir.is_dir() else {}
    states = []
    for spec in sweep.runs:
        out = out_dir / f"{spec.name}.h5"
        row, entry = rows.get(spec.name), index.get(spec.name)
        row = row if _same(spec, row) else None
        lock = pathlib.Path(str(out) + ".lock")
        alive, lock_text = _lock_note(lock) if lock.exists() else (False, "")
        ckpt = checkpoint_path(out)
        if row is not None and row.get("status") == "done":
            wall = row.get("wall_s")
            states.append(RunState(spec.name, "done",
                                   f"{wall:.0f} s" if isinstance(wall, int | float) else ""))
        elif row is None and _same(spec, entry) and entry.get("status") == "done" \
                and out.exists():
            states.append(RunState(spec.name, "done", "no row yet (the next sweep measures it)"))
        elif row is not None and row.get("status") == "failed" and not alive:
            states.append(RunState(spec.name, "failed", str(row.get("error"))))
        elif alive or lock.exists() or (out.exists() and ckpt.exists()):
            notes = [lock_text] if lock_text else []
            if ckpt.exists():
                notes.append(_checkpoint_note(ckpt))
            if not alive:
                notes.append("interrupted: the next sweep " + (
                    "resumes it" if ckpt.exists() else "restarts it"))
            states.append(RunState(spec.name, "running", "; ".join(notes)))
        else:
            states.append(RunState(spec.name, "left", ""))
    return states
