import math

import numpy as np
import pytest

from flowpost.core import quaternion as quat
from flowpost.engine.dem.contacts import pair_contacts, wall_contacts
from flowpost.engine.dem.shapes import brick
from flowpost.engine.dem.walls import Plane, Rectangle, TriangleMesh
from tests.engine import naive

B = brick()  # core half extents (0.0145, 0.003, 0.0065), r = 0.001
R = B.sweep_radius
A = B.half_extents
I = [1.0, 0.0, 0.0, 0.0]


def _by_feature(c):
    return {int(f): (p, n, h) for f, p, n, h in zip(c.feature, c.point, c.normal, c.overlap,
                                                    strict=True)}


def test_stacked_face_to_face_gives_eight_vertex_face_contacts():
    # A on top of B, centres 0.1 mm closer than touching (outer height 8 mm): the four bottom
    # vertices of A touch B's top face and the four top vertices of B touch A's bottom face.
    gap = 0.008 - 1e-4
    c = _by_feature(pair_contacts(B, [0, gap, 0], I, B, [0, 0, 0], I))
    bottom_a = [k for k in range(8) if not (k >> 1) & 1]  # by = 0
    top_b = [8 + k for k in range(8) if (k >> 1) & 1]
    assert sorted(c) == sorted(bottom_a + top_b)
    for _f, (p, n, h) in c.items():
        np.testing.assert_allclose(n, [0, 1, 0], atol=1e-12)
        assert h == pytest.approx(1e-4, rel=1e-9)
        # Middle of the overlap: half-way between the two core faces.
        assert p[1] == pytest.approx(gap / 2, abs=1e-12)
        assert abs(abs(p[0]) - A[0]) < 1e-12 and abs(abs(p[2]) - A[2]) < 1e-12


def test_crossed_at_right_angle_gives_four_edge_edge_contacts():
    # B rotated 90 degrees about y under A: their long top/bottom edges cross at 4 points
    # (x, z) = (+-a_z, +-a_z); A's vertices overhang B, so no vertex contact.
    gap = 0.008 - 2e-4
    qb = quat.from_axis_angle([0, 1, 0], math.pi / 2)
    c = _by_feature(pair_contacts(B, [0, gap, 0], I, B, [0, 0, 0], qb))
    assert len(c) == 4
    assert all(f >= 16 for f in c)
    pts = np.array(sorted(np.round(p[[0, 2]], 9).tolist() for p, _, _ in c.values()))
    np.testing.assert_allclose(pts, [[-A[2], -A[2]], [-A[2], A[2]], [A[2], -A[2]], [A[2], A[2]]],
                               atol=1e-12)
    for p, n, h in c.values():
        np.testing.assert_allclose(n, [0, 1, 0], atol=1e-12)
        assert h == pytest.approx(2e-4, rel=1e-9)
        assert p[1] == pytest.approx(gap / 2, abs=1e-12)


def test_vertex_vertex_corner_contact():
    # A displaced along the diagonal: corner vertex 0 of A faces corner vertex 7 of B.
    d = np.array([1.0, 1.0, 1.0]) / math.sqrt(3)
    core_gap = 2 * R - 3e-4  # distance between the two corner points
    xa = 2 * A + d * core_gap
    c = _by_feature(pair_contacts(B, xa, I, B, [0, 0, 0], I))
    assert set(c) == {0, 8 + 7}
    for p, n, h in c.values():
        np.testing.assert_allclose(n, d, atol=1e-12)
        assert h == pytest.approx(3e-4, rel=1e-9)
        np.testing.assert_allclose(p, A + d * core_gap / 2, atol=1e-12)


def test_vertex_edge_contact():
    # A rotated 45 degrees about z so that its corner points down at B's top long edge (along x
    # at y = a_y, z = +a_z). Place A's vertex 1.5 mm above and beside the edge along (0,1,1)/v2.
    d = np.array([0.0, 1.0, 1.0]) / math.sqrt(2)
    core_gap = 2 * R - 5e-4
    target = np.array([0.0, A[1], A[2]]) + d * core_gap
    # Vertex 0 of A (all signs negative) sits at target: xa = target + A (identity orientation).
    c = _by_feature(pair_contacts(B, target + A, I, B, [0, 0, 0], I))
    assert 0 in c
    p, n, h = c[0]
    np.testing.assert_allclose(n, d, atol=1e-12)
    assert h == pytest.approx(5e-4, rel=1e-9)


def test_separated_bricks_have_no_contact():
    c = pair_contacts(B, [0, 0.0081, 0], I, B, [0, 0, 0], I)
    assert len(c.feature) == 0


def test_symmetry_under_swapping_the_bricks():
    rng = np.random.default_rng(3)
    qa, qb = quat.normalise(rng.normal(size=4)), quat.normalise(rng.normal(size=4))
    for _ in range(50):
        xa = rng.uniform(-0.02, 0.02, 3)
        ab = pair_contacts(B, xa, qa, B, [0, 0, 0], qb)
        ba = pair_contacts(B, [0, 0, 0], qb, B, xa, qa)
        assert len(ab.feature) == len(ba.feature)
        np.testing.assert_allclose(np.sort(ab.overlap), np.sort(ba.overlap), rtol=1e-9)


def test_random_pairs_against_brute_force_twin():
    rng = np.random.default_rng(0)
    checked = 0
    kinds = set()
    while checked < 80:
        qa = quat.normalise(rng.normal(size=4))
        qb = quat.normalise(rng.normal(size=4))
        xa = rng.uniform([-0.03, -0.014, -0.02], [0.03, 0.014, 0.02])
        fast = _by_feature(pair_contacts(B, xa, qa, B, [0, 0, 0], qb))
        slow = naive.pair_contacts(B, xa, qa, B, [0, 0, 0], qb)
        if not slow and not fast:
            continue
        if any(v[2] > R for v in slow.values()):
            continue  # deep interpenetration: not a state the dynamics produces
        assert sorted(fast) == sorted(slow)
        for f, (p, n, h) in slow.items():
            np.testing.assert_allclose(fast[f][0], p, atol=1e-9)
            np.testing.assert_allclose(fast[f][1], n, atol=1e-7)
            assert fast[f][2] == pytest.approx(h, abs=1e-10)
            kinds.add("edge" if f >= 16 else "vertex")
        checked += 1
    assert kinds == {"edge", "vertex"}


def test_plane_contacts_against_twin():
    rng = np.random.default_rng(1)
    plane_n = np.array([0.3, 1.0, -0.2])
    plane_n /= np.linalg.norm(plane_n)
    plane = Plane([0.01, 0.0, 0.0], plane_n)
    for _ in range(100):
        q = quat.normalise(rng.normal(size=4))
        x = np.array([0.01, 0, 0]) + plane_n * rng.uniform(0.0, 0.018) + rng.normal(size=3) * 0.01
        fast = _by_feature(wall_contacts(B, x, q, plane))
        slow = naive.plane_contacts(B, x, q, plane.point, plane.normal)
        assert sorted(fast) == sorted(slow)
        for f, (p, n, h) in slow.items():
            np.testing.assert_allclose(fast[f][0], p, atol=1e-12)
            np.testing.assert_allclose(fast[f][1], n, atol=1e-12)
            assert fast[f][2] == pytest.approx(h, abs=1e-12)


def test_flat_brick_on_plane_gives_four_contacts():
    c = wall_contacts(B, [0, 0.004 - 2e-5, 0], I, Plane([0, 0, 0], [0, 1, 0]))
    assert sorted(c.feature.tolist()) == [0, 1, 4, 5]  # the by = 0 vertices
    np.testing.assert_allclose(c.overlap, 2e-5, rtol=1e-9)


def test_rectangle_only_inside_its_extent():
    rect = Rectangle(centre=[0, 0, 0], normal=[0, 1, 0], u=[1, 0, 0], half_u=0.0145,
                     half_v=0.1)
    # Shifted along x by 1 cm: only the two vertices with x = -a_x + 0.01 are over it.
    c = wall_contacts(B, [0.01, 0.004 - 1e-5, 0], I, rect)
    assert sorted(c.feature.tolist()) == [0, 4]


def test_mesh_features_face_edge_vertex():
    # A single large triangle: a flat brick over its interior touches with 4 vertex-face contacts.
    tri = TriangleMesh([[-1, 0, -1], [1, 0, -1], [0, 0, 1]], [[0, 2, 1]])
    c = wall_contacts(B, [0, 0.004 - 1e-5, -0.5], I, tri)
    assert sorted(c.feature.tolist()) == [0, 1, 4, 5]
    np.testing.assert_allclose(c.normal, [[0, 1, 0]] * 4, atol=1e-12)
    # A ridge (two triangles meeting along z at x = 0, y = 0.01): a flat brick lying across the
    # ridge touches it with its bottom face (mesh edge against face, feature 20).
    ridge = TriangleMesh([[-1, -0.99, -1], [0, 0.01, -1], [0, 0.01, 1], [-1, -0.99, 1],
                          [1, -0.99, -1], [1, -0.99, 1]], [[0, 3, 2], [0, 2, 1], [1, 2, 5],
                                                            [1, 5, 4]])
    c = wall_contacts(B, [0.001, 0.01 + 0.004 - 3e-5, 0.0], I, ridge)
    assert 20 in c.feature.tolist()
    k = c.feature.tolist().index(20)
    np.testing.assert_allclose(c.normal[k], [0, 1, 0], atol=1e-9)
    assert c.overlap[k] == pytest.approx(3e-5, rel=1e-6)
    # A mesh vertex poking the bottom face of a brick: feature 21 with the face normal.
    spike = TriangleMesh([[0, 0, 0], [-0.05, -0.05, 0.03], [0.05, -0.05, 0.03],
                          [0, -0.05, -0.05]], [[0, 1, 2], [0, 2, 3], [0, 3, 1]])
    c = wall_contacts(B, [0.002, 0.004 - 4e-5, 0.001], I, spike)
    assert 21 in c.feature.tolist()
    k = c.feature.tolist().index(21)
    np.testing.assert_allclose(c.normal[k], [0, 1, 0], atol=1e-12)
    assert c.overlap[k] == pytest.approx(4e-5, rel=1e-9)


def test_mesh_edge_against_brick_edge():
    # A mesh ridge along x under a brick rotated 90 degrees about y and tilted 45 degrees about
    # its own length so that one long edge points down across the ridge: edge-edge (8 + e).
    ridge = TriangleMesh([[-1, -1, -1], [-1, 0, 0], [1, 0, 0], [1, -1, -1], [-1, -1, 1],
                          [1, -1, 1]], [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]])
    q = quat.multiply(quat.from_axis_angle([0, 1, 0], math.pi / 2),
                      quat.from_axis_angle([1, 0, 0], math.pi / 4))
    Rm = quat.to_matrix(q)
    lowest = np.abs(Rm[1]) @ A + R  # centre height above the lowest point
    c = wall_contacts(B, [0.0, lowest - 5e-5, 0.0], q, ridge)
    edge = [f for f in c.feature.tolist() if 8 <= f < 20]
    assert len(edge) == 1
    k = c.feature.tolist().index(edge[0])
    assert c.overlap[k] == pytest.approx(5e-5, rel=1e-6)
