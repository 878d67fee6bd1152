import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from flowpost.data import make_brick_cloud, make_packing
from flowpost.geometry.alpha import alpha_shape, alpha_volume_curve
from tests.flowpost import naive


def random_cloud(n, seed):
    return np.random.default_rng(seed).uniform(0.0, 1.0, size=(n, 3))


def signed_volume_of_surface(points, faces):
    # divergence theorem: V = sum over outward triangles of det(p0, p1, p2) / 6
    p = points[faces]
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0)


def test_dense_cube_volume_approaches_the_cube():
    # the 8 corners, 1500 points on each face and 15000 inside: every point is in the unit cube,
    # so V <= 1; with the faces sampled, only the hull's facets between face points miss volume,
    # which is nil for points on a plane, so V -> 1 (slivers along the 12 edges: < 1 %)
    rng = np.random.default_rng(0)
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
    faces = []
    for axis in range(3):
        for side in (0.0, 1.0):
            f = rng.uniform(0, 1, (1500, 3))
            f[:, axis] = side
            faces.append(f)
    pts = np.vstack([corners, *faces, rng.uniform(0, 1, (15000, 3))])
    shape = alpha_shape(pts, alpha=0.3)
    assert 0.99 < shape.volume <= 1.0 + 1e-12
    assert shape.n_components == 1


def test_dense_sphere_volume_approaches_the_ball():
    rng = np.random.default_rng(1)
    inner = rng.normal(size=(20000, 3))
    inner *= (rng.random(20000) ** (1 / 3) / np.linalg.norm(inner, axis=1))[:, None]
    surf = rng.normal(size=(8000, 3))
    surf /= np.linalg.norm(surf, axis=1)[:, None]
    shape = alpha_shape(np.vstack([inner, surf]), alpha=0.4)
    ball = 4.0 / 3.0 * np.pi
    # inscribed polyhedron of 8000 surface points: its volume deficit is ~ 1 %, below 3 %
    assert 0.97 * ball < shape.volume < ball
    assert shape.area < 4 * np.pi and shape.area > 0.97 * 4 * np.pi


def test_infinite_alpha_is_the_convex_hull():
    pts = random_cloud(2000, 2)
    shape = alpha_shape(pts, np.inf)
    hull = ConvexHull(pts)
    assert shape.volume == pytest.approx(hull.volume, rel=1e-12)
    assert shape.area == pytest.approx(hull.area, rel=1e-12)


@pytest.mark.parametrize("alpha", [0.06, 0.1, 0.2])
def test_kept_tetrahedra_volume_and_faces_match_the_twin(alpha):
    pts = random_cloud(1500, 3)
    shape = alpha_shape(pts, alpha)
    twin = naive.alpha_tetrahedra(pts, alpha)
    assert {tuple(sorted(s)) for s in shape.simplices} == {tuple(sorted(s)) for s in twin}
    assert shape.volume == pytest.approx(naive.tetra_volume(pts, twin), rel=1e-10)
    assert {tuple(sorted(f)) for f in shape.boundary_faces} == naive.boundary_faces(twin)
    # outward orientation: the surface encloses +V
    assert signed_volume_of_surface(pts, shape.boundary_faces) == pytest.approx(shape.volume)


def test_contains_matches_brute_force():
    pts = random_cloud(800, 4)
    shape = alpha_shape(pts, 0.12)
    q = np.random.default_rng(5).uniform(-0.1, 1.1, size=(3000, 3))
    got = shape.contains(q)
    want = naive.in_tetrahedra(pts, shape.simplices, q)
    assert 0 < got.sum() < len(q)
    # points within 1e-9 of a face may go either way; there are none in a random sample
    np.testing.assert_array_equal(got, want)


def test_perfect_brick_lattice_is_its_box():
    # 4 x 10 x 8 touching bricks of 31 x 8 x 15 mm: corners are shared and every cell is
    # cospherical; the envelope is exactly the box 0.124 x 0.080 x 0.120 m
    p = make_packing((4, 10, 8))
    pts = p.corners.reshape(-1, 3)
    shape = alpha_shape(pts, 0.05)
    lx, ly, lz = 0.124, 0.080, 0.120
    assert shape.volume == pytest.approx(lx * ly * lz, rel=1e-9)
    assert shape.area == pytest.approx(2 * (lx * ly + ly * lz + lx * lz), rel=1e-9)
    assert shape.n_components == 1
    assert signed_volume_of_surface(pts, shape.boundary_faces) == pytest.approx(shape.volume)
    inside = p.centres + 0.001
    assert shape.contains(inside).all()
    assert not shape.contains(p.centres + np.array([1.0, 0, 0])).any()


def test_separated_bricks_are_separate_regions():
    # 40 mm gaps: a tetrahedron bridging two bricks spans >= 40 mm, so its circumradius is >= 20 mm;
    # a brick's own cells have circumradius = half its diagonal, sqrt(31^2 + 8^2 + 15^2) / 2 mm
    p = make_packing((3, 2, 2), gap=(0.04, 0.04, 0.04))
    own = 0.5 * np.sqrt(0.031**2 + 0.008**2 + 0.015**2)
    shape = alpha_shape(p.corners.reshape(-1, 3), own + 0.001)
    assert shape.n_components == 12
    assert shape.volume == pytest.approx(12 * 0.031 * 0.008 * 0.015, rel=1e-9)


def test_brick_cloud_envelope_is_one_region_with_outward_faces():
    cloud = make_brick_cloud(300, region=((0, 0.15), (0, 0.1), (0, 0.15)), seed=3)
    pts = cloud.corners.reshape(-1, 3)
    shape = alpha_shape(pts, 0.05)
    assert shape.n_components == 1
    assert signed_volume_of_surface(pts, shape.boundary_faces) == pytest.approx(shape.volume)
    grid = shape.to_pyvista()
    assert grid.n_cells == len(shape.simplices)
    assert float(grid.compute_cell_sizes().cell_data["Volume"].sum()) == pytest.approx(shape.volume)
    assert shape.surface().n_cells == len(shape.boundary_faces)


@pytest.mark.parametrize(
    "pts",
    [np.zeros((0, 3)), np.eye(3), np.column_stack([np.arange(10.0), np.arange(10.0), np.zeros(10)]),
     np.ones((6, 3))],
)
def test_degenerate_clouds_give_an_empty_shape(pts):
    shape = alpha_shape(pts, 1.0)
    assert shape.volume == 0.0 and shape.area == 0.0 and shape.n_components == 0
    assert shape.simplices.shape == (0, 4) and shape.boundary_faces.shape == (0, 3)
    assert not shape.contains([[0.5, 0.5, 0.0]]).any()


@pytest.mark.parametrize(
    "points, alpha, word",
    [
        (np.zeros((5, 2)), 1.0, "points"),
        (np.full((5, 3), np.nan), 1.0, "points"),
        (np.zeros((5, 3)), 0.0, "alpha"),
        (np.zeros((5, 3)), -1.0, "alpha"),
        (np.zeros((5, 3)), np.nan, "alpha"),
        (np.zeros((5, 3)), "big", "alpha"),
    ],
)
def test_bad_input_names_the_argument(points, alpha, word):
    with pytest.raises(ValueError, match=word):
        alpha_shape(points, alpha)


def test_contains_checks_its_query():
    with pytest.raises(ValueError, match="query"):
        alpha_shape(random_cloud(20, 0), 1.0).contains(np.zeros((3, 2)))


def test_volume_curve_matches_single_shapes():
    pts = random_cloud(600, 6)
    alphas = [0.05, 0.1, 0.2, np.inf]
    curve = alpha_volume_curve(pts, alphas)
    for a, v, n in zip(alphas, curve.volume.values, curve.n_components.values, strict=True):
        shape = alpha_shape(pts, a)
        assert v == pytest.approx(shape.volume, rel=1e-12, abs=1e-15)
        assert n == shape.n_components
    assert curve.attrs["hull_volume"] == pytest.approx(ConvexHull(pts).volume)
    with pytest.raises(ValueError, match="alphas"):
        alpha_volume_curve(pts, [0.1, -1.0])


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(5, 200))
def test_volume_grows_with_alpha_and_stays_below_the_hull(seed, n):
    pts = random_cloud(n, seed)
    alphas = np.array([0.05, 0.1, 0.2, 0.4, 0.8, np.inf])
    curve = alpha_volume_curve(pts, alphas)
    v = curve.volume.values
    assert np.all(np.diff(v) >= -1e-15)
    assert v[-1] == pytest.approx(ConvexHull(pts).volume, rel=1e-9)
    assert np.all(v <= v[-1] * (1 + 1e-12))


@pytest.mark.parametrize("alpha", [0.08, 0.2])
def test_agrees_with_vtk_delaunay3d_alpha(alpha):
    # an independent implementation of the same convention: VTK keeps tetrahedra whose
    # circumsphere radius is below its alpha (it also emits lower-dimensional cells: dropped)
    pv = pytest.importorskip("pyvista")
    pts = random_cloud(2000, 9)
    grid = pv.PolyData(pts).delaunay_3d(alpha=alpha, tol=1e-9)
    tets = grid.extract_cells_by_type(pv.CellType.TETRA)
    vtk_volume = float(tets.compute_cell_sizes(length=False, area=False).cell_data["Volume"].sum())
    shape = alpha_shape(pts, alpha)
    assert tets.n_cells == len(shape.simplices)
    assert shape.volume == pytest.approx(vtk_volume, rel=1e-7)
