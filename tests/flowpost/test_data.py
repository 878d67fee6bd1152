"""The synthetic-data generators: seeded, and with the properties their docstrings promise."""

import numpy as np
import pytest

from flowpost.data import (
    BRICK_SIZE,
    make_brick_cloud,
    make_moving_front,
    make_packing,
    make_run_file,
)
from flowpost.io import ENERGY_NAMES, open_run


def test_brick_cloud_is_seeded_and_in_region():
    a = make_brick_cloud(50, region=[[0, 1], [2, 3], [4, 5]], seed=3)
    b = make_brick_cloud(50, region=[[0, 1], [2, 3], [4, 5]], seed=3)
    np.testing.assert_array_equal(a.corners, b.corners)
    assert np.all((a.centres >= [0, 2, 4]) & (a.centres <= [1, 3, 5]))
    np.testing.assert_allclose(np.linalg.norm(a.orientation, axis=1), 1.0)
    # corners lie at the half-diagonal from the centre, whatever the orientation
    half_diag = np.linalg.norm(BRICK_SIZE) / 2
    np.testing.assert_allclose(np.linalg.norm(a.corners - a.centres[:, None], axis=2), half_diag)
    assert not np.array_equal(make_brick_cloud(50, seed=4).centres, a.centres)


def test_packing_fills_its_box_exactly():
    p = make_packing((3, 2, 4))
    assert len(p.centres) == 24
    lo, hi = p.corners.reshape(-1, 3).min(0), p.corners.reshape(-1, 3).max(0)
    np.testing.assert_allclose(lo, 0, atol=1e-15)
    np.testing.assert_allclose(hi, np.array([3, 2, 4]) * BRICK_SIZE)
    # no gap: total brick volume equals the box volume
    np.testing.assert_allclose(p.volume.sum(), np.prod(hi - lo))


def test_moving_front_moves_at_its_speeds():
    m = make_moving_front(n_particles=500, n_frames=11, dt=0.1, x_tail0=-1, x_front0=0,
                          v_tail=0.5, v_front=2.0)
    # the foremost of 500 uniform fractions is within 2 % of the length of the front
    gap = m.front - m.x.max(axis=1)
    assert np.all((gap >= 0) & (gap <= 0.02 * (m.front - m.tail)))
    np.testing.assert_allclose(np.diff(m.front) / 0.1, 2.0)
    np.testing.assert_allclose(np.diff(m.tail) / 0.1, 0.5)
    assert np.all((m.x >= m.tail[:, None] - 1e-12) & (m.x <= m.front[:, None] + 1e-12))
    with pytest.raises(ValueError, match="x_front0 > x_tail0"):
        make_moving_front(x_tail0=0, x_front0=-1)


def test_run_file_energy_balance_closes_and_kinematics_agree(tmp_path):
    path = make_run_file(tmp_path / "r.h5", n_frames=11, n_particles=30, seed=2, dt=0.01)
    with open_run(path) as run:
        assert (run.n_frames, run.n_particles) == (11, 30)
        e = run.energy
        assert list(e.data_vars) == list(ENERGY_NAMES)
        total = sum(e[k] for k in ENERGY_NAMES).values
        np.testing.assert_allclose(total, total[0], rtol=1e-12)
        # velocity is the time derivative of position (central differences are exact for the
        # quadratic x(t) of make_run_file)
        x = run.trajectory("position")[:, :, 0]
        v = run.trajectory("velocity")[:, :, 0]
        np.testing.assert_allclose((x[2:] - x[:-2]) / 0.02, v[1:-1], rtol=1e-9)
        # everything stops at the last frame; the kinetic energy went into dissipation
        assert e["kinetic_x"].values[-1] == pytest.approx(0, abs=1e-12)
        seg = run.dissipation_by_segment
        lost = sum(e[k].values[-1] for k in ENERGY_NAMES if k.startswith("dissipated"))
        np.testing.assert_allclose(seg.values[-1].sum(), lost, rtol=1e-9)
        assert np.all(np.diff(seg.values, axis=0) >= -1e-15)


def test_run_file_without_energy(tmp_path):
    path = make_run_file(tmp_path / "r.h5", n_frames=2, n_particles=3, energy=False)
    with open_run(path) as run:
        assert run.energy_names == [] and run.dissipation_by_segment is None


def test_moving_front_accelerates_on_the_slope_and_stops_on_the_plane():
    # front: from rest at X = -1.8 m at 7 m/s^2, X = 0 at t1 = sqrt(2 * 1.8 / 7) with
    # v1 = 7 t1; then -4.5 m/s^2 until it stops at X = v1^2 / 9 m
    m = make_moving_front(n_particles=200, n_frames=251, dt=0.01, x_tail0=-2.2, x_front0=-1.8,
                          v_tail=0.0, v_front=0.0, accel=(4.0, 7.0), decel=4.5, n_stray=30,
                          stray_spread=0.3, seed=3)
    t1 = np.sqrt(2 * 1.8 / 7.0)
    v1 = 7.0 * t1
    on_slope = m.time < t1
    np.testing.assert_allclose(m.front[on_slope], -1.8 + 3.5 * m.time[on_slope] ** 2)
    np.testing.assert_allclose(m.front_speed[on_slope], 7.0 * m.time[on_slope])
    s = m.time[~on_slope] - t1
    moving = s < v1 / 4.5
    np.testing.assert_allclose(m.front[~on_slope][moving], v1 * s[moving] - 2.25 * s[moving] ** 2)
    np.testing.assert_allclose(m.front[-1], v1**2 / 9.0)
    assert m.front_speed[-1] == 0.0 and abs(m.front_speed.max() - 5.0) < 0.05
    # strays: ahead of the front, within the spread, at most 2 in any 1 cm of x
    strays = m.x[:, 200:] - m.front[:, None]
    assert np.all((strays > 0) & (strays <= 0.3))
    # one stray in each 1 cm interval: the k-th and (k+2)-th are more than 1 cm apart
    ahead = np.sort(strays[0])
    assert np.all(ahead[2:] - ahead[:-2] > 0.01 - 1e-12)


def test_moving_front_refuses_a_tail_that_overtakes():
    with pytest.raises(ValueError, match="tail reaches the front"):
        make_moving_front(x_tail0=-0.6, x_front0=-0.2, v_tail=0.0, v_front=0.0,
                          accel=(20.0, 1.0), n_frames=100)
    with pytest.raises(ValueError, match="accel"):
        make_moving_front(accel=(-1.0, 0.0))
    with pytest.raises(ValueError, match="stray_spread"):
        make_moving_front(n_stray=3)
