import math

import numpy as np
import pytest

from flowpost.engine.dem.shapes import BOX_EDGES, BOX_FACES, box_vertices, brick


def _integrate_rounded_box(a, r, n=1500):
    """Volume and second moments of a swept box by a converged 2-D quadrature.

    For each (x, y) the solid spans |z| <= a_z + sqrt(r^2 - d^2), d the distance from (x, y) to
    the core rectangle, so the z integrals are exact and only x, y are sampled (midpoint rule).
    """
    ex, ey = a[0] + r, a[1] + r
    x = (np.arange(n) + 0.5) / n * 2 * ex - ex
    y = (np.arange(n) + 0.5) / n * 2 * ey - ey
    X, Y = np.meshgrid(x, y, indexing="ij")
    d = np.hypot(np.maximum(np.abs(X) - a[0], 0), np.maximum(np.abs(Y) - a[1], 0))
    zmax = np.where(d <= r, a[2] + np.sqrt(np.maximum(r * r - d * d, 0)), 0.0)
    dA = (2 * ex / n) * (2 * ey / n)
    vol = np.sum(2 * zmax) * dA
    m2 = np.array([np.sum(X**2 * 2 * zmax), np.sum(Y**2 * 2 * zmax),
                   np.sum(2 * zmax**3 / 3)]) * dA
    return vol, m2


def test_volume_matches_closed_form_of_rounded_box():
    b = brick(sweep_radius=0.002)
    L, H, W = 0.031 - 0.004, 0.008 - 0.004, 0.015 - 0.004
    r = 0.002
    # Steiner formula of a box: V + S r + M r^2 + 4/3 pi r^3, with S the core's surface area and
    # M = pi (L + H + W) (the mean-width term of a box).
    expected = (L * H * W + 2 * (L * H + H * W + L * W) * r + math.pi * (L + H + W) * r**2
                + 4 / 3 * math.pi * r**3)
    assert b.volume == pytest.approx(expected, rel=1e-12)
    assert b.mass == pytest.approx(1700 * expected, rel=1e-12)


@pytest.mark.parametrize("r", [0.0005, 0.001, 0.0035])
def test_mass_properties_match_numerical_integration(r):
    b = brick(sweep_radius=r)
    vol, m2 = _integrate_rounded_box(b.half_extents, r)
    assert b.volume == pytest.approx(vol, rel=2e-5)
    inertia = 1700 * np.array([m2[1] + m2[2], m2[0] + m2[2], m2[0] + m2[1]])
    np.testing.assert_allclose(b.principal_inertia, inertia, rtol=2e-5)


def test_small_radius_tends_to_sharp_box():
    b = brick(sweep_radius=1e-7)
    m = 1700 * 0.031 * 0.008 * 0.015
    # Solid cuboid: I_x = m (H^2 + W^2) / 12 etc.
    sharp = m / 12 * np.array([0.008**2 + 0.015**2, 0.031**2 + 0.015**2, 0.031**2 + 0.008**2])
    np.testing.assert_allclose(b.principal_inertia, sharp, rtol=1e-4)


def test_outer_dimensions_and_axes():
    b = brick()
    np.testing.assert_allclose(b.outer_dimensions, [0.031, 0.008, 0.015])
    np.testing.assert_allclose(b.half_extents, [0.0145, 0.003, 0.0065])
    # The body x axis (length) has the smallest moment, y (height, the thin axis) the largest.
    assert b.principal_inertia[0] < b.principal_inertia[2] < b.principal_inertia[1]


def test_topology_is_a_box():
    v = box_vertices([1.0, 2.0, 3.0])
    lengths = np.linalg.norm(v[BOX_EDGES[:, 1]] - v[BOX_EDGES[:, 0]], axis=1)
    np.testing.assert_allclose(np.sort(lengths), [2] * 4 + [4] * 4 + [6] * 4)
    for f in BOX_FACES:
        # Outward normal from the counter-clockwise order.
        n = np.cross(v[f[1]] - v[f[0]], v[f[2]] - v[f[0]])
        assert np.dot(n, v[f].mean(axis=0)) > 0


@pytest.mark.parametrize("kw, word", [({"sweep_radius": 0.004}, "sweep_radius"),
                                      ({"length": -1.0}, "length"),
                                      ({"density": 0.0}, "density")])
def test_bad_input(kw, word):
    with pytest.raises(ValueError, match=word):
        brick(**kw)


def test_record_round_trip():
    rec = brick().to_record()
    assert rec.vertices.shape == (8, 3) and rec.faces.shape == (6, 4)
    assert rec.sweep_radius == 0.001
