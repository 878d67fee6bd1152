"""A sweep that survives (issue 29): each finished run's metrics row in DIR/results.json as soon
as the run ends, a rerun that skips the runs with rows and resumes the others, a failure
recorded with its error, ``flowpost sweep --status``, and a real ``flowpost sweep`` killed
(SIGTERM to it, SIGKILL to its whole process group) and run again.

The runs are tests/engine/test_sweep.py's tiny scenario (three bricks, a few ms simulated).
"""

from __future__ import annotations

import functools
import json
import os
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest

from flowpost.engine.studies.sweep_runner import RESULTS_NAME, load_sweep, run_sweep, sweep_status
from flowpost.sensitivity import SHARE_KEYS, run_row
from tests._progress import Watched, wait_until

from .test_sweep import _write, client  # noqa: F401  (client: the LocalCluster fixture)

ROW_KEYS = ("name", "status", "case", "base", "slope_deg", "seed", "runout", "width", "length",
            "height", "travel_angle_deg", "fahrboeschung_deg", *SHARE_KEYS, "stop_time",
            "engine_version", "wall_s")


def _rows(out):
    return {r["name"]: r for r in json.loads((out / RESULTS_NAME).read_text())["rows"]}


def _mtimes(out, names):
    return {n: (out / f"{n}.h5").stat().st_mtime_ns for n in names}


def test_rows_are_written_as_runs_finish_and_a_rerun_keeps_them(tmp_path, client):  # noqa: F811
    cases = {"ref": [], "lowmu": ["contact.brick_substrate.mu=0.1"],
             "broken": ["contact.brick_brick.en2=2.0"]}
    sweep = load_sweep(_write(tmp_path, cases), check_scenarios=False)
    out = tmp_path / "out"
    index = run_sweep(sweep, out, client=client, metrics=run_row)
    rows = _rows(out)
    assert list(rows) == ["ref", "lowmu", "broken"]          # the sweep's order
    for name in ("ref", "lowmu"):
        row = rows[name]
        assert row["status"] == "done" and row["error"] is None
        assert set(ROW_KEYS) <= set(row), set(ROW_KEYS) - set(row)
        # the row is run_row of the run file, computed on the worker as the run ended
        here = run_row(out / f"{name}.h5")
        assert {k: row[k] for k in here} == here
        assert row["slope_deg"] == 30.0 and row["case"] == name and row["seed"] is None
        assert row["wall_s"] > 0 and row["metrics"] == "flowpost.sensitivity.run_row"
        # the run file's own record of its simulation time (summed over resumed stretches)
        from flowpost.engine.run.simulate import run_wall_time
        assert row["wall_s"] == round(run_wall_time(out / f"{name}.h5"), 3)
    assert any(rows["ref"][k] != rows["lowmu"][k] for k in SHARE_KEYS)   # two runs, two rows
    # the failure: recorded with its error, the others went on
    assert rows["broken"]["status"] == "failed" and "en2" in rows["broken"]["error"]
    assert "runout" not in rows["broken"]                        # nothing measured
    assert index["runs"]["broken"]["status"] == "failed"

    # Rerun: the runs with rows are skipped (files untouched, rows as they were); the failed
    # one is tried again.
    mtimes = _mtimes(out, ("ref", "lowmu"))
    again = run_sweep(sweep, out, client=client, metrics=run_row)["runs"]
    assert again["ref"]["action"] == again["lowmu"]["action"] == "skipped"
    assert again["broken"]["action"] == "started"
    assert _mtimes(out, ("ref", "lowmu")) == mtimes
    new = _rows(out)
    assert new["ref"] == rows["ref"] and new["lowmu"] == rows["lowmu"]

    # Rows lost (or made by another metrics function): measured again, never re-simulated.
    (out / RESULTS_NAME).unlink()
    third = run_sweep(sweep, out, client=client, metrics=run_row)["runs"]
    assert third["ref"]["action"] == third["lowmu"]["action"] == "measured"
    assert _mtimes(out, ("ref", "lowmu")) == mtimes
    measured = _rows(out)
    assert measured["ref"]["runout"] == rows["ref"]["runout"]
    assert measured["ref"]["wall_s"] == rows["ref"]["wall_s"]   # the simulation's, kept

    # A new machine: only the committed results.json, no run files, no index. The runs with
    # done rows are skipped, not simulated again, and their rows stay as they were.
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    shutil.copy(out / RESULTS_NAME, fresh / RESULTS_NAME)
    fourth = run_sweep(sweep, fresh, client=client, metrics=run_row)["runs"]
    assert fourth["ref"]["action"] == fourth["lowmu"]["action"] == "skipped"
    assert not (fresh / "ref.h5").exists() and not (fresh / "lowmu.h5").exists()
    kept = _rows(fresh)
    assert kept["ref"] == measured["ref"] and kept["lowmu"] == measured["lowmu"]


def test_a_metrics_function_that_fails_keeps_the_run(tmp_path, client):  # noqa: F811
    sweep = load_sweep(_write(tmp_path, {"ref": []}), check_scenarios=False)
    out = tmp_path / "out"
    bad = functools.partial(run_row, radius=-1.0)                 # refused by main_mass
    run_sweep(sweep, out, client=client, metrics=bad)
    row = _rows(out)["ref"]
    assert row["status"] == "failed" and "measuring ref.h5 failed" in row["error"]
    assert "radius" in row["error"]
    assert (out / "ref.h5").exists()
    mtime = _mtimes(out, ("ref",))
    assert run_sweep(sweep, out, client=client, metrics=run_row)["runs"]["ref"]["action"] \
        == "measured"
    assert _mtimes(out, ("ref",)) == mtime and _rows(out)["ref"]["status"] == "done"


def test_status_says_done_running_failed_and_left(tmp_path, capsys):
    from flowpost.cli import main
    from flowpost.engine.run.simulate import checkpoint_path

    names = ["done1", "ckpt1", "stale1", "live1", "failed1", "left1"]
    path = _write(tmp_path, {n: [] for n in names})
    sweep = load_sweep(path, check_scenarios=False)
    spec = {r.name: r for r in sweep.runs}
    out = tmp_path / "out"
    out.mkdir()

    def row(name, status, error=None):
        s = spec[name]
        return {"name": name, "case": s.case, "base": s.base, "seed": s.seed, "status": status,
                "error": error, "wall_s": 12.0, "scenario": s.scenario,
                "overrides": list(s.overrides), "output": f"{name}.h5"}

    rows = [row("done1", "done"), row("failed1", "failed", "boom")]
    (out / RESULTS_NAME).write_text(json.dumps({"name": sweep.name, "rows": rows}))
    # a run interrupted after its third frame: its file and checkpoint, no row
    (out / "ckpt1.h5").write_bytes(b"")
    np.savez(checkpoint_path(out / "ckpt1.h5"), frames=3)
    # a run killed hard: its lock file left behind, naming a process that has ended
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    (out / "stale1.h5.lock").write_text(f"{gone.pid}\n")
    # a run being written now (this process holds its lock)
    (out / "live1.h5.lock").write_text(f"{os.getpid()}\n")

    states = {s.name: s for s in sweep_status(sweep, out)}
    assert {n: s.state for n, s in states.items()} == {
        "done1": "done", "ckpt1": "running", "stale1": "running", "live1": "running",
        "failed1": "failed", "left1": "left"}
    assert "checkpoint after 3 frames" in states["ckpt1"].note
    assert "resumes it" in states["ckpt1"].note
    assert f"PID {gone.pid}, not running" in states["stale1"].note
    assert "restarts it" in states["stale1"].note
    assert f"being written by PID {os.getpid()}" in states["live1"].note
    assert states["failed1"].note == "boom"

    before = sorted(p.name for p in out.iterdir())
    assert main(["sweep", str(path), "-o", str(out), "--status"]) == 0
    text = capsys.readouterr().out
    assert "6 runs" in text and "1 done, 3 running, 1 failed, 1 left" in text
    for name in names:
        assert name in text
    assert sorted(p.name for p in out.iterdir()) == before          # nothing was run
    # a folder not made yet: every run is left
    assert main(["sweep", str(path), "-o", str(tmp_path / "none"), "--status"]) == 0
    assert "0 done, 0 running, 0 failed, 6 left" in capsys.readouterr().out
    assert not (tmp_path / "none").exists()


def _flowpost():
    exe = shutil.which("flowpost")
    return [exe] if exe else [sys.executable, "-m", "flowpost.cli"]


def _gone(pgid) -> bool:
    """No process of the group is left (zombies awaiting their parent aside: none here, the
    group's leader is this test's child and reaped by it)."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return True
    return False


@pytest.mark.parametrize("how", ["sigterm", "sigkill-group"])
def test_a_killed_sweep_rerun_redoes_no_finished_run(tmp_path, how, capsys):
    from flowpost.cli import main

    # run "b" is long enough (3 s: 150,000 steps, a checkpoint every 0.01 s) to be killed in the
    # middle: with 1 s, a warm cache and a quiet machine, its engine thread finished the run in
    # the seconds the cluster's shutdown gives a worker after SIGTERM
    path = _write(tmp_path, {"a": [], "b": [], "c": ["contact.brick_substrate.mu=0.2"]})
    text = path.read_text().replace('[cases.b]', '[cases.b]\nset = ["time.t_max=3.0", '
                                    '"output.interval=0.01"]')
    path.write_text(text)
    out = tmp_path / "out"
    ckpt = out / "b.h5.checkpoint.npz"
    # its own session (Watched's default): the sweep, its scheduler and its workers are one
    # process group, killed together at the end of the block whatever happened
    with Watched([*_flowpost(), "sweep", str(path), "-o", str(out), "--workers", "1"],
                 watch=[out]) as proc:
        pgid = proc.pid

        def b_running():
            rows = _rows(out) if (out / RESULTS_NAME).exists() else {}
            return rows.get("a", {}).get("status") == "done" and "b" not in rows and ckpt.exists()

        assert proc.wait_until(b_running, "run a's row and run b's first checkpoint"), \
            f"the sweep ended before it was killed:\n{proc.stdout}{proc.stderr}"
        first = _rows(out)
        mtime_a = _mtimes(out, ("a",))
        if how == "sigterm":
            proc.send_signal(signal.SIGTERM)
            assert proc.wait("the sweep to stop after SIGTERM") == 143, proc.stdout + proc.stderr
            assert "stopped by SIGTERM" in proc.stdout + proc.stderr
            # the cluster was closed: no worker is left behind (a worker that outlived the
            # sweep fails the guard, minutes later, with this message)
            wait_until(lambda: _gone(pgid), waiting_for="the sweep's workers to end with it")
        else:
            os.killpg(pgid, signal.SIGKILL)
            proc.wait("the sweep to die of SIGKILL")
            wait_until(lambda: _gone(pgid), waiting_for="every process of the sweep to die of "
                                                        "SIGKILL")

    assert "b" not in first and first["a"]["status"] == "done"
    status = {s.name: s for s in sweep_status(load_sweep(path), out)}
    assert status["a"].state == "done" and status["b"].state == "running"
    assert "interrupted" in status["b"].note and "resumes it" in status["b"].note

    capsys.readouterr()
    assert main(["sweep", str(path), "-o", str(out), "--workers", "1"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("sweep tinysweep: 3 runs") and "3 of 3 runs done" in text
    index = json.loads((out / "sweep.json").read_text())["runs"]
    assert index["a"]["action"] == "skipped" and index["b"]["action"] == "resumed"
    assert index["c"]["action"] == "started"                     # the runs go in sweep order
    assert _mtimes(out, ("a",)) == mtime_a                       # run a was not redone
    rows = _rows(out)
    assert rows["a"] == first["a"]                                # and its row is kept
    assert [r["status"] for r in rows.values()] == ["done"] * 3
    assert rows["b"]["resumed"] is True and rows["b"]["t_end"] == pytest.approx(3.0)
