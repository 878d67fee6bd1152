"""engine.calibrate: parameters that made synthetic drop-test trajectories are recovered.

The synthetic "measurements" are engine.drop_test trajectories of four impacts from different
orientations and velocities (about 2 m/s, as in the paper's calibration, Sect. 3.2), sampled at
1,000 frames per second like the paper's cameras, with Gaussian noise added. The fit starts away
from the truth; e_n^2 and mu* must come back within 5 %. The stiffnesses barely change a
trajectory (paper Sect. 3.2), so they are only required to be finite and positive.
"""

from __future__ import annotations

import numpy as np
import pytest

import engine
from engine.calibrate import CalibrationResult, calibrate, trajectory_residuals
from flowpost import quaternion as quat

TRUE = {"kn": 1e5, "en2": 0.53, "kt": 4.2e4, "mu": 0.46}
DT = 2e-5

IMPACTS = [
    # (orientation axis, angle rad, velocity m/s, angular velocity rad/s)
    ((1.0, 0.0, 0.0), 0.0, (0.0, -2.0, 0.0), (0.0, 0.0, 0.0)),
    ((1.0, 0.0, 0.0), 0.5, (1.2, -1.6, 0.0), (0.0, 0.0, 0.0)),
    ((0.0, 0.0, 1.0), 0.35, (0.8, -1.8, 0.6), (0.0, 5.0, 0.0)),
    ((1.0, 1.0, 0.0), 0.8, (-1.0, -1.7, 0.4), (3.0, 0.0, -4.0)),
]


def _impacts(params, noise_seed=None):
    rng = np.random.default_rng(noise_seed)
    out = []
    for axis, angle, v, w in IMPACTS:
        q = quat.from_axis_angle(np.asarray(axis) / np.linalg.norm(axis), angle)
        ds = engine.drop_test(height=0.004, orientation=q, velocity=v, angular_velocity=w,
                              contact=params, duration=0.03, dt=DT, output_interval=1e-3)
        if noise_seed is not None:
            ds = ds.copy(deep=True)
            for name, sigma in (("position", 2e-4), ("velocity", 0.02),
                                ("angular_velocity", 0.5), ("orientation", 2e-3)):
                values = ds[name].values
                # Keep the first sample exact: it is the replay's initial state.
                values[1:] += rng.normal(scale=sigma, size=values[1:].shape)
        out.append(ds)
    return out


@pytest.fixture(scope="module")
def noisy():
    return _impacts(TRUE, noise_seed=7)


def test_residuals_vanish_at_the_parameters_that_made_a_clean_trajectory():
    clean = _impacts(TRUE)[:2]
    r = trajectory_residuals(clean, TRUE, dt=DT)
    # Replaying with the same parameters, dt and initial state repeats the same arithmetic.
    assert np.max(np.abs(r)) < 1e-6
    other = dict(TRUE, en2=0.3)
    assert np.max(np.abs(trajectory_residuals(clean, other, dt=DT))) > 1.0


@pytest.mark.slow  # about 350 evaluations of four drop tests: 30-50 s on two shared cores
def test_recovers_en2_and_mu_from_four_noisy_impacts(noisy):
    fit = calibrate(noisy, initial={"kn": 1.5e5, "en2": 0.35, "kt": 3e4, "mu": 0.3}, dt=DT)
    assert isinstance(fit, CalibrationResult)
    assert fit.params["en2"] == pytest.approx(TRUE["en2"], rel=0.05)
    assert fit.params["mu"] == pytest.approx(TRUE["mu"], rel=0.05)
    for k in ("kn", "kt"):
        assert np.isfinite(fit.params[k]) and fit.params[k] > 0
    # The noise is known, so the cost at the optimum is about half the number of residuals
    # times the mean squared ratio of noise to weight; it must at least be far below the
    # starting cost.
    start = trajectory_residuals(noisy, {"kn": 1.5e5, "en2": 0.35, "kt": 3e4, "mu": 0.3}, dt=DT)
    assert fit.cost < 0.25 * 0.5 * float(np.sum(start ** 2))
    assert fit.stderr["en2"] > 0 and fit.stderr["mu"] > 0
    # The true values should lie within a few standard errors.
    assert abs(fit.params["en2"] - TRUE["en2"]) < 5 * fit.stderr["en2"] + 0.01


def test_bad_input_is_refused(noisy):
    with pytest.raises(ValueError, match="empty"):
        calibrate([])
    with pytest.raises(ValueError, match="not a contact parameter"):
        calibrate(noisy[:1], initial={"friction": 0.3})
    with pytest.raises(ValueError, match="within its bounds"):
        calibrate(noisy[:1], initial={"en2": 1.5})
    broken = noisy[0].drop_vars("velocity")
    with pytest.raises(ValueError, match="no 'velocity'"):
        calibrate([broken])


def test_calibrate_command_reads_netcdf_trajectories(tmp_path):
    import subprocess
    import sys

    files = []
    for k, ds in enumerate(_short_impacts()):
        path = tmp_path / f"impact{k}.nc"
        ds.to_netcdf(path)
        files.append(str(path))
    res = subprocess.run([sys.executable, "-m", "flowpost.cli", "calibrate", *files,
                          "--contact", "brick_brick", "--initial", "en2=0.3", "--dt", str(DT)],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert "2 trajectories" in res.stdout
    line = next(x for x in res.stdout.splitlines() if "contact.brick_brick.en2=" in x)
    assert float(line.split("=")[-1]) == pytest.approx(TRUE["en2"], rel=0.05)
    bad = subprocess.run([sys.executable, "-m", "flowpost.cli", "calibrate",
                          str(tmp_path / "none.nc")], capture_output=True, text=True)
    assert bad.returncode == 2 and "none.nc" in bad.stderr


def _short_impacts():
    out = []
    for axis, angle, v, w in IMPACTS[:2]:
        q = quat.from_axis_angle(np.asarray(axis) / np.linalg.norm(axis), angle)
        out.append(engine.drop_test(height=0.002, orientation=q, velocity=v,
                                    angular_velocity=w, contact=TRUE, duration=0.012, dt=DT,
                                    output_interval=1e-3))
    return out
