"""Parameter sweeps on Dask: many scenarios, one run file each, skip and resume (paper Sect. 5).

The sweep file, its cases and seeds and the runs they make, are :mod:`flowpost.engine.sweep_file`'s
(:func:`load_sweep`; its names are importable from here too).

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
engine never imports the analysis (docs/architecture.md): the function is handed to it.

Running the sweep again skips the runs that have a ``done`` row (made by the same metrics
function), measures without re-running those whose simulation finished but whose row is missing
or was made by another function (and a finished run file of the run's very scenario that the
sweep did not make, :func:`finished_run`: ``flowpost simulate`` into the sweep's folder),
resumes the unfinished ones from their checkpoint (``<run>.h5.checkpoint.npz``), and restarts
those that have none and the failed ones. To redo a run, delete its row. :func:`sweep_status`
tells which runs are done, running, failed and left without running anything (``flowpost sweep
--status``).
"""

from __future__ import annotations

import json
import logging
import math
import os
import pathlib
import time
from typing import NamedTuple

from flowpost.core.cpus import available_cpus

from .sweep_file import SEED_SHIFT, SEED_TURN_DEG, RunSpec, Sweep, SweepError, load_sweep, seed_overrides
from .threads import default_threads, set_threads

__all__ = ["RunSpec", "Sweep", "RunState", "load_sweep", "run_sweep", "sweep_status",
           "finished_run",
           "read_results", "seed_overrides", "SweepError", "INDEX_NAME", "RESULTS_NAME",
           "SEED_SHIFT", "SEED_TURN_DEG"]

logger = logging.getLogger(__name__)


INDEX_NAME = "sweep.json"
RESULTS_NAME = "results.json"
"""The sweep's rows, one per finished or failed run, in its folder."""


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
             simulate_run: bool = True, adaptive: bool = False) -> dict:
    t0 = time.perf_counter()
    out = pathlib.Path(out_dir) / f"{spec.name}.h5"
    record = {"name": spec.name, "case": spec.case, "base": spec.base, "seed": spec.seed,
              "scenario": spec.scenario, "overrides": list(spec.overrides),
              "output": out.name, "resumed": bool(resume)}
    try:
        if simulate_run:
            # a worker's share, when the user gave no --threads, adapts as the default of one
            # run does (flowpost.engine.threads.ThreadGovernor): side by side the workers'
            # engines fall back to one thread while the machine is oversubscribed
            set_threads(max(1, threads), adaptive=adaptive and threads > 1)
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
    from flowpost.core.version import __version__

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


def finished_run(spec: RunSpec, out) -> bool:
    """Whether the file ``out`` holds a whole run of ``spec``, however it was made (a sweep's
    or ``flowpost simulate``'s of the same scenario): its scenario text is the one ``spec``
    gives (overrides included), and it ended: its ``finished`` attribute says so
    (:func:`flowpost.engine.simulate.run_finished`), or, in a file written before that
    attribute existed, it records its wall time (the ``wall_s`` attribute, set when a run
    ends or is stopped) and ends where the engine ends a run: at the frame of ``time.t_max``,
    or at the first frame at which the stop rule holds
    (:class:`flowpost.engine.simulate.StopRule` replayed on the file's kinetic energies).
    False for anything else, and for a file that cannot be read (one a killed writer left
    open).
    """
    import math as _math

    import numpy as np

    from flowpost.io import open_run

    from .scenario import load_scenario
    from .simulate import StopRule, run_finished, run_wall_time

    out = pathlib.Path(out)
    try:
        if not out.exists():
            return False
        ended = run_finished(out)
        if ended is None and run_wall_time(out) is None:
            return False
        sc = load_scenario(spec.scenario, overrides=spec.overrides)
        with open_run(out) as run:
            if run.scenario != sc.toml:
                return False
            if ended is not None:
                return True
            time_ = np.asarray(run.time, dtype=np.float64)
            energy = run.energy
            kinetic = [k for k in energy.data_vars if str(k).startswith("kinetic")]
            ek = (sum(np.asarray(energy[k].values, dtype=np.float64) for k in kinetic)
                  if kinetic else None)
    except Exception:           # unreadable, another format, a scenario that fails: not it
        return False
    n_max = int(_math.floor(sc.time.t_max / sc.output.interval + 1e-9))
    if len(time_) == n_max + 1:
        return True                                  # ran to t_max
    if ek is None or len(time_) < 2:
        return False
    rule = StopRule(sc.time)
    # the engine asks the rule after every frame but the first
    done = [rule(float(t), float(e)) for t, e in zip(time_[1:], ek[1:], strict=True)]
    return bool(done[-1]) and not any(done[:-1])


def _plan(spec: RunSpec, previous: dict | None, out_dir: pathlib.Path, row=None,
          metrics_name=None):
    """'skip', 'measure', 'resume' or 'start' for one run, given its index entry and its row
    from the last sweep. A finished run file that neither records (a run made outside the
    sweep, e.g. by ``flowpost simulate`` into the sweep's folder, or a sweep's whose index was
    lost) is measured, not run again (:func:`finished_run`)."""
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
    if finished_run(spec, out):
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
              progress: bool = False, client=None, metrics=None,
              threads: int | None = None) -> dict:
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
    threads : int, optional
        Engine threads of each run (:func:`flowpost.engine.threads.set_threads`); default each
        worker's share of the CPUs on the ``LocalCluster`` (``default_threads() // workers``,
        at least one), adaptive (:class:`flowpost.engine.threads.ThreadGovernor`: on one thread
        while two would be slower, as beside other work); one on a remote cluster. An explicit
        count is fixed.

    Returns
    -------
    dict
        The index written to ``sweep.json``: ``{"name", "runs": {run: record}}``, each record
        with ``status`` (``done``, ``failed``), ``action`` (``skipped``, ``measured``,
        ``resumed``, ``started``), ``error``, ``output``, ``wall_s``.
    """
    if threads is not None and (isinstance(threads, bool) or int(threads) != threads
                                or threads < 1):
        raise ValueError(f"threads is {threads!r}; expected an integer >= 1")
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
                if rec["wall_s"] is None:            # a run made outside the sweep: its own
                    from .simulate import run_wall_time

                    rec["wall_s"] = run_wall_time(out_dir / f"{spec.name}.h5")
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
        adaptive = threads is None
        if threads is None:
            threads = max(1, default_threads() // nworkers) if own_cluster is not None else 1
        # in the sweep's order (Dask runs the higher priority first)
        futures = {client.submit(_run_one, spec, str(out_dir), action == "resume", threads,
                                 metrics, action != "measure", adaptive, pure=False,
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
      index's ``done`` with the run file there; or a finished run file of the run's scenario
      that the sweep did not make, :func:`finished_run`);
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
        elif row is None and not alive and out.exists() and finished_run(spec, out):
            states.append(RunState(spec.name, "done", "a finished run file the sweep did not "
                                                      "make, no row yet (the next sweep "
                                                      "measures it)"))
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
