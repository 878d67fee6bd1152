"""How a run ends: a finished run says why and drops its checkpoint, a stopped one keeps it,
resuming a finished run changes nothing, and without a terminal the progress is a line now and
then (``progress="lines"``)."""

from __future__ import annotations

import importlib

import h5py
import pytest

from flowpost import engine

# the module, beside the package's function of the same name (``flowpost.engine.simulate``)
sim = importlib.import_module("flowpost.engine.run.simulate")

# one brick sliding on a 30 degree slope: t_max 0.006 s, a frame every 0.001 s, a checkpoint
# every 2 frames
SCENARIO = {"bricks": {"list": [{"position": [0.1, 0.01, 0.0]}]},
            "scene": {"slope_angle_deg": 30.0},
            "time": {"t_max": 0.006}, "output": {"interval": 0.001, "checkpoint_every": 2}}


def _frames(path):
    import flowpost

    with flowpost.open_run(path) as run:
        return run.n_frames, list(run.time)


def test_a_finished_run_says_why_and_drops_its_checkpoint(tmp_path):
    out = tmp_path / "run.h5"
    sim.simulate(engine.load_scenario(SCENARIO), out, progress=False)
    assert sim.run_finished(out) == "t_max"        # no stop rule can hold before stop_after
    assert not sim.checkpoint_path(out).exists()
    n, times = _frames(out)
    assert n == 7                                  # t = 0 .. 0.006 s
    # resuming it is a no-op: the same frames, no new checkpoint
    sim.simulate(engine.load_scenario(SCENARIO), out, progress=False, resume=True)
    assert _frames(out) == (n, times)
    assert not sim.checkpoint_path(out).exists()


def test_a_stopped_run_keeps_its_checkpoint_and_no_finished_mark(tmp_path):
    out = tmp_path / "run.h5"
    asked = []

    def stop():
        asked.append(1)
        return len(asked) >= 3                     # stop after the third frame is written

    with pytest.raises(sim.SimulationInterrupted):
        sim.simulate(engine.load_scenario(SCENARIO), out, progress=False, stop_requested=stop)
    assert sim.checkpoint_path(out).exists()
    assert sim.run_finished(out) is None
    with h5py.File(out, "r") as f:
        assert "wall_s" in f.attrs
    sim.simulate(engine.load_scenario(SCENARIO), out, progress=False, resume=True)
    assert sim.run_finished(out) == "t_max"
    assert not sim.checkpoint_path(out).exists()
    assert _frames(out)[0] == 7


def test_without_a_terminal_progress_is_a_line_now_and_then(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sim, "PROGRESS_LINE_S", 0.0)   # a line after every frame
    sim.simulate(engine.load_scenario(SCENARIO), tmp_path / "run.h5", progress="lines")
    err = capsys.readouterr().err.splitlines()
    lines = [ln for ln in err if " of 0.006 s, " in ln]
    # one line per frame after the first (the frame at t = 0 is written before the loop)
    assert len(lines) == 6, err
    assert lines[-1].split(" frames")[0].endswith("7")
    assert "\r" not in "".join(err)                     # no bar redrawn in place
