"""Run.corners: the eight corners of a brick's outer box (paper, A2), or its core vertices."""

import dataclasses

import numpy as np
import pytest

from flowpost.core.quaternion import from_axis_angle
from flowpost.geometry.alpha import alpha_shape
from flowpost.io import RunWriter, box_shape, open_run

# An engine brick: 31 x 8 x 15 mm outside, swept by r = 1 mm, so its core box is
# (31 - 2) x (8 - 2) x (15 - 2) = 29 x 6 x 13 mm (flowpost/engine/dem/shapes.py keeps the outer size).
L, H, W, R = 0.031, 0.008, 0.015, 0.001


def _swept_brick():
    core = box_shape(L - 2 * R, H - 2 * R, W - 2 * R)
    return dataclasses.replace(core, sweep_radius=R)


def _one_brick_run(path, shape, q, centre):
    with RunWriter(path, [shape], [0], [0.006], energy_names=()) as w:
        w.append_frame(0, 0.0, [centre], [q], [[0, 0, 0]], [[0, 0, 0]])
    return path


def test_outer_corners_span_the_brick_and_core_vertices_the_core(tmp_path):
    centre = np.array([0.5, 1.0, -0.2])
    path = _one_brick_run(tmp_path / "r.h5", _swept_brick(), [1.0, 0, 0, 0], centre)
    with open_run(path) as run:
        outer, core = run.corners(0)[0], run.corners(0, outer=False)[0]
    np.testing.assert_allclose(np.ptp(outer, axis=0), [L, H, W], atol=1e-15)
    np.testing.assert_allclose(np.ptp(core, axis=0), [L - 2 * R, H - 2 * R, W - 2 * R],
                               atol=1e-15)
    np.testing.assert_allclose(outer.mean(axis=0), centre, atol=1e-15)
    # each outer corner is its core vertex moved by r along every axis, away from the centre
    np.testing.assert_allclose(np.abs(outer - core), R, atol=1e-15)
    assert np.all(np.sign(outer - centre) == np.sign(core - centre))


def test_outer_corners_turn_with_the_brick(tmp_path):
    # +90 deg about Y maps body (x, y, z) to lab (z, y, -x): the brick spans W along X, L along Z
    q = from_axis_angle([0, 1, 0], np.pi / 2)
    path = _one_brick_run(tmp_path / "r.h5", _swept_brick(), q, np.zeros(3))
    with open_run(path) as run:
        c = run.corners(0)[0]
    np.testing.assert_allclose(np.ptp(c, axis=0), [W, H, L], atol=1e-15)


def test_envelope_of_one_brick_is_its_outer_box(tmp_path):
    # the convex hull of the 8 outer corners is the outer box: 31 x 8 x 15 mm = 3.72 cm^3;
    # of the core vertices 29 x 6 x 13 mm = 2.262 cm^3
    path = _one_brick_run(tmp_path / "r.h5", _swept_brick(), [1.0, 0, 0, 0], np.zeros(3))
    with open_run(path) as run:
        outer = alpha_shape(run.corners(0)[0], np.inf).volume
        core = alpha_shape(run.corners(0, outer=False)[0], np.inf).volume
    assert outer == pytest.approx(3.72e-6, rel=1e-9)
    assert core == pytest.approx(2.262e-6, rel=1e-9)


def test_sharp_boxes_and_non_box_cores_keep_their_vertices(tmp_path):
    sharp = box_shape(L, H, W)
    path = _one_brick_run(tmp_path / "sharp.h5", sharp, [1.0, 0, 0, 0], np.zeros(3))
    with open_run(path) as run:
        np.testing.assert_allclose(run.corners(0)[0], sharp.vertices, atol=1e-15)
        np.testing.assert_allclose(run.corners(0, outer=False)[0], sharp.vertices, atol=1e-15)
    # a swept tetrahedron has no outer box: its core vertices are returned
    tet = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) * 0.01
    shape = dataclasses.replace(sharp, name="tet", vertices=tet, edges=np.zeros((0, 2), int),
                                faces=np.zeros((0, 3), int), sweep_radius=R)
    path = _one_brick_run(tmp_path / "tet.h5", shape, [1.0, 0, 0, 0], np.zeros(3))
    with open_run(path) as run:
        np.testing.assert_allclose(run.corners(0)[0], tet, atol=1e-15)
