"""Energy budgets: analytic single-body energies, the synthetic run's exact budget, shares."""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

from flowpost.core.quaternion import from_axis_angle
from flowpost.data import make_run_file
from flowpost.energy import (
    DISSIPATION_NAMES,
    GRAVITY,
    balance_residual,
    dissipation_shares,
    energy_series,
    frame_energies,
    segment_dissipation,
    with_budget,
)
from flowpost.io import open_run


def test_rotation_energy_uses_the_body_axes():
    # turned 90 deg about lab z, body x points along lab y; spinning about lab y at w rad/s is a
    # spin about body x: E = I_x w^2 / 2
    inertia = np.array([[2.0, 5.0, 7.0]])
    q = from_axis_angle(np.array([[0.0, 0.0, 1.0]]), np.array([math.pi / 2]))
    e = frame_energies([1.0], inertia, [[0, 0, 0]], [[0, 0, 0]], [[0, 3.0, 0]], q)
    assert e["kinetic_rotation"] == pytest.approx(0.5 * 2.0 * 9.0)
    # unturned: the same spin is about body y
    e = frame_energies([1.0], inertia, [[0, 0, 0]], [[0, 0, 0]], [[0, 3.0, 0]], [[1, 0, 0, 0]])
    assert e["kinetic_rotation"] == pytest.approx(0.5 * 5.0 * 9.0)


def test_translation_and_potential():
    e = frame_energies([2.0, 1.0], np.ones((2, 3)), [[0, 1.0, 0], [0, -2.0, 0]],
                       [[1.0, 2.0, 3.0], [0, 0, 4.0]])
    assert e["potential"] == pytest.approx(2 * GRAVITY * 1 - 1 * GRAVITY * 2)
    assert (e["kinetic_x"], e["kinetic_y"], e["kinetic_z"]) == pytest.approx((1.0, 4.0, 9 + 8))
    assert math.isnan(e["kinetic_rotation"])


def test_synthetic_run_budget_closes(tmp_path):
    path = make_run_file(tmp_path / "r.h5", n_frames=6, n_particles=30, seed=2)
    with open_run(path) as run:
        e = energy_series(run)
        seg = segment_dissipation(run.dissipation_by_segment)
    assert e.attrs["energy_source"] == "file"
    # make_run_file books every joule of lost kinetic energy as dissipation
    assert float(np.abs(e.residual).max()) < 1e-9 * float(e.kinetic.max())
    # motion stops at the last frame: all initial kinetic energy is dissipated
    assert float(e.kinetic[-1]) == pytest.approx(0.0, abs=1e-12)
    assert float(e.dissipated[-1]) == pytest.approx(float(e.kinetic[0]))
    s = dissipation_shares(e)
    # the generator's shares (its docstring): 60/20/15/5 %
    assert s["bs_tangential"] == pytest.approx(0.60)
    assert s["bb_tangential"] == pytest.approx(0.20)
    assert s["bs_normal"] == pytest.approx(0.15)
    assert s["brick_substrate"] == pytest.approx(0.75)
    assert s["friction"] == pytest.approx(0.80)
    # the segments hold the same joules as the totals
    assert float(seg.sum()) == pytest.approx(float(e.dissipated[-1]))
    assert seg.dims == ("segment", "mechanism")
    # the potential energy is constant here, so the released energy is the peak kinetic energy
    assert balance_residual(e) < 1e-9


def test_recomputed_energies_match_the_file(tmp_path):
    a = make_run_file(tmp_path / "a.h5", n_frames=5, n_particles=25, seed=4)
    b = make_run_file(tmp_path / "b.h5", n_frames=5, n_particles=25, seed=4, energy=False)
    with open_run(a) as ra, open_run(b) as rb:
        ea, eb = energy_series(ra), energy_series(rb)
    assert eb.attrs["energy_source"] == "recomputed"
    assert "dissipated" not in eb
    for k in ("potential", "kinetic_x", "kinetic_y", "kinetic_z", "kinetic_rotation"):
        np.testing.assert_allclose(eb[k], ea[k], rtol=1e-10, atol=1e-12, err_msg=k)
    assert math.isnan(balance_residual(eb))
    assert dissipation_shares(eb) == {}


def test_budget_residual_detects_missing_energy():
    ds = xr.Dataset({"potential": ("time", [10.0, 6.0, 2.0]),
                     "kinetic_x": ("time", [0.0, 3.0, 0.0]),
                     DISSIPATION_NAMES[0]: ("time", [0.0, 1.0, 7.0])})
    out = with_budget(ds)
    # E = 10, 10, 9: one joule is missing at the end, of 8 J released
    np.testing.assert_allclose(out.residual, [0.0, 0.0, -1.0])
    assert balance_residual(out) == pytest.approx(1 / 8)


def test_segment_dissipation_rejects_wrong_dims():
    with pytest.raises(ValueError, match="by_segment"):
        segment_dissipation(xr.DataArray(np.zeros((2, 3)), dims=("time", "x")))
    assert segment_dissipation(None) is None


def test_rotation_energy_matches_the_naive_sum():
    from flowpost.core.quaternion import normalise
    from tests.flowpost import naive

    rng = np.random.default_rng(1)
    n = 40
    inertia = rng.random((n, 3))
    omega = rng.standard_normal((n, 3))
    q = normalise(rng.standard_normal((n, 4)))
    e = frame_energies(np.ones(n), inertia, np.zeros((n, 3)), np.zeros((n, 3)), omega, q)
    assert e["kinetic_rotation"] == pytest.approx(naive.rotational_energy(inertia, omega, q))
