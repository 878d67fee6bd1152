"""engine.sweep on a dask.distributed LocalCluster: a tiny sweep (a few bricks, a few ms).

Checks the run naming (cases x bases), one run file per run and the sweep.json index, a failing
run reported by name without stopping the others, a second sweep skipping completed runs, and
an interrupted run resumed from its checkpoint to the same final state as an uninterrupted one.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import flowpost
from engine.scenario import dump_toml, load_scenario
from engine.simulate import checkpoint_path, simulate
from engine.sweep import SweepError, load_sweep, run_sweep

BASE = {
    "name": "tiny",
    # The third brick slides on the horizontal plane, so the friction cases differ.
    "bricks": {"list": [{"position": [-0.05, 0.06, 0.0]},
                        {"position": [-0.02, 0.03, 0.0], "orientation": [0.9, 0.1, 0.2, 0.0]},
                        {"position": [0.02, 0.004, 0.0], "velocity": [0.5, 0.0, 0.0]}]},
    "scene": {"slope_angle_deg": 30.0},
    "time": {"dt": 2e-5, "t_max": 0.006},
    "output": {"interval": 0.001, "checkpoint_every": 1},
}


@pytest.fixture(scope="module")
def client():
    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def _write(tmp_path, cases, bases=None):
    base = tmp_path / "tiny.toml"
    base.write_text(dump_toml(BASE))
    other = tmp_path / "tiny-flat.toml"
    other.write_text(dump_toml(dict(BASE, scene={"slope_angle_deg": 5.0})))
    lines = ['name = "tinysweep"', "[sweep]"]
    if bases:
        lines.append('bases = { steep = "tiny.toml", flat = "tiny-flat.toml" }')
    else:
        lines.append('base = "tiny.toml"')
    for name, sets in cases.items():
        lines.append(f"[cases.{name}]")
        if sets:
            lines.append("set = [" + ", ".join(f'"{s}"' for s in sets) + "]")
    path = tmp_path / "sweep.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_runs_are_every_case_on_every_base(tmp_path):
    path = _write(tmp_path, {"ref": [], "lowmu": ["contact.brick_substrate.mu=0.3"]},
                  bases=True)
    sw = load_sweep(path)
    assert [r.name for r in sw.runs] == ["ref-steep", "ref-flat", "lowmu-steep", "lowmu-flat"]
    assert sw.runs[2].overrides == ("contact.brick_substrate.mu=0.3",)
    assert sw.runs[3].scenario.endswith("tiny-flat.toml")


def test_bad_sweep_files_name_the_problem(tmp_path):
    with pytest.raises(SweepError, match="exactly one of sweep.base or sweep.bases"):
        load_sweep({"sweep": {}, "cases": {"a": {}}}, check_scenarios=False)
    with pytest.raises(SweepError, match="no \\[cases"):
        load_sweep({"sweep": {"base": "x.toml"}}, check_scenarios=False)
    with pytest.raises(SweepError, match="key.path=value"):
        load_sweep({"sweep": {"base": "x.toml"}, "cases": {"a": {"set": ["mu"]}}},
                   check_scenarios=False)
    path = _write(tmp_path, {"bad": ["contact.brick_brick.en2=2.0"]})
    with pytest.raises(SweepError, match="run bad: .*en2"):
        load_sweep(path)


def test_sweep_failure_skip_and_resume(tmp_path, client, monkeypatch):
    cases = {"ref": [], "lowmu": ["contact.brick_substrate.mu=0.1"],
             "broken": ["contact.brick_brick.en2=2.0"]}
    path = _write(tmp_path, cases)
    sweep = load_sweep(path, check_scenarios=False)
    out = tmp_path / "out"

    # An uninterrupted reference of run "lowmu", in this process.
    lowmu = load_scenario(tmp_path / "tiny.toml", overrides=cases["lowmu"])
    reference = simulate(lowmu, tmp_path / "reference.h5", progress=False)

    # Interrupt run "lowmu" after 3 frames, as a killed sweep would leave it.
    from flowpost.io import RunWriter

    calls = {"n": 0}
    original = RunWriter.append_frame

    def failing(self, *a, **k):
        calls["n"] += 1
        if calls["n"] > 3:
            raise KeyboardInterrupt("killed")
        return original(self, *a, **k)

    out.mkdir()
    monkeypatch.setattr(RunWriter, "append_frame", failing)
    with pytest.raises(KeyboardInterrupt):
        simulate(lowmu, out / "lowmu.h5", progress=False)
    monkeypatch.undo()
    assert checkpoint_path(out / "lowmu.h5").exists()

    index = run_sweep(sweep, out, client=client)
    runs = index["runs"]
    assert set(runs) == {"ref", "lowmu", "broken"}
    assert runs["ref"]["status"] == "done" and runs["ref"]["action"] == "started"
    assert runs["lowmu"]["status"] == "done" and runs["lowmu"]["action"] == "resumed"
    assert runs["broken"]["status"] == "failed"
    assert "en2" in runs["broken"]["error"]
    on_disk = json.loads((out / "sweep.json").read_text())
    assert on_disk["runs"]["broken"]["status"] == "failed"
    assert not (out / "broken.h5").exists()

    # The resumed run ends where the uninterrupted one does (checkpoints are bit-identical).
    with flowpost.open_run(out / "lowmu.h5") as a, flowpost.open_run(reference) as b:
        assert a.n_frames == b.n_frames == 7
        np.testing.assert_array_equal(a.frame(a.n_frames - 1).position,
                                      b.frame(b.n_frames - 1).position)
    # Different parameters, different runs.
    with flowpost.open_run(out / "ref.h5") as a, flowpost.open_run(reference) as b:
        assert not np.array_equal(a.frame(a.n_frames - 1).position,
                                  b.frame(b.n_frames - 1).position)

    mtime = (out / "ref.h5").stat().st_mtime_ns
    again = run_sweep(sweep, out, client=client)["runs"]
    assert again["ref"]["action"] == "skipped" and again["lowmu"]["action"] == "skipped"
    assert (out / "ref.h5").stat().st_mtime_ns == mtime
    assert again["broken"]["action"] == "started" and again["broken"]["status"] == "failed"


def test_cli_sweep_on_its_own_local_cluster(tmp_path, capsys):
    from flowpost.cli import main

    path = _write(tmp_path, {"ref": []}, bases=True)
    rc = main(["sweep", str(path), "-o", str(tmp_path / "o"), "--workers", "1"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "2 of 2 runs done" in text
    assert (tmp_path / "o" / "ref-steep.h5").exists() and (tmp_path / "o" / "ref-flat.h5").exists()
    assert main(["sweep", str(tmp_path / "missing.toml")]) == 2
