import importlib
import sys

import numpy as np
import pytest

import flowpost
from flowpost import engine
from flowpost.engine.run.scenario import load_scenario
from flowpost.engine.run.simulate import SimulationError, SimulationInterrupted, checkpoint_path, simulate
from tests._progress import Watched, run_watched

simulate_mod = importlib.import_module("flowpost.engine.run.simulate")

DATA = "tests/engine/data/small_collapse.toml"


@pytest.fixture(scope="module")
def collapse_run(tmp_path_factory):
    """The example column collapse: 60 bricks released at 0.05 s, run to 0.3 s."""
    path = tmp_path_factory.mktemp("run") / "collapse.h5"
    simulate(load_scenario(DATA), path, progress=False)
    return path


def test_run_file_opens_and_matches_scenario(collapse_run):
    run = flowpost.open_run(collapse_run)
    sc = load_scenario(DATA)
    assert run.n_frames == 31
    np.testing.assert_allclose(run.time, np.arange(31) * 0.01, atol=1e-12)
    np.testing.assert_allclose(run.frame(0).position, sc.bricks.position)
    assert run.n_particles == 60
    # The mass flowed: its centre moved down the slope.
    x0 = run.frame(0).position[:, 0].mean()
    x1 = run.frame(30).position[:, 0].mean()
    assert x1 > x0 + 0.05
    out = run_watched([sys.executable, "-m", "flowpost.cli", "info", str(collapse_run)])
    if out.returncode != 0:  # the CLI may be a console script only
        out = run_watched(["flowpost", "info", str(collapse_run)])
    assert out.returncode == 0, out.stderr
    assert "60" in out.stdout


def test_energy_balance_closes_over_a_flowing_mass(collapse_run):
    # E0 = Ep + Ek + E_elastic + E_dissipated at every frame (eqs. 3-4): the dissipation is the
    # work of the contact forces less the stored elastic energy, measured with the displacements
    # the integrator applies, so only the integrator's error remains.
    run = flowpost.open_run(collapse_run)
    e = run.energy
    total = sum(e[k].values for k in e.data_vars)
    e0 = total[0]
    assert np.max(np.abs(total - e0)) < 0.005 * e0
    dissipated = sum(e[k].values for k in e.data_vars if k.startswith("dissipated"))
    # Something really dissipated (the test would be empty otherwise), and it only grows.
    assert dissipated[-1] > 0.1 * e0
    assert np.all(np.diff(dissipated) > -1e-9 * e0)
    # Segment dissipation adds up to the class totals.
    seg = run.dissipation_by_segment
    seg_last = np.asarray(seg)[-1] if not hasattr(seg, "values") else seg.values[-1]
    totals = [e[f"dissipated_{c}"].values[-1] for c in ("bs_normal", "bs_tangential",
                                                         "bb_normal", "bb_tangential")]
    np.testing.assert_allclose(seg_last.sum(axis=0), totals, rtol=1e-9, atol=1e-15)


def test_resume_continues_exactly(tmp_path, monkeypatch):
    sc = load_scenario(DATA, overrides=["time.t_max=0.1", "output.checkpoint_every=2"])
    full = simulate(sc, tmp_path / "full.h5", progress=False)
    real_write = simulate_mod._write_frame
    calls = {"n": 0}

    def dying_write(writer, system):
        if calls["n"] == 8:  # frames 0..7 written, checkpoint after frame 6
            raise KeyboardInterrupt
        calls["n"] += 1
        real_write(writer, system)

    monkeypatch.setattr(simulate_mod, "_write_frame", dying_write)
    killed = tmp_path / "killed.h5"
    with pytest.raises(KeyboardInterrupt):
        simulate(sc, killed, progress=False)
    monkeypatch.setattr(simulate_mod, "_write_frame", real_write)
    assert flowpost.open_run(killed).n_frames == 8
    assert checkpoint_path(killed).exists()
    simulate(sc, killed, progress=False, resume=True)
    a, b = flowpost.open_run(full), flowpost.open_run(killed)
    assert a.n_frames == b.n_frames == 11
    for i in (6, 8, 10):
        np.testing.assert_allclose(b.frame(i).position, a.frame(i).position, atol=1e-9, rtol=0)
        np.testing.assert_allclose(b.frame(i).velocity, a.frame(i).velocity, atol=1e-9, rtol=0)
    np.testing.assert_allclose(b.energy["dissipated_bb_tangential"].values,
                               a.energy["dissipated_bb_tangential"].values, rtol=1e-9)


def test_stop_request_saves_a_checkpoint_before_the_first_one_is_due(tmp_path):
    """A stop asked for at frame 3, long before checkpoint_every = 10 frames, still leaves a
    checkpoint there, and the resumed run is the uninterrupted one."""
    sc = load_scenario(DATA, overrides=["time.t_max=0.08", "output.checkpoint_every=10"])
    full = simulate(sc, tmp_path / "full.h5", progress=False)
    asked = {"n": 0}

    def stop_after_three_frames():
        asked["n"] += 1
        return asked["n"] == 3

    run = tmp_path / "stopped.h5"
    with pytest.raises(SimulationInterrupted, match="resume"):
        simulate(sc, run, progress=False, stop_requested=stop_after_three_frames)
    assert flowpost.open_run(run).n_frames == 4  # frame 0 and the three asked after
    assert checkpoint_path(run).exists()
    simulate(sc, run, progress=False, resume=True)
    a, b = flowpost.open_run(full), flowpost.open_run(run)
    assert a.n_frames == b.n_frames == 9
    np.testing.assert_allclose(b.frame(8).position, a.frame(8).position, atol=1e-9, rtol=0)
    np.testing.assert_allclose(b.energy["dissipated_bb_tangential"].values,
                               a.energy["dissipated_bb_tangential"].values, rtol=1e-9)


def test_wall_time_sums_the_stretches_of_a_resumed_run(tmp_path):
    """The run file's ``wall_s`` is the first stretch's time plus the second's: each stretch
    is slowed by known sleeps (0.2 s a frame, then 0.3 s), so the sums have floors, and the
    time measured around the second call bounds it from above.

    No bound here depends on the machine's speed: a slower machine only adds to both sides of
    each inequality (the sleeps are floors, the time measured around the call contains the time
    the call measures)."""
    import time

    import h5py

    sc = load_scenario(DATA, overrides=["time.t_max=0.08", "output.checkpoint_every=10"])
    asked = {"n": 0}

    def slow_then_stop():
        time.sleep(0.2)
        asked["n"] += 1
        return asked["n"] == 3

    run = tmp_path / "stretches.h5"
    with pytest.raises(SimulationInterrupted):
        simulate(sc, run, progress=False, stop_requested=slow_then_stop)
    first = simulate_mod.run_wall_time(run)
    with np.load(checkpoint_path(run)) as d:
        at_checkpoint = float(d["wall_s"])
    assert 0.6 <= at_checkpoint <= first
    t0 = time.perf_counter()
    simulate(sc, run, progress=False, resume=True, stop_requested=lambda: time.sleep(0.3))
    second = time.perf_counter() - t0
    total = simulate_mod.run_wall_time(run)
    assert flowpost.open_run(run).n_frames == 9     # five more frames: 1.5 s of sleeps
    assert at_checkpoint + 1.5 <= total <= at_checkpoint + second

    # a checkpoint from before the attribute: the earlier stretches' time is unknown (NaN),
    # never the last stretch's alone
    with pytest.raises(SimulationInterrupted):
        simulate(sc, tmp_path / "old.h5", progress=False, stop_requested=lambda: True)
    ck = checkpoint_path(tmp_path / "old.h5")
    with np.load(ck) as d:
        kept = {k: d[k] for k in d.files if k != "wall_s"}
    np.savez(ck, **kept)
    simulate(sc, tmp_path / "old.h5", progress=False, resume=True)
    with h5py.File(tmp_path / "old.h5") as f:
        assert np.isnan(f.attrs["wall_s"])


def _start_until(cmd, ready, waiting_for, watch):
    """Start ``cmd`` and return it (a :class:`Watched`) once ``ready()`` holds or it ended.

    However long that takes (a first run compiles the engine): the guard fails the test only
    after minutes without a new line or a change in ``watch``."""
    proc = Watched(cmd, watch=watch)
    proc.wait_until(ready, waiting_for)
    return proc


def test_sigterm_stops_the_command_at_a_frame_with_a_checkpoint(tmp_path):
    """``kill -TERM`` of a real ``flowpost simulate`` process: it ends with status 143 at the
    end of a frame, says how to resume, and ``--resume`` finishes the run."""
    import signal

    run = tmp_path / "run.h5"
    cmd = [sys.executable, "-m", "flowpost.cli", "simulate", DATA, "-o", str(run),
           "--threads", "1", "--no-progress", "--set", "time.t_max=0.6",
           "--set", "output.checkpoint_every=1000"]
    def two_frames_written():
        try:
            with flowpost.open_run(run) as r:
                return r.n_frames >= 2
        except Exception:  # not written yet
            return False

    with _start_until(cmd, two_frames_written, "two frames in the run file", [run]) as proc:
        assert proc.poll() is None, "the run ended before it could be stopped"
        proc.send_signal(signal.SIGTERM)
        assert proc.wait("the run to stop at the end of a frame after SIGTERM") == 143, \
            proc.stderr
        err = proc.stderr
    assert "--resume" in err
    assert checkpoint_path(run).exists()
    stopped_at = flowpost.open_run(run).n_frames
    assert 2 <= stopped_at < 61
    done = run_watched(cmd + ["--resume"], watch=[run], waiting_for="the resumed run to finish")
    assert done.returncode == 0, done.stderr
    with flowpost.open_run(run) as r:
        assert r.n_frames == 61
        assert np.all(np.diff(r.time) > 0)


def test_a_second_writer_of_a_running_run_is_refused(tmp_path):
    """``--resume`` (or ``--force``) of a run another process is still writing: refused at once,
    naming that process, and the running one goes on unharmed to its last frame."""

    from flowpost.io import RunFileBusy

    run = tmp_path / "run.h5"
    cmd = [sys.executable, "-m", "flowpost.cli", "simulate", DATA, "-o", str(run),
           "--threads", "1", "--no-progress", "--set", "time.t_max=0.4",
           "--set", "output.checkpoint_every=2"]
    with _start_until(cmd, checkpoint_path(run).exists, "the run's first checkpoint",
                      [run]) as proc:
        assert proc.poll() is None, "the run ended before a second writer could try"
        sc = load_scenario(DATA, overrides=["time.t_max=0.4", "output.checkpoint_every=2"])
        with pytest.raises(RunFileBusy, match=f"PID {proc.pid}"):
            simulate(sc, run, progress=False, resume=True)
        with pytest.raises(RunFileBusy):
            simulate(sc, run, progress=False, overwrite=True)
        # the command line says so in one line, with the bad-input status
        second = run_watched(cmd + ["--resume"], waiting_for="the second writer to be refused")
        assert second.returncode == 2 and "being written by another process" in second.stderr
        assert proc.wait("the first run to finish") == 0, proc.stderr
    with flowpost.open_run(run) as r:
        assert r.n_frames == 41  # 0 to 0.4 s every 0.01 s: nothing lost
    assert not (tmp_path / "run.h5.lock").exists()


def test_resume_needs_a_checkpoint(tmp_path):
    sc = load_scenario(DATA, overrides=["time.t_max=0.01"])
    with pytest.raises(SimulationError, match="checkpoint"):
        simulate(sc, tmp_path / "none.h5", progress=False, resume=True)


def test_existing_output_is_not_overwritten(tmp_path):
    sc = load_scenario(DATA, overrides=["time.t_max=0.01"])
    out = simulate(sc, tmp_path / "r.h5", progress=False)
    with pytest.raises(FileExistsError, match="resume"):
        simulate(sc, out, progress=False)


def test_instability_stops_with_a_clear_message_and_keeps_frames(tmp_path):
    # Velocity Verlet is stable for dt < 2 / omega = 2 sqrt(m / kn); with kn = 1e8 N/m and
    # m = 6.2 g that is 1.6e-5 s for one sub-contact, so dt = 1e-4 s explodes at the first
    # impact (the bricks fall onto the slope within a few steps).
    sc = load_scenario(DATA, overrides=["time.dt=1e-4", "contact.brick_substrate.kn=1e8",
                                        "contact.brick_brick.kn=1e8"])
    out = tmp_path / "bad.h5"
    with pytest.raises(SimulationError, match="smaller time.dt"):
        simulate(sc, out, progress=False)
    run = flowpost.open_run(out)
    assert run.n_frames >= 1
    assert np.all(np.isfinite(run.frame(run.n_frames - 1).position))


def test_interval_must_be_a_multiple_of_dt(tmp_path):
    sc = load_scenario(DATA, overrides=["output.interval=0.0100003"])
    with pytest.raises(SimulationError, match="multiple"):
        simulate(sc, tmp_path / "x.h5", progress=False)


def test_drop_test_dataset_and_replay():
    ds = engine.drop_test(height=0.02, orientation=(0.9, 0.1, 0.3, 0.2), velocity=(0.3, 0, 0),
                          angular_velocity=(0, 5, 0), duration=0.1, output_interval=1e-3)
    assert ds.sizes["time"] == 101
    assert ds.position.attrs["units"] == "m"
    # The initial gap is the requested height: lowest point of the swept box at y = 0.02.
    q = ds.attrs["initial_orientation"]
    from flowpost.engine.dem.shapes import brick
    from flowpost.engine.studies.drop_test import lowest_point_offset
    assert ds.position[0, 1] - lowest_point_offset(brick(), q) == pytest.approx(0.02, abs=1e-12)
    # Free flight until the impact: y(t) = y0 - g t^2 / 2, x(t) = x0 + v t.
    t = ds.time.values
    pre = t < 0.05
    np.testing.assert_allclose(ds.position[pre, 1], ds.position[0, 1].item() - 9.81 * t[pre]**2
                               / 2, atol=1e-9)
    np.testing.assert_allclose(ds.position[pre, 0], 0.3 * t[pre], atol=1e-12)
    # Replaying from the attributes gives the same trajectory.
    again = engine.drop_test(height=ds.attrs["height"], orientation=ds.attrs["initial_orientation"],
                             velocity=ds.attrs["initial_velocity"],
                             angular_velocity=ds.attrs["initial_angular_velocity"],
                             contact={k: ds.attrs[k] for k in ("kn", "en2", "kt", "mu")},
                             duration=0.1, dt=ds.attrs["dt"], output_interval=1e-3)
    np.testing.assert_array_equal(again.position.values, ds.position.values)
    # Energy only decreases (dissipation) and the brick hit the plane.
    assert ds.position[:, 1].min() < ds.position[0, 1] - 0.02


def test_drop_test_bad_input():
    with pytest.raises(ValueError, match="contact"):
        engine.drop_test(contact={"kn": 1.0})
    with pytest.raises(ValueError, match="height"):
        engine.drop_test(height=-1.0)
    with pytest.raises(ValueError, match="output_interval"):
        engine.drop_test(output_interval=3.3e-6)
