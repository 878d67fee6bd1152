"""Initial layering and its survival into the deposit (flowpost.layering, Sect. 6 [37], Fig. 13),
against analytic expectations; and the substrate relief of Fig. 11a (flowpost.substrate)."""

from __future__ import annotations

import math

import h5py
import numpy as np
import pytest

from flowpost.data import make_rough_slope
from flowpost.io import RunWriter, box_shape, open_run
from flowpost.layering import (
    height_above_substrate,
    height_layers,
    initial_height,
    initial_layers,
    layering_correlation,
)
from flowpost.substrate import mesh_section, substrate_relief

THETA = 45.0
T = math.radians(THETA)
DOWN = np.array([math.cos(T), -math.sin(T), 0.0])     # along the slope, downslope
NORMAL = np.array([math.sin(T), math.cos(T), 0.0])    # the slope's upward normal


def _flowpost_run(path, frames, slope=THETA, xt=0.0):
    """A flowpost run file of bricks at the given (F, N, 3) positions, m."""
    frames = np.asarray(frames, dtype=np.float64)
    n = frames.shape[1]
    scene = {"transition_x": xt} if slope is None else {"slope_angle_deg": slope,
                                                         "transition_x": xt}
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    with RunWriter(path, [box_shape(0.031, 0.008, 0.015)], np.zeros(n, np.int64),
                   np.full(n, 0.006), {"scene": scene}, energy_names=()) as w:
        for k, pos in enumerate(frames):
            w.append_frame(k, 0.1 * k, pos, q, np.zeros((n, 3)), np.zeros((n, 3)))
    return open_run(path)


def _h5md_run(path, frames):
    """Another code's H5MD run of spheres (radius 5 mm, no scene) at (F, N, 3) positions whose
    NaN rows are absent particles."""
    frames = np.asarray(frames, dtype=np.float64)
    f_count, n = frames.shape[:2]
    with h5py.File(path, "w") as f:
        f.create_group("h5md").attrs["version"] = [1, 1]
        g = f.create_group("particles/all")
        g.create_group("box").attrs["dimension"] = 3
        e = g.create_group("position")
        e["value"] = frames
        e["value"].attrs["unit"] = "m"
        e["step"] = np.arange(f_count)
        e["time"] = 0.1 * np.arange(f_count)
        g["mass"] = np.full(n, 0.001)
    return open_run(path, radius=0.005)


def _block_above_slope(rng, n=60, s0=-1.2, height=(0.02, 0.2)):
    """Centres of a block on the slope: along-slope s in [s0, s0 + 0.3], height h above it, z
    across; returns (positions (N, 3), h (N,))."""
    s = s0 + 0.3 * rng.random(n)
    h = height[0] + (height[1] - height[0]) * rng.random(n)
    z = 0.2 * (rng.random(n) - 0.5)
    pos = s[:, None] * DOWN + h[:, None] * NORMAL
    pos[:, 2] = z
    return pos, h


# -- height above the substrate ------------------------------------------------------------------


def test_height_on_the_slope_is_along_its_normal_and_y_beyond():
    # on the slope plane y = -x tan(theta): 0; d along the normal from it: d; beyond x_t: y
    on = np.array([[-1.0, 1.0, 0.3]])
    points = np.vstack([on, on + 0.25 * NORMAL, [[0.4, 0.15, -0.2]], [[np.nan] * 3]])
    h = height_above_substrate(points, THETA, 0.0)
    np.testing.assert_allclose(h[:3], [0.0, 0.25, 0.15], atol=1e-12)
    assert np.isnan(h[3])
    # a transition line at x_t = 0.5 moves the slope: y = (0.5 - x) tan(theta)
    np.testing.assert_allclose(height_above_substrate([[-0.5, 1.0, 0.0]], THETA, 0.5), 0.0,
                               atol=1e-12)
    # below the slope: negative
    assert height_above_substrate([[-1.0, 0.9, 0.0]], THETA, 0.0)[0] < 0
    # no slope angle: the plane y = 0
    np.testing.assert_array_equal(height_above_substrate([[-1.0, 0.7, 0.0]], None, 0.0), [0.7])
    np.testing.assert_array_equal(height_above_substrate([[-1.0, 0.7, 0.0]], math.nan), [0.7])
    with pytest.raises(ValueError, match=r"position has shape \(2,\); expected \(N, 3\)"):
        height_above_substrate([1.0, 2.0], THETA)


def test_height_is_continuous_across_the_break():
    # just either side of the transition line a point is y cos(theta) from the slope, which is
    # nearer than the plane (y) there; far beyond it, the plane
    y = np.array([0.01, 0.1, 0.3])
    for theta in (37.5, 45.0, 65.0):
        left = height_above_substrate(np.column_stack([-1e-12 + 0 * y, y, 0 * y]), theta)
        right = height_above_substrate(np.column_stack([1e-12 + 0 * y, y, 0 * y]), theta)
        np.testing.assert_allclose(left, y * math.cos(math.radians(theta)), atol=1e-11)
        np.testing.assert_allclose(right, left, atol=1e-11)
        # the slope is nearer up to x = y tan(theta / 2) (h_s < y), the plane beyond
        edge = y * math.tan(math.radians(theta) / 2)
        inside = height_above_substrate(np.column_stack([0.5 * edge, y, 0 * y]), theta)
        assert np.all(inside < y)
        np.testing.assert_allclose(
            height_above_substrate(np.column_stack([1.01 * edge, y, 0 * y]), theta), y)


def test_height_layers_are_equal_width_bins():
    h = np.linspace(0.0, 1.0, 81)
    layers = height_layers(h, n_layers=8)
    # 81 heights from 0 to 1: ten per layer, the top one (1.0 itself) in the top layer
    np.testing.assert_array_equal(np.bincount(layers), [10] * 7 + [11])
    assert layers[0] == 0 and layers[-1] == 7
    assert np.all(np.diff(layers) >= 0)
    np.testing.assert_array_equal(height_layers([0.3, 0.3, np.nan]), [0, 0, -1])
    with pytest.raises(ValueError, match="n_layers"):
        height_layers(h, n_layers=0)


# -- a block that slides, one turned over, rows permuted, particles absent -------------------------


def test_block_sliding_down_the_slope_keeps_its_layering(tmp_path):
    rng = np.random.default_rng(1)
    pos, h = _block_above_slope(rng)
    # a translation along the slope keeps every height: rho = 1 exactly
    run = _flowpost_run(tmp_path / "slide.h5", [pos, pos + 0.4 * DOWN])
    np.testing.assert_allclose(initial_height(run), h, atol=1e-12)
    assert layering_correlation(run) == pytest.approx(1.0, abs=1e-12)
    layers = initial_layers(run, n_layers=4)
    assert layers[np.argmin(h)] == 0 and layers[np.argmax(h)] == 3
    np.testing.assert_array_equal(layers, height_layers(h, 4))


def test_block_turned_over_gives_minus_one(tmp_path):
    rng = np.random.default_rng(2)
    pos, h = _block_above_slope(rng)
    # mirrored about the block's mid-plane parallel to the slope: h -> 0.22 - h, s and z kept
    flipped = pos + ((0.22 - h) - h)[:, None] * NORMAL
    run = _flowpost_run(tmp_path / "flip.h5", [pos, flipped + 0.1 * DOWN])
    assert layering_correlation(run) == pytest.approx(-1.0, abs=1e-12)
    assert layering_correlation(run, frame=0) == pytest.approx(1.0, abs=1e-12)


def test_rows_in_another_order_give_the_same_answer(tmp_path):
    rng = np.random.default_rng(3)
    pos, _ = _block_above_slope(rng)
    later = pos + 0.3 * DOWN + 0.02 * rng.standard_normal(pos.shape)    # some mixing
    perm = rng.permutation(len(pos))
    a = _flowpost_run(tmp_path / "a.h5", [pos, later])
    b = _flowpost_run(tmp_path / "b.h5", [pos[perm], later[perm]])
    rho = layering_correlation(a)
    assert 0.0 < rho < 1.0
    assert layering_correlation(b) == pytest.approx(rho, abs=1e-12)
    np.testing.assert_allclose(initial_height(b), initial_height(a)[perm], atol=1e-12)


def test_particles_that_appear_later_or_never(tmp_path):
    # another code's run without a scene: heights are y. Particle 0 appears at frame 1, particle
    # 1 never; particle 2 is absent from the last frame.
    n = 8
    y0 = np.linspace(0.1, 0.8, n)
    frames = np.zeros((3, n, 3))
    frames[:, :, 1] = y0
    frames[:, :, 0] = np.arange(3)[:, None] * 0.1
    frames[1:, 0, 1] = 0.05                       # lowest once it is there
    frames[0, 0] = np.nan
    frames[:, 1] = np.nan
    frames[2, 2] = np.nan
    run = _h5md_run(tmp_path / "late.h5", frames)
    h = initial_height(run)
    assert h[0] == pytest.approx(0.05)            # from frame 1, its first
    assert np.isnan(h[1])
    np.testing.assert_allclose(h[2:], y0[2:])
    layers = initial_layers(run, n_layers=2)
    assert layers[1] == -1 and layers[0] == 0 and layers[-1] == 1
    # the last frame: particles 0 and 3..7 in common, in the same order -> 1
    assert layering_correlation(run) == pytest.approx(1.0)


def test_fewer_than_three_particles_in_common_is_nan(tmp_path):
    frames = np.array([[[0.0, 0.1, 0.0], [0.0, 0.2, 0.0], [0.0, 0.3, 0.0]],
                       [[0.1, 0.1, 0.0], [0.1, 0.2, 0.0], [np.nan] * 3]])
    run = _h5md_run(tmp_path / "two.h5", frames)
    assert math.isnan(layering_correlation(run))
    assert layering_correlation(run, frame=0) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="frame is 0.5; expected a frame index"):
        layering_correlation(run, frame=0.5)


def test_a_block_on_the_horizontal_plane_is_layered_by_altitude(tmp_path):
    rng = np.random.default_rng(4)
    pos = np.column_stack([0.2 + 0.3 * rng.random(30), 0.01 + 0.1 * rng.random(30),
                           rng.random(30) - 0.5])
    run = _flowpost_run(tmp_path / "plane.h5", [pos, pos + [0.05, 0.0, 0.0]])
    np.testing.assert_allclose(initial_height(run), pos[:, 1])


# -- the substrate relief (Fig. 11a) ---------------------------------------------------------------


@pytest.mark.parametrize("amplitude, wavelength, per_wave", [(0.016, 0.062, 12),
                                                             (0.004, 0.03, 8)])
def test_relief_of_a_sinusoidal_mesh_is_the_one_built(amplitude, wavelength, per_wave):
    v, tri = make_rough_slope(amplitude, wavelength, THETA, s_range=(-1.0, 0.0),
                              per_wave=per_wave)
    # the idealised slope and plane below it, as the engine writes them, are not relief
    plane = np.array([[-1.5, 1.5, -0.5], [0, 0, -0.5], [0, 0, 0.5], [-1.5, 1.5, 0.5]])
    allv = np.vstack([plane, v])
    alltri = np.vstack([[[0, 1, 2], [0, 2, 3]], tri + 4])
    r = substrate_relief(allv, alltri, THETA, 0.0)
    assert not r.planar
    assert r.amplitude == pytest.approx(amplitude, abs=1e-9)
    assert r.wavelength == pytest.approx(wavelength, abs=1e-9)
    # troughs 1 mm above the mean plane (make_rough_slope's clearance)
    assert r.h.min() == pytest.approx(0.001, abs=1e-9)
    assert np.all(np.diff(r.s) >= 0)


def test_a_planar_substrate_has_no_relief():
    plane = np.array([[-1.5, 1.5, -0.5], [0, 0, -0.5], [0, 0, 0.5], [-1.5, 1.5, 0.5]])
    r = substrate_relief(plane, [[0, 1, 2], [0, 2, 3]], THETA)
    assert r.planar and r.amplitude == 0.0 and math.isnan(r.wavelength)


def test_mesh_section_cuts_each_edge_once():
    # two triangles sharing the edge (1, 2), which crosses z = 0 at its middle
    v = np.array([[0, 0, -1], [1, 0, -1], [1, 1, 1], [0, 1, 1]], float)
    pts = mesh_section(v, [[0, 1, 2], [0, 2, 3]])
    np.testing.assert_allclose(pts, [[0.0, 0.5, 0.0], [0.5, 0.5, 0.0], [1.0, 0.5, 0.0]])
