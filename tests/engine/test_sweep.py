"""flowpost.engine.sweep on a dask.distributed LocalCluster: a tiny sweep (a few bricks, a few ms).

Checks the run naming (cases x bases), one run file per run and the sweep.json index, a failing
run reported by name without stopping the others, a second sweep skipping completed runs, and
an interrupted run resumed from its checkpoint to the same final state as an uninterrupted one.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import flowpost
from flowpost.engine.scenario import load_scenario
from flowpost.engine.simulate import checkpoint_path, simulate
from flowpost.engine.sweep import SweepError, load_sweep, run_sweep
from flowpost.engine.toml_text import dump_toml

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


# -- seed bands ------------------------------------------------------------------------------


def test_seeds_of_a_fill_are_fill_seeds(tmp_path):
    from flowpost.engine.sweep import seed_overrides

    base = tmp_path / "fill.toml"
    base.write_text((__import__("pathlib").Path(__file__).parent / "data" /
                     "small_collapse.toml").read_text())
    sweep = tmp_path / "s.toml"
    sweep.write_text('[sweep]\nbase = "fill.toml"\nseeds = [4, 7]\n[cases.ref]\n')
    sw = load_sweep(sweep)
    assert [r.name for r in sw.runs] == ["ref-seed4", "ref-seed7"]
    assert [r.overrides for r in sw.runs] == [("bricks.fill.seed=4",), ("bricks.fill.seed=7",)]
    a = load_scenario(sw.runs[0].scenario, overrides=sw.runs[0].overrides)
    b = load_scenario(sw.runs[1].scenario, overrides=sw.runs[1].overrides)
    # another fill seed, other tilts: the same count, not the same orientations
    assert a.bricks.count == b.bricks.count == 60
    assert not np.allclose(a.bricks.orientation, b.bricks.orientation)
    assert seed_overrides(base, 4) == ("bricks.fill.seed=4",)


@pytest.mark.parametrize("value, match", [([], "non-empty"), ([1, 1], "appears twice"),
                                          ([-1], "integers >= 0"), ("0", "non-empty list")])
def test_bad_seeds_name_the_key(tmp_path, value, match):
    sweep = tmp_path / "s.toml"
    shown = value if not isinstance(value, str) else f'"{value}"'
    sweep.write_text(f'[sweep]\nbase = "x.toml"\nseeds = {shown}\n[cases.ref]\n')
    with pytest.raises(SweepError, match=f"sweep.seeds.*{match}"):
        load_sweep(sweep, check_scenarios=False)


@pytest.mark.parametrize("name", ["reference-small.toml", "reference-small-upright.toml"])
def test_seeds_of_a_state_perturb_the_release_rigidly(name):
    """reference-small starts from a packing: each seed shifts it by <= 2 mm along the box's own
    X and Z and turns it by <= 0.2 degree about the box's vertical axis, packing and box
    together; lying on the slope or standing on it, the box keeps its height above the slope."""
    import pathlib

    from flowpost.core import quaternion as quat
    from flowpost.engine.state import rotation_about
    from flowpost.engine.sweep import SEED_SHIFT, SEED_TURN_DEG, seed_overrides

    path = pathlib.Path(__file__).parents[2] / "examples" / name
    plain = load_scenario(path)
    placed = plain.data["bricks"]["state"]
    R = rotation_about(placed.get("rotate_axis", (0, 1, 0)), placed.get("rotate_deg", 0.0))
    seen = []
    for seed in (0, 1, 2):
        over = seed_overrides(path, seed)
        assert over == seed_overrides(path, seed)               # reproducible
        sc = load_scenario(path, overrides=over)
        p0, p1 = plain.bricks.position, sc.bricks.position
        c0, c1 = p0.mean(axis=0), p1.mean(axis=0)
        # a rigid motion: distances between bricks are kept (to rounding)
        np.testing.assert_allclose(np.linalg.norm(p1 - p1[0], axis=1),
                                   np.linalg.norm(p0 - p0[0], axis=1), atol=1e-12)
        # in the box's frame (its floor centre, the state's origin placed at the scenario's
        # translate, and its axes R): heights above the floor are unchanged by the turn about
        # the box's vertical and the shift in the floor's plane
        centre0 = np.array(placed["translate"], float)
        t = np.array(dict(x.split("=") for x in over)["bricks.state.translate"].strip("[]")
                     .split(","), float)
        b0, b1 = (p0 - centre0) @ R, (p1 - t) @ R
        np.testing.assert_allclose(b1[:, 1], b0[:, 1], atol=1e-12)
        shift = R.T @ (t - centre0)
        assert abs(shift[0]) <= SEED_SHIFT and abs(shift[2]) <= SEED_SHIFT
        assert shift[1] == pytest.approx(0.0, abs=1e-15)
        r0, r1 = b0[:, [0, 2]], b1[:, [0, 2]]
        ang = np.degrees(np.arctan2(r0[:, 0] * r1[:, 1] - r0[:, 1] * r1[:, 0],
                                    np.sum(r0 * r1, axis=1)))
        turn = float(np.median(ang))
        assert 0 < abs(turn) <= SEED_TURN_DEG
        np.testing.assert_allclose(ang[np.linalg.norm(r0, axis=1) > 0.02], turn, atol=1e-6)
        # orientations turned by the same angle
        dq = quat.multiply(sc.bricks.orientation[:1], quat.conjugate(plain.bricks.orientation[:1]))
        assert abs(np.degrees(2 * np.arccos(min(1.0, abs(dq[0, 0]))))) == pytest.approx(
            abs(turn), abs=1e-6)
        seen.append((*shift, turn, *(c1 - c0)))
    assert len({round(s[0], 9) for s in seen}) == 3                 # three different draws


def test_seed_turn_composes_with_the_scenarios_own_placement():
    from flowpost.engine.state import rotation_about
    from flowpost.engine.sweep import SEED_TURN_DEG, seed_overrides

    base = {"bricks": {"state": {"file": "s.npz", "rotate_axis": [0, 0, 1], "rotate_deg": 30.0}}}
    over = dict(x.split("=") for x in seed_overrides(base, 5))
    axis = np.array(over["bricks.state.rotate_axis"].strip("[]").split(","), float)
    placed = rotation_about(axis, float(over["bricks.state.rotate_deg"]))
    # R = R_z(30) R_y(turn): the packing turns about its own vertical, then is placed as before
    m = rotation_about([0, 0, 1], 30.0).T @ placed
    assert m[1, 1] == pytest.approx(1.0, abs=1e-12)
    turn = np.degrees(np.arctan2(m[0, 2], m[0, 0]))
    assert 0 < abs(turn) <= SEED_TURN_DEG
    # a state given as a bare file name becomes a table holding the file
    (only,) = seed_overrides({"bricks": {"state": "s.npz"}}, 5)
    assert only.startswith('bricks.state={ file = "s.npz", translate = [')
    # one packing per seed
    per = dict(x.split("=", 1) for x in seed_overrides(
        {"bricks": {"state": {"file": "p/state-seed{seed}.npz"}}}, 3))
    assert per["bricks.state.file"] == '"p/state-seed3.npz"'
    with pytest.raises(SweepError, match="bricks.fill .* or bricks.state"):
        seed_overrides({"bricks": {"list": []}}, 0)
