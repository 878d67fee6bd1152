"""flowpost.engine.studies.calibrate: contact parameters and their uncertainty from synthetic
impacts.

The synthetic "measurements" are engine.drop_test / engine.studies.drop_test.impact trajectories
sampled at 1,000 frames/s like the paper's cameras (Sect. 3.2), with Gaussian noise on positions
(m) and orientations (a small lab-frame rotation, rad); velocities are dropped, as a lab would
derive them from the poses. Each impact starts 10 frames or more before the contact, so its initial
state (a nuisance the fit estimates) is constrained by free flight.
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest

from flowpost import engine
from flowpost.core import quaternion as quat
from flowpost.engine.studies.calibrate import (
    Calibration,
    ContactFit,
    calibrate,
    fit_impacts,
    jackknife,
    poses_from_markers,
    trajectory_residuals,
)
from flowpost.engine.studies.drop_test import FixedBrick, impact
from tests._progress import run_watched

TRUE = {"kn": 1e5, "en2": 0.53, "kt": 4.2e4, "mu": 0.46}
DT = 1e-5
SIGMA = {"position": 2e-4, "orientation": 2e-3}

IMPACTS = [
    # (orientation axis, angle rad, velocity m/s, angular velocity rad/s)
    ((1.0, 0.0, 0.0), 0.0, (0.3, -2.0, 0.0), (0.0, 0.0, 0.0)),
    ((1.0, 0.0, 0.0), 0.5, (1.2, -1.6, 0.0), (0.0, 0.0, 0.0)),
    ((0.0, 0.0, 1.0), 0.35, (0.8, -1.8, 0.6), (0.0, 5.0, 0.0)),
    ((1.0, 1.0, 0.0), 0.8, (-1.0, -1.7, 0.4), (3.0, 0.0, -4.0)),
]


def _clean(params=TRUE, height=0.02, duration=0.04, impacts=IMPACTS):
    out = []
    for axis, angle, v, w in impacts:
        q = quat.from_axis_angle(np.asarray(axis) / np.linalg.norm(axis), angle)
        out.append(engine.drop_test(height=height, orientation=q, velocity=v,
                                    angular_velocity=w, contact=params, duration=duration,
                                    dt=DT, output_interval=1e-3))
    return out


def _noisy(clean, seed, scale=1.0):
    rng = np.random.default_rng(seed)
    out = []
    for ds in clean:
        ds = ds.copy(deep=True)
        ds.position.values[:] += rng.normal(scale=scale * SIGMA["position"],
                                            size=ds.position.shape)
        rot = rng.normal(scale=scale * SIGMA["orientation"], size=(len(ds.time), 3))
        ds.orientation.values[:] = [
            quat.multiply(quat.from_axis_angle(r / np.linalg.norm(r), np.linalg.norm(r)), q)
            for r, q in zip(rot, ds.orientation.values, strict=True)]
        out.append(ds.drop_vars(["velocity", "angular_velocity"]))
    return out


def test_free_flight_gives_the_starting_state_of_a_clean_trajectory():
    # A brick without spin flies on a parabola: the ballistic fit of its frames before the
    # impact is exact, so replaying with the true parameters leaves only round-off.
    # With the replay stepped as the data were made (contact_dt = dt), it is the same
    # computation; a finer step in contact moves the flat landing of the first impact, whose
    # tipping after the contact hangs on which corners meet the plane first.
    clean = _clean(impacts=IMPACTS[:2])
    r = trajectory_residuals(clean, TRUE, noise=SIGMA, dt=DT, contact_dt=DT)
    assert np.max(np.abs(r)) < 1e-3
    other = dict(TRUE, en2=0.3)
    assert np.max(np.abs(trajectory_residuals(clean, other, noise=SIGMA, dt=DT,
                                              contact_dt=DT))) > 10.0


def test_markers_give_back_the_poses():
    ds = _clean(impacts=IMPACTS[3:])[0]
    body = np.array([[0.012, 0.002, 0.0], [-0.01, 0.003, 0.004], [0.0, -0.003, -0.006],
                     [0.005, 0.0, 0.006]])
    markers = np.array([quat.rotate(q, body) + p for p, q in
                        zip(ds.position.values, ds.orientation.values, strict=True)])
    p, q = poses_from_markers(markers, body)
    np.testing.assert_allclose(p, ds.position.values, atol=1e-12)
    sign = np.sign(np.sum(q * ds.orientation.values, axis=1))
    np.testing.assert_allclose(q * sign[:, None], ds.orientation.values, atol=1e-10)


def test_one_noisy_class_gives_intervals_and_flags():
    data = _noisy(_clean(impacts=IMPACTS[1:3]), seed=3)
    fit = fit_impacts(data, initial=TRUE, search=False, dt=DT, contact_dt=DT, max_nfev=15,
                      workers=1)
    assert isinstance(fit, ContactFit)
    # Estimated noise: within a factor of 3 of the truth (the orientation misfit also holds
    # the replay's step-scale roughness, see the module notes).
    assert 0.5 < fit.noise["position"] / SIGMA["position"] < 3.0
    for k in ("en2", "mu"):
        lo, hi = fit.interval[k]
        assert lo < fit.params[k] < hi
    assert fit.correlation.shape == (4, 4)
    np.testing.assert_allclose(np.diag(fit.correlation), 1.0)
    text = str(fit)
    assert "correlations" in text and "95%" in text


def test_brick_brick_impacts_on_a_fixed_brick():
    target = FixedBrick(position=(0.0, 0.004, 0.0))
    bb = dict(TRUE, en2=0.13, mu=0.86, kt=2.7e4)
    runs = [impact(position=(0.002, 0.03, 0.0), orientation=quat.from_axis_angle([1, 0, 0], 0.2),
                   velocity=(0.2, -1.5, 0.0), contact=bb, target=target, duration=0.03, dt=DT,
                   output_interval=1e-3)]
    assert runs[0].attrs["target_position"][1] == pytest.approx(0.004)
    res = calibrate(None, runs, initial=bb, search=False, dt=DT, contact_dt=DT, noise=SIGMA,
                    max_nfev=8, workers=1)
    assert isinstance(res, Calibration) and res.brick_substrate is None
    assert res.brick_brick.params["en2"] == pytest.approx(0.13, abs=0.02)
    assert "brick_brick" in res.table()


def test_bad_input_is_refused():
    data = _clean(impacts=IMPACTS[:1], duration=0.02)
    with pytest.raises(ValueError, match="empty"):
        fit_impacts([])
    with pytest.raises(ValueError, match="both empty"):
        calibrate([], None)
    with pytest.raises(ValueError, match="not a contact parameter"):
        fit_impacts(data, initial={"friction": 0.3})
    with pytest.raises(ValueError, match="within its bounds"):
        fit_impacts(data, initial={"en2": 1.5})
    with pytest.raises(ValueError, match="neither position"):
        fit_impacts([data[0].drop_vars("orientation")])
    with pytest.raises(ValueError, match="before the impact"):
        fit_impacts([engine.drop_test(height=0.0, velocity=(0, -1, 0), duration=0.01, dt=DT,
                                      output_interval=1e-3)])
    with pytest.raises(ValueError, match="target_position"):
        fit_impacts(data, contact_class="brick_brick")


# Impacts of generic orientation (a corner first, then the brick rocks onto an edge), as a
# camera would see them: made with a time step of 1e-7 s, finer than any replay's, so the truth
# is not a point where the replay reproduces the data exactly, with 8 frames of free flight
# before the contact.
COVERAGE_IMPACTS = [
    # (orientation quaternion, velocity m/s, angular velocity rad/s)
    ((-0.526, -0.653, 0.108, -0.534), (-0.1, -1.5, 0.3), (-6.0, 0.8, -3.3)),
    ((0.017, 0.022, -0.993, -0.117), (0.87, -1.5, -0.41), (-3.5, 2.2, -3.3)),
    ((0.718, 0.12, -0.542, -0.421), (0.95, -1.5, 0.4), (-5.2, -0.3, -3.5)),
    ((-0.523, -0.405, -0.593, 0.46), (0.76, -1.5, -0.44), (1.2, 2.5, -4.9)),
]
FINE_DT = 1e-7


def _fine_clean(impacts, duration=0.028):
    return [engine.drop_test(height=0.015, orientation=q, velocity=v, angular_velocity=w,
                             contact=TRUE, duration=duration, dt=FINE_DT,
                             output_interval=1e-3) for q, v, w in impacts]


def _coverage(clean, seeds, scale=1.0, **options):
    """Fits of ``clean`` + noise over seeds: estimates, interval hits, standard errors."""
    est = {k: [] for k in TRUE}
    hits = {k: 0 for k in TRUE}
    se = {k: [] for k in TRUE}
    for seed in seeds:
        fit = fit_impacts(_noisy(clean, seed, scale), initial=TRUE, search=False, dt=DT,
                          workers=1, **options)
        for k in TRUE:
            est[k].append(fit.params[k])
            se[k].append(fit.stderr[k])
            lo, hi = fit.interval[k]
            hits[k] += lo <= TRUE[k] <= hi
    return ({k: np.asarray(v) for k, v in est.items()}, hits,
            {k: np.asarray(v) for k, v in se.items()})


def _assert_covered(est, hits, n, names=("en2", "mu")):
    for k in names:
        # A 95 % interval misses the truth with probability 0.05: over n = 20 fits, 4 misses
        # or more has a probability of 1.6 % (binomial), so 80 % coverage or more is required.
        assert 0.8 <= hits[k] / n <= 1.0, (k, hits[k], n)
        # Unbiased: the mean estimate within 3 standard errors of the mean of the truth.
        e = est[k]
        assert abs(e.mean() - TRUE[k]) < 3 * e.std(ddof=1) / np.sqrt(n), (k, e.mean(), e.std())


def test_intervals_cover_the_truth():
    # 20 seeded noise realisations of two impacts (one set of noiseless trajectories, 20
    # noises) at 1 mm and 0.01 rad, replayed with 1e-6 s in contact: the replay's jitter in
    # units of the noise goes as contact_dt / sigma, so this is the default 2.5e-7 s at
    # 0.2 mm (flowpost/engine/calibrate.py notes) for a quarter of the cost. Each fit starts at the
    # truth (Table 1 values and the trajectories' own initial states, the drop_test
    # attributes) with the noise given, and takes at most 5 evaluations: the local optimum
    # near the truth and its Wald intervals are what this checks. The search from a
    # free-flight start with the noise estimated is the larger check below
    # (FLOWPOST_CALIBRATION_COVERAGE).
    n = 20
    est, hits, _ = _coverage(_fine_clean(COVERAGE_IMPACTS[:2]), range(n), scale=5.0,
                             noise={k: 5.0 * v for k, v in SIGMA.items()}, contact_dt=1e-6,
                             max_nfev=5)
    _assert_covered(est, hits, n)


def test_stiffnesses_are_flagged_when_the_data_cannot_pin_them():
    # Eight times the camera noise makes every standard error about eight times larger (the
    # Jacobian of the whitened residuals scales as 1 / sigma). At 0.2 mm the two impacts pin
    # kn and kt to a standard error of 3-8 % (20 seeds), so here to 24 % or more: a 95 %
    # interval wider than exp(2 x 1.96 x 0.24) = 2.6 times, flagged; en2's 0.004 becomes
    # about 0.03, an interval of +/- 0.06, within the +/- 25 % (0.13) that counts as pinned.
    data = _noisy(_fine_clean(COVERAGE_IMPACTS[:2]), seed=11, scale=8.0)
    fit = fit_impacts(data, initial=TRUE, search=False, dt=DT, max_nfev=4, contact_dt=1e-6,
                      noise={k: 8.0 * v for k, v in SIGMA.items()}, workers=1)
    assert not fit.identified["kn"] and not fit.identified["kt"]
    assert fit.interval["kn"][1] / fit.interval["kn"][0] > 2.0
    assert fit.identified["en2"]
    assert "not identified" in str(fit)


def test_jackknife_leaves_each_impact_out():
    # Three impacts at 1 mm: each leave-one-out refit uses two of them, so it moves from the
    # full fit by about a standard error times sqrt(1/2) (the jackknife's own spread); 4
    # standard errors bound it, and the jackknife standard error of en2 is finite, positive.
    data = _noisy(_fine_clean(COVERAGE_IMPACTS[:3]), seed=2, scale=5.0)
    options = {"dt": DT, "contact_dt": 1e-6, "max_nfev": 4, "workers": 1}
    fit = fit_impacts(data, initial=TRUE, search=False,
                      noise={k: 5.0 * v for k, v in SIGMA.items()}, **options)
    jk = jackknife(data, fit, **options)
    for k in ("en2", "mu"):
        assert jk[k].shape == (3,)
        assert np.all(np.abs(jk[k] - fit.params[k]) < 4 * fit.stderr[k]), (k, jk[k])
    assert 0 < jk["stderr"]["en2"] < np.inf
    with pytest.raises(ValueError, match="at least 3"):
        jackknife(data[:2], fit)


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("FLOWPOST_CALIBRATION_COVERAGE"),
                    reason="about 40 s per realisation; set FLOWPOST_CALIBRATION_COVERAGE=N")
def test_intervals_cover_the_truth_from_a_free_flight_start():
    # As above over N realisations of four impacts at the camera noise (0.2 mm, 2 mrad), the
    # way a lab's data are fitted: the initial states from the free flight before the impact
    # (no initial-state attributes), the noise estimated from the residuals, the default
    # replay step in contact, the fit run to convergence.
    n = int(os.environ["FLOWPOST_CALIBRATION_COVERAGE"])
    clean = _fine_clean(COVERAGE_IMPACTS)
    for ds in clean:
        for key in [k for k in ds.attrs if k.startswith("initial_")]:
            del ds.attrs[key]
    est, hits, _ = _coverage(clean, range(n))
    _assert_covered(est, hits, n)


def test_calibrate_command_reads_netcdf_and_csv(tmp_path):
    data = _noisy(_clean(impacts=IMPACTS[1:2], duration=0.025), seed=1)
    nc = tmp_path / "impact0.nc"
    data[0].to_netcdf(nc)
    csv = tmp_path / "impact0.csv"
    d = data[0]
    table = np.column_stack([d.time.values, d.position.values, d.orientation.values])
    np.savetxt(csv, table, delimiter=",", header="time,x,y,z,qw,qx,qy,qz", comments="")
    for path in (nc, csv):
        res = run_watched([sys.executable, "-m", "flowpost.cli", "calibrate", str(path),
                           "--no-search", "--noise", "2e-4,2e-3", "--dt", str(DT),
                           "--contact-dt", str(DT), "--jackknife", "--workers", "1",
                           "--no-progress",
                           "--initial", "en2=0.5", "--initial", "mu=0.45"])
        assert res.returncode == 0, res.stderr
        assert "Table 1 rows" in res.stdout and "correlations" in res.stdout
        assert "jackknife skipped (1 impacts" in res.stdout
        line = next(x for x in res.stdout.splitlines()
                    if "contact.brick_substrate.en2=" in x)
        assert float(line.split("=")[-1]) == pytest.approx(TRUE["en2"], abs=0.05)
    bad = run_watched([sys.executable, "-m", "flowpost.cli", "calibrate",
                       str(tmp_path / "none.nc")])
    assert bad.returncode == 2 and "none.nc" in bad.stderr


def test_the_replay_step_is_not_the_data_s_own():
    # A synthetic trajectory records the step it was made with (here 1e-7 s, finer than any
    # replay): the replay keeps its own steps, 1e-5 s in flight and CONTACT_DT near the
    # plane (flowpost/engine/impact_replay.py, "The replay's time step in free flight").
    from flowpost.engine.studies.impact_replay import CONTACT_DT, DEFAULT_DT, read_impact

    ds = _clean(impacts=IMPACTS[:1], duration=0.02)[0]
    ds.attrs["dt"] = 1e-7
    imp = read_impact(ds, 0, "trajectories", "brick_substrate", None)
    assert imp.dt == pytest.approx(DEFAULT_DT)
    assert imp.dt / imp.ratio == pytest.approx(CONTACT_DT)
    assert read_impact(ds, 0, "trajectories", "brick_substrate", 2e-5).dt == pytest.approx(2e-5)


def test_bad_workers_and_options_are_refused():
    data = _clean(impacts=IMPACTS[:1], duration=0.02)
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="workers"):
            fit_impacts(data, workers=bad)
    with pytest.raises(ValueError, match="max_nfev"):
        fit_impacts(data, max_nfev=0)
    with pytest.raises(ValueError, match="option"):
        calibrate(data, nfev=3)


def test_stop_ends_the_fit_with_the_best_fit_so_far():
    data = _noisy(_clean(impacts=IMPACTS[1:2], duration=0.025), seed=1)
    options = {"initial": {"en2": 0.45, "mu": 0.4}, "search": False, "dt": DT,
               "contact_dt": DT, "noise": SIGMA, "workers": 1}
    # Asked at once: nothing replayed, the start returned, no standard errors.
    fit = fit_impacts(data, stop=lambda: True, **options)
    assert fit.interrupted and not fit.success and fit.replays == 0
    assert fit.params["en2"] == pytest.approx(0.45) and np.isinf(fit.stderr["en2"])
    assert "not converged: interrupted" in str(fit) and "nothing evaluated" in fit.message
    # Asked (once before each batch of replays and between two replays) 40 times: a Jacobian
    # (14 replays) is done by then, and the fit is the last point with one, with its
    # standard errors.
    asked = []
    seen = []

    def stop():
        asked.append(1)
        return len(asked) > 40

    fit = fit_impacts(data, stop=stop, progress=seen.append, **options)
    assert fit.interrupted and not fit.success
    assert fit.jacobians >= 1 and np.isfinite(fit.stderr["en2"]) and np.isfinite(fit.cost)
    assert "the last point with a Jacobian" in fit.message
    assert seen and seen[-1].stage == "done" and seen[-1].replays == fit.replays
    assert all(p.contact_class == "brick_substrate" for p in seen)
    full = fit_impacts(data, max_nfev=8, **options)
    assert not full.interrupted and "interrupted" not in str(full)
    assert full.replays > fit.replays


_PLAIN_SCRIPT = """
import resource, sys
import xarray as xr
from flowpost.engine.studies.calibrate import fit_impacts

data = [xr.load_dataset(p) for p in sys.argv[1:]]
fit = fit_impacts(data, initial={"en2": 0.45, "mu": 0.4}, search=False, dt=1e-5,
                  contact_dt=1e-5, noise={"position": 2e-4, "orientation": 2e-3}, max_nfev=6,
                  workers=2)
print("params", *[fit.params[k].hex() for k in ("kn", "en2", "kt", "mu")])
print("cost", fit.cost.hex(), fit.replays)
print("children", resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime > 0)
"""


def test_parallel_replays_give_the_serial_numbers_from_a_plain_script(tmp_path):
    # A script without `if __name__ == "__main__":` fits with two worker processes ('spawn',
    # which would otherwise run the script again in each worker); every replay is the same
    # computation wherever it runs, so the fit is the serial one to the last bit.
    data = _noisy(_clean(impacts=IMPACTS[1:3], duration=0.025), seed=4)
    paths = []
    for k, ds in enumerate(data):
        paths.append(tmp_path / f"impact{k}.nc")
        ds.to_netcdf(paths[-1])
    script = tmp_path / "plain.py"
    script.write_text(_PLAIN_SCRIPT)
    res = run_watched([sys.executable, str(script), *map(str, paths)], cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    lines = dict(line.split(" ", 1) for line in res.stdout.splitlines())
    assert lines["children"] == "True"            # the replays ran in worker processes
    serial = fit_impacts(data, initial={"en2": 0.45, "mu": 0.4}, search=False, dt=DT,
                         contact_dt=DT, noise=SIGMA, max_nfev=6, workers=1)
    assert lines["params"].split() == [serial.params[k].hex() for k in ("kn", "en2", "kt",
                                                                        "mu")]
    assert lines["cost"].split() == [serial.cost.hex(), str(serial.replays)]


# A cold start, as a new user fits a lab's data: a truth away from Table 1's row (en2 0.53,
# mu 0.46), the fit started from that row with the starting search, the initial states from
# the free flight (no initial-state attributes, no velocities), the noise estimated, the
# default replay steps; the data made at 1e-7 s, finer than the replay's 2.5e-7 s in contact.
COLD_TRUTH = {"kn": 1e5, "en2": 0.4, "kt": 3.5e4, "mu": 0.55}
COLD_IMPACTS = [
    # (orientation quaternion, velocity m/s: 0.5 sideways, angular velocity rad/s: 3)
    ((-0.526, -0.653, 0.108, -0.534), (0.3, -1.5, 0.4), (-2.6, 0.4, -1.4)),
    ((0.017, 0.022, -0.993, -0.117), (-0.45, -1.5, -0.22), (-1.9, 1.2, -1.9)),
    ((0.718, 0.12, -0.542, -0.421), (0.1, -1.5, 0.49), (-2.4, -0.1, -1.7)),
]


def test_a_cold_start_gives_intervals_that_cover_the_truth():
    clean = []
    for q, v, w in COLD_IMPACTS:
        ds = engine.drop_test(height=0.015, orientation=q, velocity=v, angular_velocity=w,
                              contact=COLD_TRUTH, duration=0.028, dt=FINE_DT,
                              output_interval=1e-3)
        for key in [k for k in ds.attrs if k.startswith("initial_")]:
            del ds.attrs[key]
        clean.append(ds)
    fit = fit_impacts(_noisy(clean, seed=7), workers=1)
    assert fit.success and fit.estimated_noise, fit.message
    # The noise put in, recovered (0.2 mm on positions).
    assert 0.8 < fit.noise["position"] / SIGMA["position"] < 1.25
    for k in ("en2", "mu"):
        err = abs(fit.params[k] - COLD_TRUTH[k])
        assert err < 3 * fit.stderr[k] and err < 0.05 * COLD_TRUTH[k], (k, fit.params[k],
                                                                        fit.stderr[k])
        assert fit.identified[k]
    for k in ("kn", "kt"):
        # Within 3 standard errors of log k (the stiffnesses are the weakly pinned pair).
        err = abs(math.log(fit.params[k] / COLD_TRUTH[k]))
        assert err < 3 * fit.stderr[k] / fit.params[k], (k, fit.params[k], fit.stderr[k])


def test_calibrate_command_shows_progress_and_stops_on_ctrl_c(tmp_path):
    import re
    import signal

    from tests._progress import Watched

    # Impacts of another truth than Table 1's row, fitted from that row without the search:
    # several Jacobians to go when the first is done.
    data = _noisy(_clean(params=dict(TRUE, en2=0.4, mu=0.55), impacts=IMPACTS[1:3],
                         duration=0.03), seed=5)
    paths = []
    for k, ds in enumerate(data):
        paths.append(tmp_path / f"impact{k}.nc")
        ds.to_netcdf(paths[-1])
    cmd = [sys.executable, "-m", "flowpost.cli", "calibrate", *map(str, paths), "--no-search",
           "--workers", "2"]
    first = re.compile(r"least squares, round 1: \d+ evaluations, [1-9]\d* Jacobians, "
                       r"\d+ replays; cost [0-9.e+]+")
    with Watched(cmd) as w:
        assert w.wait_until(lambda: any(first.search(x) for x in w.lines("stderr")),
                            "the first Jacobian's progress line"), w.stderr
        # Ctrl-C on a terminal signals the whole process group: the command and its workers.
        os.killpg(w.pid, signal.SIGINT)
        rc = w.wait("the best fit so far after Ctrl-C")
        out, err = w.stdout, w.stderr
    assert rc == 130, (out, err)
    assert "Traceback" not in err
    assert "not converged: interrupted after" in out and "NOT CONVERGED" in out
    assert "the fit did not converge" in err
    line = next(x for x in out.splitlines() if "contact.brick_substrate.en2=" in x)
    assert 0.0 < float(line.split("=")[-1]) < 1.0
    assert re.search(r"en2 = [0-9.]+ +\+/- [0-9.e-]+ +95%", out)    # its standard errors
