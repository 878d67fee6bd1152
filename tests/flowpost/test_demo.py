"""``flowpost demo``: simulate, analyse and report, end to end.

The real demo (600 bricks, examples/reference-small.toml, to its stop rule) runs as a slow
test; how long it takes is measured in the README and docs/scenarios.md, never asserted here: its
guard stops it only after minutes without progress (tests/_progress.py). Everything a short run
can show is checked on one: the same default scenario cut short at t = 0.03 s (the packing
shipped with the package, the 600 bricks, what the command prints, every piece of the report),
and a second demo reusing the finished run.
"""

from __future__ import annotations

import json
import pathlib
import sys

import pytest

import flowpost
from tests._progress import run_watched

ROOT = pathlib.Path(__file__).resolve().parents[2]
SMALL = ROOT / "tests" / "engine" / "data" / "small_collapse.toml"


def _flowpost(*args, watch=(), waiting_for=None):
    return run_watched([sys.executable, "-m", "flowpost.cli", *map(str, args)], watch=watch,
                       waiting_for=waiting_for)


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


@pytest.mark.slow  # a 600-brick run of 0.03 s, its analysis and report: 1-2 min on two shared cores
def test_demo_of_the_reference_scenario_cut_short(tmp_path):
    """The README's demo on its own scenario, stopped at t = 0.03 s: what it prints, the report
    and the run file; then a second demo in the same folder reuses the run."""
    out = tmp_path / "demo"
    res = _flowpost("demo", "-o", out, "--set", "time.t_max=0.03", "--no-progress",
                    "--workers", "1", watch=[out], waiting_for="the cut-short demo to finish")
    assert res.returncode == 0, res.stderr
    # the lines the README shows
    assert "simulating reference-small: 600 bricks, dt = 2e-05 s, up to 0.03 s" in res.stderr
    assert f"analysing and reporting {out / 'reference-small.h5'}" in res.stderr
    assert "simulation " in res.stderr and " s, analysis and report " in res.stderr
    assert res.stdout.startswith("report: ")
    assert res.stdout.strip().endswith(str(pathlib.Path("demo", "report", "index.html")))
    _check_report(out, 600)
    with flowpost.open_run(out / "reference-small.h5") as run:
        assert run.n_frames == 4                       # t = 0, 0.01, 0.02, 0.03
        assert "packings/state-600-shallow-seed0.npz" in run.scenario
    # A second demo in the same folder reuses the finished run instead of simulating.
    from flowpost.engine.run.demo import simulate_demo

    before = (out / "reference-small.h5").stat().st_mtime_ns
    again = simulate_demo(out, overrides=["time.t_max=0.03"])
    assert (again.how, again.seconds) == ("reused", 0.0)
    assert (out / "reference-small.h5").stat().st_mtime_ns == before


def test_finished_run_tells_a_run_of_its_scenario_from_a_longer_one(tmp_path):
    """What makes a demo reuse a run: the run of this scenario reached its t_max; a scenario
    asking for more is not finished by it (in-process, on the 60-brick collapse)."""
    from flowpost import engine
    from flowpost.engine.run.demo import finished_run, simulate_demo

    first = simulate_demo(tmp_path, scenario=SMALL, overrides=["time.t_max=0.03"])
    assert first.how == "simulated" and first.path == tmp_path / "small_collapse.h5"
    sc = engine.load_scenario(SMALL, overrides=["time.t_max=0.03"])
    assert finished_run(first.path, sc)
    longer = engine.load_scenario(SMALL, overrides=["time.t_max=0.1"])
    assert not finished_run(first.path, longer)
    assert simulate_demo(tmp_path, scenario=SMALL, overrides=["time.t_max=0.03"]).how == "reused"


def test_demo_refuses_a_missing_scenario(tmp_path):
    res = _flowpost("demo", "-o", tmp_path, "--scenario", tmp_path / "none.toml")
    assert res.returncode == 2
    assert "none.toml" in res.stderr


def test_simulate_command_with_overrides(tmp_path):
    out = tmp_path / "run.h5"
    res = _flowpost("simulate", SMALL, "-o", out, "--set", "time.t_max=0.02",
                    "--set", "contact.brick_substrate.mu=0.6", "--no-progress")
    assert res.returncode == 0, res.stderr
    with flowpost.open_run(out) as run:
        assert run.n_frames == 3  # t = 0, 0.01, 0.02
        assert run.parameters["contact"]["brick_substrate"]["mu"] == pytest.approx(0.6)
    again = _flowpost("simulate", SMALL, "-o", out, "--no-progress")
    assert again.returncode == 2 and "exists" in again.stderr
    bad = _flowpost("simulate", SMALL, "-o", tmp_path / "x.h5", "--set",
                    "contact.brick_brick.en2=3")
    assert bad.returncode == 2 and "en2" in bad.stderr


@pytest.mark.slow  # the real demo: 600 bricks to its stop rule (1 to 1.5 s), analysis and report
def test_demo_end_to_end(tmp_path):
    """The README's first command as it is, to the end of the flow. What needs the whole run is
    checked here: it ended by its own rule, the mass dilated as it flowed, and its deposit lies
    on the horizontal plane. (Every figure was drawn: the demo fails otherwise.)"""
    from flowpost import engine
    from flowpost.engine.run.demo import demo_scenario, finished_run

    out = tmp_path / "demo"
    # --no-progress prints nothing while it simulates: its progress is the run file growing
    # frame by frame (and its checkpoint), then the report's files appearing, all under out/
    res = _flowpost("demo", "-o", out, "--no-progress", watch=[out],
                    waiting_for="the demo to simulate, analyse and report")
    assert res.returncode == 0, res.stderr
    _check_report(out, 600)
    sc = engine.load_scenario(demo_scenario())
    run_path = out / "reference-small.h5"
    assert finished_run(run_path, sc)
    with flowpost.open_run(run_path) as run:
        # the stop rule acts from t = stop_after on, else the run goes to t_max
        assert float(run.time[-1]) >= sc.time.stop_after - 1e-9
    metrics = json.loads((out / "report" / "metrics.json").read_text())["metrics"]
    # a packed box released on the slope spreads and dilates: its envelope grows past V0
    assert metrics["volume_ratio_max"]["value"] > 1
    # released 1 m above the plane on the 45 degree slope (mu = 0.46 < tan 45 degrees), the mass
    # slides down and its deposit front lies past the foot of the slope (X = 0)
    assert metrics["runout"]["value"] > 0
