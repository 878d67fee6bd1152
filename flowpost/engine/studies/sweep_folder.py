"""A sweep's folder: its index ``sweep.json`` (:data:`INDEX_NAME`: every run's status), its rows
``results.json`` (:data:`RESULTS_NAME`: one per finished or failed run, with its metrics) and
whether a run file there holds a whole run of a sweep's run (:func:`finished_run`).

Both files are written atomically (a temporary file, then ``os.replace``): a reader sees the old
file or the new one, never a part. :mod:`flowpost.engine.studies.sweep_runner` writes them as
runs end; :mod:`flowpost.engine.studies.sweep_state` reads them.
"""

from __future__ import annotations

import json
import math
import os
import pathlib
import time

from .sweep_spec import RunSpec, Sweep, SweepError

__all__ = ["INDEX_NAME", "RESULTS_NAME", "read_index", "read_results", "write_index",
           "write_results", "result_row", "same_run", "finished_run"]

INDEX_NAME = "sweep.json"
RESULTS_NAME = "results.json"
"""The sweep's rows, one per finished or failed run, in its folder."""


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


def read_index(out_dir: pathlib.Path) -> dict:
    """The index ``DIR/sweep.json`` (``{}`` when there is none)."""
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


def write_index(out_dir: pathlib.Path, index: dict) -> None:
    """Write the index ``DIR/sweep.json``."""
    _write_json(out_dir / INDEX_NAME, index)


def write_results(out_dir: pathlib.Path, sweep: Sweep, rows: dict, metrics_name) -> None:
    """Write the rows ``DIR/results.json``, in the sweep's order."""
    ordered = [rows[r.name] for r in sweep.runs if r.name in rows]
    _write_json(out_dir / RESULTS_NAME, {"name": sweep.name, "sweep": sweep.path,
                                         "metrics": metrics_name, "rows": ordered})


def result_row(record: dict, metrics_name, previous_wall=None) -> dict:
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


def same_run(spec: RunSpec, entry: dict | None) -> bool:
    """Whether an index entry or a row is of ``spec``'s scenario and overrides."""
    return (entry is not None and entry.get("scenario") == spec.scenario
            and list(entry.get("overrides", [])) == list(spec.overrides))


def finished_run(spec: RunSpec, out) -> bool:
    """Whether the file ``out`` holds a whole run of ``spec``, however it was made (a sweep's
    or ``flowpost simulate``'s of the same scenario): its scenario text is the one ``spec``
    gives (overrides included), and it ended: its ``finished`` attribute says so
    (:func:`flowpost.engine.run.simulate.run_finished`), or, in a file written before that
    attribute existed, it records its wall time (the ``wall_s`` attribute, set when a run
    ends or is stopped) and ends where the engine ends a run: at the frame of ``time.t_max``,
    or at the first frame at which the stop rule holds
    (:class:`flowpost.engine.run.simulate.StopRule` replayed on the file's kinetic energies).
    False for anything else, and for a file that cannot be read (one a killed writer left
    open).
    """
    import math as _math

    import numpy as np

    from flowpost.engine.run.scenario import load_scenario
    from flowpost.engine.run.simulate import StopRule, run_finished, run_wall_time
    from flowpost.io import open_run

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
