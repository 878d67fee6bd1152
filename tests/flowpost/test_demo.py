"""``flowpost demo``: simulate, analyse and report, end to end.

The full demo (600 bricks, examples/reference-small.toml) runs as a slow test; its five-minute
budget is measured in docs/scenarios.md, not asserted here. A fast test runs the same plumbing
on a 60-brick scenario for a few hundredths of a second.
"""

from __future__ import annotations

import pathlib
import subprocess
import sys

import pytest

import flowpost

ROOT = pathlib.Path(__file__).resolve().parents[2]
SMALL = ROOT / "tests" / "engine" / "data" / "small_collapse.toml"


def _flowpost(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "flowpost.cli", *args], capture_output=True,
                          text=True, timeout=timeout)


def _check_report(out, n_bricks):
    index = out / "report" / "index.html"
    assert index.exists()
    text = index.read_text()
    assert "<img" in text
    pngs = sorted(p.name for p in (out / "report").glob("*.png"))
    assert "fig7.png" in pngs and "fig9.png" in pngs
    assert (out / "report" / "metrics.json").exists()
    runs = list(out.glob("*.h5"))
    assert len(runs) == 1
    with flowpost.open_run(runs[0]) as run:
        assert run.n_particles == n_bricks
        assert run.n_frames >= 2
        # The run file records the scenario it was made from.
        assert "[contact.brick_substrate]" in run.scenario


@pytest.mark.slow  # a full analysis and report of a 6-frame run: 20-40 s on two shared cores
def test_demo_plumbing_on_a_small_scenario(tmp_path):
    out = tmp_path / "demo"
    res = _flowpost("demo", "-o", str(out), "--scenario", str(SMALL), "--set", "time.t_max=0.05",
                    "--no-progress", "--workers", "1")
    assert res.returncode == 0, res.stderr
    assert "report:" in res.stdout and "index.html" in res.stdout
    _check_report(out, 60)
    # A second demo in the same folder would reuse the finished run instead of simulating.
    from flowpost import engine
    from flowpost.engine.demo import finished_run

    sc = engine.load_scenario(SMALL, overrides=["time.t_max=0.05"])
    assert finished_run(out / "small_collapse.h5", sc)
    longer = engine.load_scenario(SMALL, overrides=["time.t_max=0.1"])
    assert not finished_run(out / "small_collapse.h5", longer)


def test_demo_refuses_a_missing_scenario(tmp_path):
    res = _flowpost("demo", "-o", str(tmp_path), "--scenario", str(tmp_path / "none.toml"))
    assert res.returncode == 2
    assert "none.toml" in res.stderr


def test_simulate_command_with_overrides(tmp_path):
    out = tmp_path / "run.h5"
    res = _flowpost("simulate", str(SMALL), "-o", str(out), "--set", "time.t_max=0.02",
                    "--set", "contact.brick_substrate.mu=0.6", "--no-progress")
    assert res.returncode == 0, res.stderr
    with flowpost.open_run(out) as run:
        assert run.n_frames == 3  # t = 0, 0.01, 0.02
        assert run.parameters["contact"]["brick_substrate"]["mu"] == pytest.approx(0.6)
    again = _flowpost("simulate", str(SMALL), "-o", str(out), "--no-progress")
    assert again.returncode == 2 and "exists" in again.stderr
    bad = _flowpost("simulate", str(SMALL), "-o", str(tmp_path / "x.h5"), "--set",
                    "contact.brick_brick.en2=3")
    assert bad.returncode == 2 and "en2" in bad.stderr


@pytest.mark.slow  # the real demo: 600 bricks for 1.5 s, analysis and report (< 5 minutes)
def test_demo_end_to_end(tmp_path):
    out = tmp_path / "demo"
    res = _flowpost("demo", "-o", str(out), "--no-progress", timeout=900)
    assert res.returncode == 0, res.stderr
    _check_report(out, 600)
