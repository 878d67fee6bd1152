"""Deposit metrics on synthetic deposits of known geometry (Fig. 3 definitions)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flowpost.deposit import (
    DepositMetrics,
    deposit_metrics,
    main_mass,
    run_deposit_metrics,
    substrate_height,
)


def lattice(x, y, z):
    return np.stack(np.meshgrid(x, y, z, indexing="ij"), -1).reshape(-1, 3)


def box_deposit(x0=0.3, length=0.5, height=0.06, width=0.24, step=0.01):
    return lattice(np.arange(x0, x0 + length + step / 2, step), np.arange(0, height + step / 2, step),
                   np.arange(-width / 2, width / 2 + step / 2, step))


def test_box_deposit_extents_and_centre():
    final = box_deposit()
    # released from the same box moved 0.8 m up and 0.9 m back (a shift, same shape)
    initial = final + [-0.9, 0.8, 0.0]
    m = deposit_metrics(final, initial)
    assert isinstance(m, DepositMetrics)
    # front at x0 + length = 0.8 m; transition at 0
    assert m.runout == pytest.approx(0.8)
    assert m.length == pytest.approx(0.5)
    assert m.width == pytest.approx(0.24)
    assert m.height == pytest.approx(0.06)
    # uniform lattice symmetric about its mid-plane: x_cm = x0 + L/2
    assert m.x_cm == pytest.approx(0.55)
    # centre of mass drops 0.8 m over 0.9 m of travel
    assert m.travel_angle_deg == pytest.approx(math.degrees(math.atan2(0.8, 0.9)))
    # top of the released mass: y = 0.06 + 0.8 = 0.86 at x from -0.6 to -0.1 (the first in argmax
    # order is the lowest x, -0.6); front point (0.8, y = 0): drop 0.86 over 1.4 m
    assert m.fahrboeschung_deg == pytest.approx(math.degrees(math.atan2(0.86, 1.4)))
    assert m.n_deposit == len(final)


def test_transition_line_shifts_runout_only():
    final = box_deposit()
    m0 = deposit_metrics(final, final + [-1, 1, 0])
    m1 = deposit_metrics(final, final + [-1, 1, 0], transition_x=0.1)
    assert m1.runout == pytest.approx(m0.runout - 0.1)
    assert m1.length == pytest.approx(m0.length)


def test_wedge_deposit():
    # A triangular prism: height h(x) = H (1 - (x - x0) / L) on [x0, x0 + L], width W. Its centroid
    # in x is that of the triangle (x0, 0), (x0, H), (x0 + L, 0): x0 + L / 3.
    x0, length, height, width, step = 0.2, 0.6, 0.12, 0.3, 0.004
    g = box_deposit(x0, length, height, width, step)
    inside = g[:, 1] <= height * (1 - (g[:, 0] - x0) / length) + 1e-12
    wedge = g[inside]
    m = deposit_metrics(wedge, wedge - [1.0, -1.0, 0.0], radius=0.01)
    assert m.runout == pytest.approx(x0 + length)
    assert m.length == pytest.approx(length)
    assert m.width == pytest.approx(width)
    assert m.height == pytest.approx(height)
    # lattice discretisation error of the centroid is below one step
    assert m.x_cm == pytest.approx(x0 + length / 3, abs=step)


def test_stray_particles_do_not_move_the_extents():
    final = box_deposit()
    initial = final + [-0.9, 0.8, 0.0]
    ref = deposit_metrics(final, initial)
    # a lone brick far ahead, a pair of bricks off to the side, one high above the pile
    strays = np.array([[1.5, 0.0, 0.0], [0.5, 0.0, 0.6], [0.51, 0.0, 0.6], [0.5, 0.4, 0.0]])
    m = deposit_metrics(np.vstack([final, strays]), np.vstack([initial, strays + [-1, 1, 0]]))
    for name in ("runout", "length", "width", "height", "x_cm", "travel_angle_deg"):
        assert getattr(m, name) == pytest.approx(getattr(ref, name)), name
    assert m.n_deposit == len(final)


def test_kept_mask_excludes_particles():
    final = box_deposit()
    kept = final[:, 0] < 0.6  # only the rear part may form the deposit
    m = deposit_metrics(final, final + [-1, 1, 0], kept=kept)
    assert m.runout == pytest.approx(0.59)


def test_height_on_the_slope_is_above_the_substrate():
    # a 45 deg slope: substrate at x = -0.2 is y = 0.2; a point 0.05 above it
    pts = np.array([[-0.2, 0.25, 0.0], [-0.19, 0.24, 0.0], [0.0, 0.01, 0.0]])
    assert substrate_height(pts[:, 0], 45.0) == pytest.approx([0.2, 0.19, 0.0])
    m = deposit_metrics(pts, pts + [-1, 1, 0], radius=0.5, slope_angle_deg=45.0)
    assert m.height == pytest.approx(0.05)
    m_flat = deposit_metrics(pts, pts + [-1, 1, 0], radius=0.5)
    assert m_flat.height == pytest.approx(0.25)


def test_vertices_and_masses_are_used():
    centres = np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0]])
    half = np.array([[-0.01, 0, 0], [0.01, 0, 0], [0, 0.005, 0.004], [0, -0.005, -0.004]])
    points = centres[:, None, :] + half
    mass = np.array([3.0, 1.0])
    m = deposit_metrics(centres, centres - [1, -1, 0], points=points, mass=mass)
    assert m.runout == pytest.approx(0.03)
    assert m.length == pytest.approx(0.04)
    assert m.width == pytest.approx(0.008)
    # (3 * 0 + 1 * 0.02) / 4
    assert m.x_cm == pytest.approx(0.005)


def test_main_mass_picks_largest_group():
    c = np.array([[0, 0, 0], [5, 0, 0], [5.01, 0, 0], [5.02, 0, 0]], dtype=float)
    assert main_mass(c, 0.03).tolist() == [False, True, True, True]
    assert not main_mass(c, 0.03, kept=np.zeros(4, bool)).any()


@pytest.mark.parametrize("kwargs, match", [
    ({"centres": np.zeros((3, 2))}, "centres"),
    ({"initial_centres": np.zeros((2, 3))}, "initial_centres"),
    ({"kept": np.ones(3)}, "kept"),
    ({"kept": np.zeros(3, bool)}, "no particle"),
    ({"mass": -np.ones(3)}, "mass"),
    ({"points": np.zeros((3, 8, 2))}, "points"),
    ({"radius": 0.0}, "radius"),
])
def test_bad_input(kwargs, match):
    args = {"centres": np.zeros((3, 3)), "initial_centres": np.ones((3, 3))}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        deposit_metrics(**args)


def test_run_deposit_metrics_matches_direct_call(tmp_path):
    from flowpost.data import make_run_file
    from flowpost.io import open_run

    path = make_run_file(tmp_path / "r.h5", n_frames=4, n_particles=60, seed=3)
    with open_run(path) as run:
        m = run_deposit_metrics(run, radius=0.2)
        corners = run.corners(-1)
        first = run.corners(0)
        mass = run.mass
        pos0, pos1 = run.frame(0).position, run.frame(-1).position
    assert m.n_deposit == 60
    assert m.runout == pytest.approx(corners[..., 0].max())
    assert m.width == pytest.approx(corners[..., 2].max() - corners[..., 2].min())
    assert m.x_cm == pytest.approx(np.average(pos1[:, 0], weights=mass))
    # the synthetic bricks move only along +X: the centre of mass does not drop (0 degrees)
    assert m.travel_angle_deg == pytest.approx(0.0, abs=1e-9)
    top = first.reshape(-1, 3)[np.argmax(first[..., 1])]
    front = corners.reshape(-1, 3)[np.argmax(corners[..., 0])]
    assert m.fahrboeschung_deg == pytest.approx(
        math.degrees(math.atan2(top[1] - front[1], front[0] - top[0])))
    assert np.isfinite(pos0).all()


def test_main_mass_matches_the_naive_search():
    from tests.flowpost import naive

    rng = np.random.default_rng(0)
    for trial in range(5):
        c = rng.random((120, 3)) * [0.5, 0.1, 0.3]
        kept = rng.random(120) > 0.1
        for radius in (0.02, 0.04):
            np.testing.assert_array_equal(main_mass(c, radius, kept),
                                          naive.main_mass(c, radius, kept),
                                          err_msg=f"trial {trial}, radius {radius}")
