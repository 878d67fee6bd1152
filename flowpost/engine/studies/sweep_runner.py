"""Parameter sweeps on Dask: many scenarios, one run file each, skip and resume (paper Sect. 5).

The sweep file, its cases and seeds and the runs they make, are
:mod:`flowpost.engine.studies.sweep_spec`'s (:func:`load_sweep`); the sweep's folder, its index,
rows and finished run files, :mod:`flowpost.engine.studies.sweep_folder`'s; where a sweep stands,
:mod:`flowpost.engine.studies.sweep_state`'s (their names are importable from here too). This
module runs the sweep.

:func:`run_sweep` sends each run to a Dask cluster as one task (a ``dask.distributed``
``LocalCluster`` by default, or an existing scheduler) which calls :func:`flowpost.engine.simulate`
and writes ``DIR/<run>.h5``; ``DIR/sweep.json`` records every run's status, and is rewritten as runs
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

import logging
import math
import pathlib
import time

from flowpost.core.cpus import available_cpus
from flowpost.engine.dem.threads import default_threads, set_threads

from .sweep_folder import (
    INDEX_NAME,
    RESULTS_NAME,
    finished_run,
    read_index,
    read_results,
    result_row,
    same_run,
    write_index,
    write_results,
)
from .sweep_spec import SEED_SHIFT, SEED_TURN_DEG, RunSpec, Sweep, SweepError, load_sweep, seed_overrides
from .sweep_state import RunState, sweep_status

__all__ = ["RunSpec", "Sweep", "RunState", "load_sweep", "run_sweep", "sweep_status",
           "finished_run",
           "read_results", "seed_overrides", "SweepError", "INDEX_NAME", "RESULTS_NAME",
           "SEED_SHIFT", "SEED_TURN_DEG"]

logger = logging.getLogger(__name__)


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
            # run does (flowpost.engine.dem.threads.ThreadGovernor): side by side the workers'
            # engines fall back to one thread while the machine is oversubscribed
            set_threads(max(1, threads), adaptive=adaptive and threads > 1)
            from flowpost.engine.run.scenario import load_scenario
            from flowpost.engine.run.simulate import simulate

            sc = load_scenario(spec.scenario, overrides=spec.overrides)
            simulate(sc, out, progress=False, resume=resume, overwrite=True)
        record.update(status="done", error=None, simulated=True)
    except Exception as exc:  # a failed run is reported, not raised: the others go on
        record.update(status="failed", error=f"{type(exc).__name__}: {exc}", simulated=False)
    record["wall_s"] = round(time.perf_counter() - t0, 3)
    if record["simulated"]:
        # a resumed run's time is all its stretches', which the run file keeps (None: a run
        # resumed from a checkpoint older than that attribute, whose earlier time is unknown)
        from flowpost.engine.run.simulate import run_wall_time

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


def _plan(spec: RunSpec, previous: dict | None, out_dir: pathlib.Path, row=None,
          metrics_name=None):
    """'skip', 'measure', 'resume' or 'start' for one run, given its index entry and its row
    from the last sweep. A finished run file that neither records (a run made outside the
    sweep, e.g. by ``flowpost simulate`` into the sweep's folder, or a sweep's whose index was
    lost) is measured, not run again (:func:`finished_run`)."""
    import numpy as np

    from flowpost.engine.run.scenario import load_scenario
    from flowpost.engine.run.simulate import checkpoint_path

    out = out_dir / f"{spec.name}.h5"
    if (same_run(spec, row) and row.get("status") == "done"
            and (metrics_name is None or row.get("metrics") == metrics_name)):
        return "skip"
    simulated = ((same_run(spec, previous)
                  and previous.get("simulated", previous.get("status") == "done"))
                 or (same_run(spec, row) and row.get("status") == "done"))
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



def local_cluster(workers: int):
    """The sweep's own ``LocalCluster``: ``workers`` processes of one Dask thread each, no
    dashboard, and no heartbeat deadline (``distributed.scheduler.worker-ttl``). A worker
    whose process is stopped (``kill -STOP``, a suspended laptop) misses its heartbeats; with the
    default deadline of 5 minutes the scheduler then restarts it, and its run loses the steps
    since its last checkpoint. A worker process that dies is seen by its nanny without it."""
    import dask
    from dask.distributed import LocalCluster

    with dask.config.set({"distributed.scheduler.worker-ttl": None}):
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                            dashboard_address=None)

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
        Each runs the engine on its share of the CPUs (:func:`flowpost.engine.dem.threads.default_threads`;
        one thread on a remote cluster).
    progress : bool
        Log a line per finished run (INFO on the ``flowpost.engine.studies.sweep_runner``
        logger; ``flowpost sweep`` prints them).
    client : dask.distributed.Client, optional
        Use this client (its cluster is left running).
    metrics : callable, optional
        ``metrics(run_file: str) -> dict``, called on the worker as soon as a run is written;
        its keys join the run's row in ``results.json``. It must be picklable (a module-level
        function, e.g. :func:`flowpost.sensitivity.run_row`). If it raises, the run file is
        kept and the row is ``failed`` with the error (the next sweep only measures it again).
    threads : int, optional
        Engine threads of each run (:func:`flowpost.engine.dem.threads.set_threads`); default each
        worker's share of the CPUs on the ``LocalCluster`` (``default_threads() // workers``,
        at least one), adaptive (:class:`flowpost.engine.dem.threads.ThreadGovernor`: on one thread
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
    old = read_index(out_dir).get("runs", {})
    rows = read_results(out_dir)
    metrics_name = _function_name(metrics)
    index = {"name": sweep.name, "sweep": sweep.path, "runs": {}}
    todo = []
    for spec in sweep.runs:
        previous, row = old.get(spec.name), rows.get(spec.name)
        action = _plan(spec, previous, out_dir, row, metrics_name)
        if action == "skip":
            rec = dict(previous) if same_run(spec, previous) else {
                k: row.get(k) for k in ("name", "case", "base", "seed", "scenario", "overrides",
                                        "output", "status", "error", "wall_s")}
            rec.update(status="done", error=None, simulated=True, action="skipped")
            if not same_run(spec, row) or row.get("status") != "done":
                rows[spec.name] = result_row(rec, metrics_name)    # an index from before the rows
        else:
            rec = {"name": spec.name, "case": spec.case, "base": spec.base, "seed": spec.seed,
                   "scenario": spec.scenario, "overrides": list(spec.overrides),
                   "output": f"{spec.name}.h5", "status": "running", "error": None,
                   "action": {"resume": "resumed", "measure": "measured"}.get(action,
                                                                              "started")}
            if action == "measure":
                rec["wall_s"] = (previous or {}).get("wall_s", (row or {}).get("wall_s"))
                if rec["wall_s"] is None:            # a run made outside the sweep: its own
                    from flowpost.engine.run.simulate import run_wall_time

                    rec["wall_s"] = run_wall_time(out_dir / f"{spec.name}.h5")
            todo.append((spec, action))
        index["runs"][spec.name] = rec
    rows = {k: v for k, v in rows.items() if k in index["runs"]}
    write_index(out_dir, index)
    write_results(out_dir, sweep, rows, metrics_name)
    if not todo:
        return index

    from dask.distributed import Client, as_completed

    own_cluster = None
    if client is None:
        if scheduler is not None:
            client = Client(scheduler)
        else:
            n = workers if workers is not None else max(1, available_cpus() // 2)
            if n < 1:
                raise ValueError(f"workers is {n}; expected at least 1")
            own_cluster = local_cluster(n)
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
            rows[spec.name] = result_row({**entry, "row": measured}, metrics_name, previous_wall=wall)
            write_results(out_dir, sweep, rows, metrics_name)
            write_index(out_dir, index)
            if progress:
                msg = entry["status"] if entry["error"] is None else f"failed: {entry['error']}"
                logger.info("%s: %s %s, %s", sweep.name, spec.name, action, msg)
    finally:
        if owns_client:
            client.close()
        if own_cluster is not None:
            own_cluster.close()
    return index
