import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flowpost.core.quaternion import from_axis_angle, rotate
from flowpost.data import make_brick_cloud, make_packing
from flowpost.geometry.fraction import neighbourhoods, solid_fraction
from tests.flowpost import naive

L, H, W = 0.031, 0.008, 0.015  # brick length (x), height (y), width (z), m


@pytest.mark.parametrize("method", ["bowyer-watson", "qhull"])
@pytest.mark.parametrize("gap", [0.0, 0.001, 0.004])
def test_row_of_bricks_matches_hand_computed_value(method, gap):
    # 10 bricks in a row along x with gaps g. The n = 4 nearest of any brick, with itself, are
    # 5 consecutive bricks (distances are multiples of the pitch), whose corners span a box of
    # 5 L + 4 g by H by W tiled by cospherical cells of circumradius <= sqrt(L^2+H^2+W^2)/2 < alpha.
    # So s = 5 L H W / ((5 L + 4 g) H W) = 5 L / (5 L + 4 g) for every brick.
    row = make_packing((10, 1, 1), gap=(gap, 0.0, 0.0))
    s = solid_fraction(row.corners, row.centres, row.volume, n_neighbors=4, alpha=0.05,
                       method=method)
    np.testing.assert_allclose(s, 5 * L / (5 * L + 4 * gap), rtol=1e-7)


def test_centre_of_a_3x3x3_block_matches_hand_computed_value():
    # the 26 nearest of the centre brick are the whole block; its envelope is the outer box
    g = np.array([0.002, 0.001, 0.003])
    block = make_packing((3, 3, 3), gap=tuple(g))
    s = solid_fraction(block.corners, block.centres, block.volume, n_neighbors=26, alpha=0.05)
    box = np.prod(3 * np.array([L, H, W]) + 2 * g)
    assert s[13] == pytest.approx(27 * L * H * W / box, rel=1e-7)
    assert np.all(s[np.arange(27) != 13] > 0) and np.all(s <= 1 + 1e-6)


def test_touching_lattice_with_shared_corners_matches_qhull():
    p = make_packing((4, 6, 5))
    fast = solid_fraction(p.corners, p.centres, p.volume, n_neighbors=20)
    slow = solid_fraction(p.corners, p.centres, p.volume, n_neighbors=20, method="qhull")
    np.testing.assert_allclose(fast, slow, rtol=1e-7)
    assert np.all((fast > 0) & (fast <= 1 + 1e-6))


def test_random_brick_cloud_matches_the_naive_loop():
    cloud = make_brick_cloud(150, region=((0, 0.15), (0, 0.1), (0, 0.15)), seed=4)
    s = solid_fraction(cloud.corners, cloud.centres, cloud.volume, n_neighbors=20, alpha=0.05)
    which = np.arange(0, 150, 7)
    want = naive.solid_fraction(cloud.corners, cloud.centres, cloud.volume, 20, 0.05, which)
    np.testing.assert_allclose(s[which], want, rtol=1e-7)
    qhull = solid_fraction(cloud.corners, cloud.centres, cloud.volume, n_neighbors=20,
                           method="qhull")
    np.testing.assert_allclose(s, qhull, rtol=1e-7)


def test_a_subset_of_particles_gets_the_values_of_the_whole_computation():
    cloud = make_brick_cloud(150, region=((0, 0.15), (0, 0.1), (0, 0.15)), seed=5)
    whole = solid_fraction(cloud.corners, cloud.centres, cloud.volume, n_neighbors=20)
    which = np.array([149, 3, 77, 3, 0])  # any order, repeats allowed
    part = solid_fraction(cloud.corners, cloud.centres, cloud.volume, n_neighbors=20,
                          particles=which)
    np.testing.assert_array_equal(part, whole[which])
    np.testing.assert_array_equal(neighbourhoods(cloud.centres, 20, which),
                                  neighbourhoods(cloud.centres, 20)[which])
    assert solid_fraction(cloud.corners, cloud.centres, cloud.volume, n_neighbors=20,
                          particles=np.array([], np.int64)).shape == (0,)


@pytest.mark.parametrize("particles", [np.array([0, 150]), np.array([-1]), np.array([[1, 2]]),
                                       np.array([0.5])])
def test_bad_particles_are_named(particles):
    cloud = make_brick_cloud(150, region=((0, 0.15), (0, 0.1), (0, 0.15)), seed=5)
    with pytest.raises(ValueError, match="particles"):
        solid_fraction(cloud.corners, cloud.centres, cloud.volume, n_neighbors=20,
                       particles=particles)


def test_neighbourhoods_put_the_particle_first_even_with_twins():
    centres = np.array([[0.0, 0, 0], [0.0, 0, 0], [1.0, 0, 0], [5.0, 0, 0]])
    nb = neighbourhoods(centres, 2)
    np.testing.assert_array_equal(nb[:, 0], np.arange(4))
    assert set(nb[0]) == {0, 1, 2} and set(nb[1]) == {0, 1, 2}
    assert all(len(set(row)) == 3 for row in nb)


@settings(max_examples=10, deadline=None)
@given(gap=st.floats(0.0, 0.01), angle=st.floats(0.0, 6.0), shift=st.floats(-10.0, 10.0))
def test_rigid_motion_leaves_the_row_value_unchanged(gap, angle, shift):
    row = make_packing((7, 1, 1), gap=(gap, 0.0, 0.0))
    q = from_axis_angle(np.array([1.0, 2.0, 3.0]), angle)
    moved = rotate(np.broadcast_to(q, (7 * 8, 4)), row.corners.reshape(-1, 3)).reshape(7, 8, 3)
    centres = rotate(np.broadcast_to(q, (7, 4)), row.centres) + shift
    s = solid_fraction(moved + shift, centres, row.volume, n_neighbors=2, alpha=0.05)
    expected = 3 * L / (3 * L + 2 * gap)
    np.testing.assert_allclose(s, expected, rtol=1e-6)
    assert np.all((0 < s) & (s <= 1 + 1e-6))


def test_flat_neighbourhood_gives_nan():
    corners = np.zeros((3, 8, 3))
    corners[:, :, 0] = np.arange(8)[None, :] + 10 * np.arange(3)[:, None]  # all on the x axis
    s = solid_fraction(corners, corners.mean(axis=1), np.ones(3), n_neighbors=2)
    assert np.isnan(s).all()


@pytest.mark.parametrize(
    "change, word",
    [
        (dict(n_neighbors=10), "n_neighbors"),
        (dict(n_neighbors=0), "n_neighbors"),
        (dict(alpha=0.0), "alpha"),
        (dict(alpha=-0.05), "alpha"),
        (dict(corners=np.zeros((9, 8, 3))), "corners"),
        (dict(centres=np.zeros((10, 2))), "centres"),
        (dict(particle_volume=-np.ones(10)), "particle_volume"),
        (dict(particle_volume=np.full(10, np.nan)), "particle_volume"),
        (dict(method="cgal"), "method"),
    ],
)
def test_bad_input_names_the_argument(change, word):
    row = make_packing((10, 1, 1))
    kwargs = dict(corners=row.corners, centres=row.centres, particle_volume=row.volume,
                  n_neighbors=4, alpha=0.05)
    kwargs.update(change)
    with pytest.raises(ValueError, match=word):
        solid_fraction(**kwargs)


# the lattice's cells have circumradius 0.2 sqrt(3) / 2 = 0.173: alpha below that would keep
# only the slivers the jitter makes (a volume of 1e-9 that no two codes need agree on)
@pytest.mark.parametrize("cloud, alpha", [("random 0", 0.15), ("random 0", 0.3),
                                          ("random 1", 0.15), ("random 1", 0.3),
                                          ("jittered lattice", 0.19),
                                          ("jittered lattice", 0.3)])
def test_alpha_volume_matches_the_naive_twin(cloud, alpha):
    """The fraction's alpha-shape volume (the envelope's Bowyer-Watson, small buffers) against
    scipy's Delaunay filtered by circumradius in a Python loop (tests/flowpost/naive.py)."""
    from flowpost.geometry import _fraction_kernels as kern

    if cloud.startswith("random"):
        pts = np.random.default_rng(int(cloud[-1])).uniform(0, 1, (500, 3))
    else:
        # a 6 x 6 x 6 lattice of spacing 0.2: every cell cospherical; the 1e-9 jitter the
        # fraction gives its corners makes it generic for both codes
        g = np.arange(6) * 0.2
        pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
        pts = pts + np.random.default_rng(2).uniform(-1e-9, 1e-9, pts.shape)
    volume, ok = kern.alpha_volume(pts, alpha)
    assert ok
    expected = naive.tetra_volume(pts, naive.alpha_tetrahedra(pts, alpha))
    assert expected > 0.05
    np.testing.assert_allclose(volume, expected, rtol=1e-9)


def test_a_cloud_that_outgrows_the_small_buffers_is_redone_with_larger_ones(monkeypatch):
    """A cavity larger than the first buffers (status 1) is triangulated again, not dropped."""
    from flowpost.geometry import _fraction_kernels as kern

    pts = np.random.default_rng(3).uniform(0, 1, (300, 3))
    full, ok_full = kern.alpha_volume(pts, 0.3)
    # the same kernel with first buffers too small for this cloud: it must fall back to 4x
    from flowpost.geometry._delaunay_kernels import brio_order, delaunay

    assert delaunay(pts[brio_order(pts)], 0.3, 0.0, 2, kern.CAVITY)[4] == 1
    small = kern.alpha_volume.py_func.__globals__
    monkeypatch.setitem(small, "TETS_PER_POINT", 2)
    volume, ok = kern.alpha_volume.py_func(pts, 0.3)
    assert ok_full and ok
    assert volume == pytest.approx(full, rel=1e-12)


def test_gapped_lattice_triangulates_without_falling_back_to_qhull():
    # a lattice with gaps is all cospherical cells and planar hull faces: the case where the
    # enclosing tetrahedron's predicates once went astray
    from flowpost.geometry import _fraction_kernels as kern
    from flowpost.geometry.fraction import _merged_jittered

    c = make_packing((5, 5, 5), gap=(0.002, 0.003, 0.001))
    points, ids = _merged_jittered(c.corners)
    volume, ok = kern.neighbourhood_volumes(points, ids, neighbourhoods(c.centres, 20), 0.05)
    assert ok.all()
    slow = solid_fraction(c.corners, c.centres, c.volume, n_neighbors=20, method="qhull")
    np.testing.assert_allclose(c.volume[neighbourhoods(c.centres, 20)].sum(axis=1) / volume, slow,
                               rtol=1e-7)


def test_infinite_alpha_uses_the_convex_hull():
    from scipy.spatial import ConvexHull

    cloud = make_brick_cloud(60, region=((0, 0.1), (0, 0.05), (0, 0.1)), seed=8)
    s = solid_fraction(cloud.corners, cloud.centres, cloud.volume, n_neighbors=10, alpha=np.inf)
    nb = neighbourhoods(cloud.centres, 10)
    hull = np.array([ConvexHull(cloud.corners[row].reshape(-1, 3)).volume for row in nb])
    np.testing.assert_allclose(s, cloud.volume[nb].sum(axis=1) / hull, rtol=1e-10)
