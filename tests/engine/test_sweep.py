"""flowpost.engine.studies.sweep_runner on a dask.distributed LocalCluster: a tiny sweep (a few
bricks, a few ms).

Checks the run naming (cases x bases), one run file per run and the sweep.json index, a failing
run reported by name without stopping the others, a second sweep skipping completed runs, and
an interrupted run resumed from its checkpoint to the same final state as an uninterrupted one.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import flowpost
from flowpost.engine.run.scenario import load_scenario
from flowpost.engine.run.simulate import checkpoint_path, simulate
from flowpost.engine.run.toml_text import dump_toml
from flowpost.engine.studies.sweep_runner import SweepError, load_sweep, run_sweep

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
    from flowpost.engine.studies.sweep_runner import seed_overrides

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
    from flowpost.engine.dem.saved_state import rotation_about
    from flowpost.engine.studies.sweep_runner import SEED_SHIFT, SEED_TURN_DEG, seed_overrides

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
    from flowpost.engine.dem.saved_state import rotation_about
    from flowpost.engine.studies.sweep_runner import SEED_TURN_DEG, seed_overrides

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


# -- run order, a case's own seeds, runs made outside the sweep ------------------------------


def test_order_puts_the_named_runs_first_and_the_rest_in_the_file_s_order(tmp_path):
    path = _write(tmp_path, {"ref": [], "lowmu": ["contact.brick_substrate.mu=0.3"]},
                  bases=True)
    text = path.read_text().replace("[sweep]\n", '[sweep]\norder = ["lowmu-flat", "ref-flat"]\n')
    path.write_text(text)
    assert [r.name for r in load_sweep(path).runs] == ["lowmu-flat", "ref-flat", "ref-steep",
                                                       "lowmu-steep"]
    for order, match in ((["nope"], "names 'nope', which is no run"),
                         (["ref-flat", "ref-flat"], "names 'ref-flat' twice"),
                         ("ref-flat", "is 'ref-flat'; expected a list of run names")):
        with pytest.raises(SweepError, match=f"sweep.order {match}"):
            load_sweep({"sweep": {"bases": {"flat": "a.toml"}, "order": order},
                        "cases": {"ref": {}}}, check_scenarios=False)


def test_a_case_s_own_seeds_run_beside_its_unseeded_run(tmp_path):
    """``[cases.case0] seeds = {slope45 = [1, 2]}``: case0-slope45 unseeded and seeds 1 and 2
    with the sweep's seed perturbation, only on that base and only for that case."""
    import pathlib

    from flowpost.engine.studies.sweep_runner import seed_overrides

    examples = pathlib.Path(__file__).parents[2] / "examples"
    sw = load_sweep({"sweep": {"bases": {"slope45": str(examples / "reference-small.toml"),
                                         "slope65": str(examples / "reference-small-65.toml")},
                               "set": ["time.t_max=2.5"]},
                     "cases": {"case0": {"seeds": {"slope45": [1, 2]}},
                               "case7": {"set": ["contact.brick_substrate.mu=0.30"]}}},
                    check_scenarios=False)
    runs = {r.name: r for r in sw.runs}
    assert list(runs) == ["case0-slope45", "case0-slope45-seed1", "case0-slope45-seed2",
                          "case0-slope65", "case7-slope45", "case7-slope65"]
    assert runs["case0-slope45"].overrides == ("time.t_max=2.5",)
    assert runs["case0-slope45"].seed is None and runs["case0-slope45-seed2"].seed == 2
    # the same perturbation a sweep-wide seed 1 gives (the reduced study's)
    assert runs["case0-slope45-seed1"].overrides == ("time.t_max=2.5", *seed_overrides(
        examples / "reference-small.toml", 1, ("time.t_max=2.5",)))
    # a list: on every base
    sw = load_sweep({"sweep": {"bases": {"a": str(examples / "reference-small.toml"),
                                         "b": str(examples / "reference-small-65.toml")}},
                     "cases": {"c": {"seeds": [3]}}}, check_scenarios=False)
    assert [r.name for r in sw.runs] == ["c-a", "c-a-seed3", "c-b", "c-b-seed3"]
    bad = [({"slope99": [1]}, "cases.c.seeds names base 'slope99'"),
           ({"a": [1, 1]}, "cases.c.seeds.a .* appears twice"),
           ("1", "cases.c.seeds is '1'; expected a list of seeds or a table")]
    for value, match in bad:
        with pytest.raises(SweepError, match=match):
            load_sweep({"sweep": {"bases": {"a": "x.toml"}},
                        "cases": {"c": {"seeds": value}}}, check_scenarios=False)
    with pytest.raises(SweepError, match="seed 0 on a, which sweep.seeds already runs"):
        load_sweep({"sweep": {"bases": {"a": str(examples / "reference-small.toml")},
                              "seeds": [0]}, "cases": {"c": {"seeds": [0]}}},
                   check_scenarios=False)
    with pytest.raises(SweepError, match="may hold only set = \\[...\\] and seeds"):
        load_sweep({"sweep": {"base": "x.toml"}, "cases": {"c": {"seed": [0]}}},
                   check_scenarios=False)


def _metrics(path):
    """A picklable metrics function: the run file's frame count."""
    return {"n_frames_measured": flowpost.open_run(path).n_frames}


def test_a_finished_run_made_outside_the_sweep_is_measured_not_rerun(tmp_path, client):
    """A run written by ``flowpost simulate`` into the sweep's folder under the run's name, with
    no index entry and no row, is adopted: measured, its file untouched, its own wall time in
    the row; so is one written before runs recorded why they ended (no ``finished``
    attribute), told by its last frame and its kinetic energies."""
    import h5py

    from flowpost.engine.run.simulate import SimulationInterrupted, run_finished, run_wall_time
    from flowpost.engine.studies.sweep_runner import finished_run

    cases = {"ref": [], "stops": ["time.stop_after=0.002", "time.stop_kinetic_energy=1e9"],
             "cut": []}
    path = _write(tmp_path, cases)
    sweep = load_sweep(path)
    specs = {r.name: r for r in sweep.runs}
    out = tmp_path / "out"
    out.mkdir()
    # to t_max (7 frames), and stopped by the rule at its first frame past stop_after
    for name in ("ref", "stops"):
        simulate(load_scenario(tmp_path / "tiny.toml", overrides=cases[name]),
                 out / f"{name}.h5", progress=False)
    with flowpost.open_run(out / "ref.h5") as a, flowpost.open_run(out / "stops.h5") as b:
        assert a.n_frames == 7 and b.n_frames == 3                   # t = 0, 0.001, 0.002
    assert run_finished(out / "ref.h5") == "t_max"
    assert run_finished(out / "stops.h5") == "stop rule"
    # the run of the stop rule as a file from before the attribute: told by its frames
    with h5py.File(out / "stops.h5", "r+") as f:
        del f.attrs["finished"]
    assert run_finished(out / "stops.h5") is None
    import shutil

    old_ref = tmp_path / "old-ref.h5"                               # and one run to t_max
    shutil.copy(out / "ref.h5", old_ref)
    with h5py.File(old_ref, "r+") as f:
        del f.attrs["finished"]
    assert finished_run(specs["ref"], old_ref)
    # stopped on request after one frame: a wall time and a checkpoint, but not its end
    with pytest.raises(SimulationInterrupted):
        simulate(load_scenario(tmp_path / "tiny.toml"), out / "cut.h5", progress=False,
                 stop_requested=lambda: True)
    assert run_wall_time(out / "cut.h5") is not None
    assert finished_run(specs["ref"], out / "ref.h5")
    assert finished_run(specs["stops"], out / "stops.h5")
    assert not finished_run(specs["cut"], out / "cut.h5")
    assert not finished_run(specs["stops"], out / "ref.h5")          # another scenario
    assert not finished_run(specs["ref"], out / "gone.h5")

    from flowpost.engine.studies.sweep_runner import sweep_status

    states = {s.name: s for s in sweep_status(sweep, out)}
    assert states["ref"].state == "done" and "did not make" in states["ref"].note
    assert states["cut"].state == "running"

    mtimes = {n: (out / f"{n}.h5").stat().st_mtime_ns for n in ("ref", "stops")}
    walls = {n: run_wall_time(out / f"{n}.h5") for n in ("ref", "stops")}
    runs = run_sweep(sweep, out, client=client, metrics=_metrics, threads=1)["runs"]
    assert runs["ref"]["action"] == runs["stops"]["action"] == "measured"
    assert runs["cut"]["action"] == "resumed" and runs["cut"]["status"] == "done"
    for n in ("ref", "stops"):
        assert (out / f"{n}.h5").stat().st_mtime_ns == mtimes[n]        # not rerun
    rows = {r["name"]: r for r in json.loads((out / "results.json").read_text())["rows"]}
    assert rows["ref"]["n_frames_measured"] == 7 and rows["stops"]["n_frames_measured"] == 3
    assert rows["ref"]["wall_s"] == pytest.approx(walls["ref"], abs=1e-3)
    assert rows["cut"]["n_frames_measured"] == 7


def test_threads_must_be_a_positive_integer(tmp_path):
    path = _write(tmp_path, {"ref": []})
    with pytest.raises(ValueError, match="threads is 0; expected an integer >= 1"):
        run_sweep(path, tmp_path / "o", threads=0)


def test_cli_sweep_threads(tmp_path, capsys):
    from flowpost.cli import main

    path = _write(tmp_path, {"ref": []})
    assert main(["sweep", str(path), "-o", str(tmp_path / "o"), "--workers", "1",
                 "--threads", "1"]) == 0
    assert "1 of 1 runs done" in capsys.readouterr().out
    assert main(["sweep", str(path), "-o", str(tmp_path / "o"), "--threads", "0"]) == 2
    assert "--threads is 0; expected at least 1" in capsys.readouterr().err


_SHARE = r"""
import importlib, json, sys
import numba
# the modules, not the package's functions of the same names
sim = importlib.import_module("flowpost.engine.run.simulate")
sweep = importlib.import_module("flowpost.engine.studies.sweep_runner")
threads = importlib.import_module("flowpost.engine.dem.threads")
from flowpost.engine.studies.sweep_runner import load_sweep

seen = []
def fake_simulate(sc, out, **kw):  # records what the run would have run on
    seen.append([threads.governor() is not None, numba.get_num_threads()])
sim.simulate = fake_simulate
sim.run_wall_time = lambda out: 1.0
spec = load_sweep(sys.argv[1]).runs[0]
for n, adaptive in ((2, True), (2, False), (1, True)):
    rec = sweep._run_one(spec, sys.argv[2], False, n, adaptive=adaptive)
    assert rec["status"] == "done", rec
print(json.dumps(seen))
"""


def test_a_workers_default_share_adapts_and_an_explicit_count_is_fixed(tmp_path):
    # in a child with two Numba threads: the suite's own workers may have one
    import os
    import subprocess
    import sys

    path = _write(tmp_path, {"ref": []})
    env = dict(os.environ, NUMBA_NUM_THREADS="2")
    out = subprocess.run([sys.executable, "-c", _SHARE, str(path), str(tmp_path)], env=env,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    # the default share (adaptive) runs under a governor; --threads 2 is fixed; one thread
    # has nothing to adapt
    assert json.loads(out.stdout.strip().splitlines()[-1]) == [[True, 2], [False, 2],
                                                               [False, 1]]


def test_the_sweep_s_own_cluster_has_no_heartbeat_deadline():
    """A sweep's workers stopped for a while (kill -STOP, a suspended laptop) must not be
    restarted for their missed heartbeats, which would throw away their runs' steps since the
    last checkpoint: the sweep's LocalCluster has no worker-ttl, where Dask's default has one."""
    import dask
    from dask.distributed import Client

    from flowpost.engine.studies.sweep_runner import local_cluster

    assert dask.config.get("distributed.scheduler.worker-ttl") is not None   # Dask's default
    cluster = local_cluster(1)
    try:
        with Client(cluster) as c:
            assert len(c.scheduler_info()["workers"]) == 1
        assert cluster.scheduler.worker_ttl is None
        assert "worker-ttl" not in cluster.scheduler.periodic_callbacks
    finally:
        cluster.close()
    assert dask.config.get("distributed.scheduler.worker-ttl") is not None   # left as it was
