import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flowpost.geometry.alpha import alpha_shape
from flowpost.geometry.interpolation import interpolate, interpolation_nodes, plane_field
from tests.flowpost import naive


def cloud(n=800, seed=0):
    return np.random.default_rng(seed).uniform(0.0, 1.0, size=(n, 3))


def test_linear_field_is_exact_inside_and_nan_outside():
    pts = cloud()
    coef = np.array([1.5, -2.0, 0.5])
    values = 3.0 + pts @ coef
    q = np.random.default_rng(1).uniform(-0.2, 1.2, size=(5000, 3))
    got = interpolate(pts, values, q, alpha=0.15)
    inside = alpha_shape(pts, 0.15).contains(q)
    assert 0 < inside.sum() < len(q)
    np.testing.assert_array_equal(np.isfinite(got), inside)
    np.testing.assert_allclose(got[inside], 3.0 + q[inside] @ coef, atol=1e-12)


def test_several_components_and_the_naive_twin():
    pts = cloud(300, 2)
    values = np.column_stack([np.sin(4 * pts[:, 0]), pts[:, 1] ** 2, np.cos(pts[:, 2])])
    q = np.random.default_rng(3).uniform(0.0, 1.0, size=(400, 3))
    shape = alpha_shape(pts, 0.2)
    got = interpolate(pts, values, q, alpha=0.2, shape=shape)
    want = naive.interpolate(pts, shape.simplices, values, q)
    assert got.shape == (400, 3)
    np.testing.assert_allclose(got, want, atol=1e-12)  # NaN where both are NaN


def test_interpolation_nodes_are_the_values_the_result_depends_on():
    # a plane through a cloud: the nodes are the corners of the tetrahedra holding the grid
    pts = cloud(600, 7)
    q = np.column_stack([np.random.default_rng(8).uniform(0.0, 1.0, (300, 2)), np.full(300, 0.5)])
    shape = alpha_shape(pts, 0.2)
    nodes = interpolation_nodes(pts, q, 0.2, shape=shape)
    assert 0 < len(nodes) < len(pts) and np.all(np.diff(nodes) > 0)
    values = np.random.default_rng(9).normal(size=len(pts))
    full = interpolate(pts, values, q, alpha=0.2, shape=shape)
    # every other value, even NaN, leaves the result as it was
    others = values.copy()
    others[np.setdiff1d(np.arange(len(pts)), nodes)] = np.nan
    np.testing.assert_array_equal(interpolate(pts, others, q, alpha=0.2, shape=shape), full)
    # and each node is read by some query point: NaN there turns a finite result into NaN
    for k in nodes[:: max(1, len(nodes) // 10)]:
        one = values.copy()
        one[k] = np.nan
        got = interpolate(pts, one, q, alpha=0.2, shape=shape)
        assert np.isnan(got[np.isfinite(full)]).any()
    # the nodes lie near the plane: a tetrahedron of circumradius < 0.2 spans at most 0.4
    assert np.all(np.abs(pts[nodes, 2] - 0.5) < 0.4)


def test_query_at_the_nodes_returns_their_values():
    pts = cloud(500, 4)
    values = np.random.default_rng(5).normal(size=500)
    got = interpolate(pts, values, pts, alpha=np.inf)
    np.testing.assert_allclose(got, values, atol=1e-9)


def test_lattice_with_cospherical_cells_and_a_plane_through_the_nodes():
    # centres on a cubic lattice (every cell cospherical, Qhull makes flat tetrahedra) and a plane
    # z = 0.02 through a lattice plane: every grid point inside the block must be found and exact
    g = np.arange(6) * 0.01
    pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    values = 1.0 + 2.0 * pts[:, 0] - 3.0 * pts[:, 1] + 4.0 * pts[:, 2]
    f = plane_field(pts, values, plane="z", offset=0.02, spacing=0.0025, alpha=0.0101)
    assert f.dims == ("y", "x") and f.shape == (21, 21)
    x, y = np.meshgrid(f.x.values, f.y.values)
    assert np.isfinite(f.values).all()
    np.testing.assert_allclose(f.values, 1.0 + 2.0 * x - 3.0 * y + 4.0 * 0.02, atol=1e-12)
    assert float(f.z) == 0.02 and f.x.attrs["units"] == "m"


def test_plane_field_is_nan_off_the_flow_and_keeps_components():
    pts = cloud(600, 6) * np.array([1.0, 1.0, 0.2])
    values = np.column_stack([pts[:, 0], 2 * pts[:, 1]])
    f = plane_field(pts, values, plane="y", offset=0.5, spacing=0.05, alpha=0.3,
                    extent=((-0.5, 1.5), (0.0, 0.2)))
    assert f.dims == ("z", "x", "component")
    xs = f.x.values
    outside = (xs < 0) | (xs > 1)
    assert np.isnan(f.values[:, outside]).all()
    inner = np.isfinite(f.values[..., 0])
    xx = np.broadcast_to(xs, inner.shape)
    np.testing.assert_allclose(f.values[..., 0][inner], xx[inner], atol=1e-12)
    np.testing.assert_allclose(f.values[..., 1][inner], 1.0, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(values=np.zeros(9)), "values"),
        (dict(values=np.zeros((10, 2, 2))), "values"),
        (dict(centres=np.zeros((10, 2))), "centres"),
        (dict(query_points=np.zeros((4, 2))), "query_points"),
        (dict(query_points=np.full((4, 3), np.nan)), "query_points"),
        (dict(alpha=0.0), "alpha"),
        (dict(alpha=-1.0), "alpha"),
    ],
)
def test_bad_input_names_the_argument(kwargs, word):
    base = dict(centres=cloud(10), values=np.zeros(10), query_points=np.zeros((4, 3)), alpha=1.0)
    base.update(kwargs)
    with pytest.raises(ValueError, match=word):
        interpolate(**base)


def test_mismatched_shape_is_refused():
    pts = cloud(50)
    with pytest.raises(ValueError, match="shape"):
        interpolate(pts, np.zeros(50), pts, alpha=0.5, shape=alpha_shape(pts, 0.4))


@pytest.mark.parametrize(
    "kwargs, word",
    [(dict(plane="w"), "plane"), (dict(spacing=0.0), "spacing"), (dict(offset=np.nan), "offset"),
     (dict(extent=((1.0, 0.0), (0.0, 1.0))), "extent")],
)
def test_plane_field_bad_input(kwargs, word):
    with pytest.raises(ValueError, match=word):
        plane_field(cloud(30), np.zeros(30), **kwargs)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), c=st.lists(st.floats(-100, 100), min_size=4, max_size=4))
def test_linear_fields_are_interpolated_exactly(seed, c):
    pts = cloud(60, seed)
    values = c[0] + pts @ np.array(c[1:])
    q = np.random.default_rng(seed + 1).uniform(0, 1, (200, 3))
    got = interpolate(pts, values, q, alpha=np.inf)
    inside = np.isfinite(got)
    scale = 1 + sum(abs(v) for v in c)
    np.testing.assert_allclose(got[inside], values_at(q[inside], c), atol=1e-10 * scale)


def values_at(q, c):
    return c[0] + q @ np.array(c[1:])
