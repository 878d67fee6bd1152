"""engine.calibrate: contact parameters and their uncertainty from synthetic impacts.

The synthetic "measurements" are engine.drop_test / engine.drop.impact trajectories sampled at
1,000 frames/s like the paper's cameras (Sect. 3.2), with Gaussian noise on positions (m) and
orientations (a small lab-frame rotation, rad); velocities are dropped, as a lab would derive
them from the poses. Each impact starts 10 frames or more before the contact, so its initial
state (a nuisance the fit estimates) is constrained by free flight.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

import engine
from engine.calibrate import (
    Calibration,
    ContactFit,
    calibrate,
    fit_impacts,
    poses_from_markers,
    trajectory_residuals,
)
from engine.drop import FixedBrick, impact
from flowpost import quaternion as quat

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


def _noisy(clean, seed):
    rng = np.random.default_rng(seed)
    out = []
    for ds in clean:
        ds = ds.copy(deep=True)
        ds.position.values[:] += rng.normal(scale=SIGMA["position"], size=ds.position.shape)
        rot = rng.normal(scale=SIGMA["orientation"], size=(len(ds.time), 3))
        ds.orientation.values[:] = [
            quat.multiply(quat.from_axis_angle(r / np.linalg.norm(r), np.linalg.norm(r)), q)
            for r, q in zip(rot, ds.orientation.values, strict=True)]
        out.append(ds.drop_vars(["velocity", "angular_velocity"]))
    return out


def test_free_flight_gives_the_starting_state_of_a_clean_trajectory():
    # A brick without spin flies on a parabola: the ballistic fit of its frames before the
    # impact is exact, so replaying with the true parameters leaves only round-off.
    clean = _clean(impacts=IMPACTS[:2])
    r = trajectory_residuals(clean, TRUE, noise=SIGMA, dt=DT)
    assert np.max(np.abs(r)) < 1e-3
    other = dict(TRUE, en2=0.3)
    assert np.max(np.abs(trajectory_residuals(clean, other, noise=SIGMA, dt=DT))) > 10.0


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
    fit = fit_impacts(data, initial=TRUE, search=False, dt=DT, max_nfev=15)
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
    res = calibrate(None, runs, initial=bb, search=False, dt=DT, noise=SIGMA, max_nfev=8)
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


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("FLOWPOST_CALIBRATION_COVERAGE"),
                    reason="about 40 s per realisation; set FLOWPOST_CALIBRATION_COVERAGE=N")
def test_intervals_cover_the_truth():
    # Over N seeded noise realisations of four impacts the 95 % intervals of en2 and mu cover
    # the truth in 80-100 % of them, and the estimates scatter about the truth.
    n = int(os.environ["FLOWPOST_CALIBRATION_COVERAGE"])
    clean = _clean()
    est = {"en2": [], "mu": []}
    hits = {"en2": 0, "mu": 0}
    for seed in range(n):
        fit = fit_impacts(_noisy(clean, seed), initial=TRUE, search=False, dt=DT)
        for k in est:
            est[k].append(fit.params[k])
            lo, hi = fit.interval[k]
            hits[k] += lo <= TRUE[k] <= hi
    for k in est:
        assert 0.8 <= hits[k] / n <= 1.0, (k, hits[k], n)
        e = np.asarray(est[k])
        assert abs(e.mean() - TRUE[k]) < 3 * e.std(ddof=1) / np.sqrt(n) + 1e-4


def test_calibrate_command_reads_netcdf_and_csv(tmp_path):
    import subprocess

    data = _noisy(_clean(impacts=IMPACTS[1:2], duration=0.025), seed=1)
    nc = tmp_path / "impact0.nc"
    data[0].to_netcdf(nc)
    csv = tmp_path / "impact0.csv"
    d = data[0]
    table = np.column_stack([d.time.values, d.position.values, d.orientation.values])
    np.savetxt(csv, table, delimiter=",", header="time,x,y,z,qw,qx,qy,qz", comments="")
    for path in (nc, csv):
        res = subprocess.run([sys.executable, "-m", "flowpost.cli", "calibrate", str(path),
                              "--no-search", "--noise", "2e-4,2e-3", "--dt", str(DT),
                              "--initial", "en2=0.5", "--initial", "mu=0.45"],
                             capture_output=True, text=True, timeout=600)
        assert res.returncode == 0, res.stderr
        assert "Table 1 rows" in res.stdout
        line = next(x for x in res.stdout.splitlines()
                    if "contact.brick_substrate.en2=" in x)
        assert float(line.split("=")[-1]) == pytest.approx(TRUE["en2"], abs=0.05)
    bad = subprocess.run([sys.executable, "-m", "flowpost.cli", "calibrate",
                          str(tmp_path / "none.nc")], capture_output=True, text=True)
    assert bad.returncode == 2 and "none.nc" in bad.stderr
