"""The exact Delaunay kernel (flowpost/geometry/_delaunay_kernels.py, _predicates_kernels.py) against
rational arithmetic and Qhull."""

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from flowpost.data import make_brick_cloud, make_packing
from flowpost.geometry import _predicates_kernels as pk
from flowpost.geometry.alpha import alpha_shape, triangulate
from tests.flowpost import naive

WS = np.zeros(pk.WORKSPACE)


def kept_set(shape):
    return set(map(tuple, np.sort(shape.simplices, axis=1)))


def five_points(kind, rng):
    if kind == "random":
        return rng.uniform(-1.0, 1.0, (5, 3))
    if kind == "box":  # 5 corners of a rotated brick: cospherical up to rounding
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
        corners = signs * np.array([0.0155, 0.0075, 0.004]) @ q.T + rng.uniform(0, 1, 3)
        return corners[rng.choice(8, 5, replace=False)]
    if kind == "lattice":  # exactly cospherical or coplanar in many draws
        return rng.integers(0, 3, (5, 3)) * 0.25
    if kind == "near":  # a lattice rounded off: ties broken at 1e-16
        return np.arange(0.0, 0.4, 0.02)[rng.integers(3, 7, (5, 3))]
    if kind == "sphere":  # on a sphere but for rounding, e moved off it by 1e-12 to 1e-17
        p = rng.normal(size=(5, 3))
        p /= np.linalg.norm(p, axis=1)[:, None]
        p[4] *= 1.0 + rng.choice([1e-12, 1e-14, -1e-15, 1e-16, 0.0, -1e-17])
        return 0.3 + 0.01 * p
    p = rng.uniform(0, 1, (5, 3))  # coplanar
    p[:, 2] = 0.1 * p[:, 0] + 0.3 * p[:, 1]
    return p


@pytest.mark.parametrize("kind", ["random", "box", "lattice", "near", "sphere", "coplanar"])
def test_predicates_are_exact(kind):
    rng = np.random.default_rng(7)
    for _ in range(150):
        p = np.ascontiguousarray(five_points(kind, rng))
        assert pk.orient(p, 0, 1, 2, 3, WS) == naive.orient_sign(p, 0, 1, 2, 3)
        assert pk.orient_exact(p, 0, 1, 2, 3, WS) == naive.orient_sign(p, 0, 1, 2, 3)
        want = naive.insphere_sign(p, 0, 1, 2, 3, 4)
        assert pk.insphere(p, 0, 1, 2, 3, 4, WS) == want
        assert pk.insphere_exact(p, 0, 1, 2, 3, 4, WS) == want


@pytest.mark.parametrize("kind", ["random", "box", "lattice", "near", "sphere", "coplanar"])
def test_filters_decide_only_with_the_exact_sign(kind):
    rng = np.random.default_rng(11)
    decided = 0
    for _ in range(300):
        p = np.ascontiguousarray(five_points(kind, rng))
        o = pk.orient_filter(p, 0, 1, 2, 3)
        assert o == 0 or o == naive.orient_sign(p, 0, 1, 2, 3)
        s = pk.insphere_filter(p, 0, 1, 2, 3, 4)
        assert s == 0 or s == naive.insphere_sign(p, 0, 1, 2, 3, 4)
        decided += s != 0
    if kind == "random":
        assert decided == 300


def _permanents(d):
    """Shewchuk's permanents of orient3d (rows d[0..2]) and of insphere (rows d[0..3], the
    differences to the fifth point), in floating point as Shewchuk's static bound takes them."""
    a = np.abs(d)
    m = lambda i, j: a[i, 0] * a[j, 1] + a[j, 0] * a[i, 1]  # noqa: E731
    o3 = (a[0, 0] * (a[1, 1] * a[2, 2] + a[1, 2] * a[2, 1])
          + a[0, 1] * (a[1, 0] * a[2, 2] + a[1, 2] * a[2, 0])
          + a[0, 2] * (a[1, 0] * a[2, 1] + a[1, 1] * a[2, 0]))
    ab, bc, cd, da, ac, bd = m(0, 1), m(1, 2), m(2, 3), m(3, 0), m(0, 2), m(1, 3)
    bcd = a[1, 2] * cd + a[2, 2] * bd + a[3, 2] * bc
    acd = a[0, 2] * cd + a[2, 2] * da + a[3, 2] * ac
    abd = a[0, 2] * bd + a[1, 2] * da + a[3, 2] * ab
    abc = a[0, 2] * bc + a[1, 2] * ac + a[2, 2] * ab
    lift = (d * d).sum(axis=1)
    isp = (lift[0] * bcd + lift[1] * acd) + (lift[2] * abd + lift[3] * abc)
    return o3, isp


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3, allow_subnormal=False), min_size=12, max_size=12),
       st.tuples(*[st.integers(-20, 20)] * 3))
@example([1.0, -1.0, 1.0] * 4, (0, 0, 0))  # every |difference| equal: both bounds are tight
def test_semi_static_bounds_never_undercut_the_permanents(values, exponents):
    # the filters are exact because their bound is never below Shewchuk's static bound,
    # whatever the spread of the differences along each axis
    d = np.array(values).reshape(4, 3) * 2.0 ** np.array(exponents, float)
    mx, my, mz = np.abs(d).max(axis=0)
    o3, isp = _permanents(d)
    m3x, m3y, m3z = np.abs(d[:3]).max(axis=0)
    assert pk.O3D_SEMI * (m3x * m3y * m3z) >= pk.O3D_BOUND * o3
    assert pk.ISP_SEMI * (mx * mx + my * my + mz * mz) * (mx * my * mz) >= pk.ISP_BOUND * isp


def test_perturbed_insphere_breaks_ties_consistently():
    # the 8 corners of the unit cube are cospherical: every in-sphere determinant is 0
    p = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
    a, b, c, d = 0, 1, 2, 4
    if pk.orient(p, a, b, c, d, WS) < 0:
        b, c = c, b
    for e in (3, 5, 6, 7):
        assert pk.insphere(p, a, b, c, d, e, WS) == 0
        s = pk.insphere_sos(p, a, b, c, d, e, WS)
        assert s in (-1, 1)
        # an even permutation of the tetrahedron's vertices does not change the answer
        assert pk.insphere_sos(p, b, c, a, d, e, WS) == s


def check_triangulation(tri):
    """Positive tetrahedra, symmetric neighbours and the empty-sphere property on every
    interior face, all in rational arithmetic."""
    v, s, nb = tri.vertices, tri.simplices, tri.neighbors
    for t in range(len(s)):
        assert naive.orient_sign(v, *s[t]) == 1
        for i in range(4):
            u = nb[t, i]
            if u < 0:
                continue
            assert t in nb[u]
            apex = (set(s[u]) - set(s[t])).pop()
            assert naive.insphere_sign(v, *s[t], apex) <= 0


@pytest.mark.parametrize("kind", ["random", "bricks", "lattice"])
def test_the_triangulation_is_delaunay(kind):
    rng = np.random.default_rng(3)
    if kind == "random":
        pts = rng.uniform(0, 1, (60, 3))
    elif kind == "bricks":
        pts = make_brick_cloud(8, region=((0, 0.05), (0, 0.05), (0, 0.05)), seed=1)
        pts = pts.corners.reshape(-1, 3)
    else:
        pts = np.stack(np.meshgrid(*[np.arange(4.0)] * 3), -1).reshape(-1, 3) * 0.5
    tri = triangulate(pts, alpha=0.3)
    assert tri.n_real < len(tri.simplices)  # the enclosing tetrahedron is there
    check_triangulation(tri)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("alpha", [0.05, 0.1, 0.3])
def test_random_cloud_keeps_qhulls_tetrahedra(seed, alpha):
    pts = np.random.default_rng(seed).uniform(0, 1, (3000, 3))
    fast = alpha_shape(pts, alpha)
    ref = alpha_shape(pts, alpha, kernel="qhull")
    assert kept_set(fast) == kept_set(ref)
    assert fast.volume == pytest.approx(ref.volume, rel=1e-12)
    assert fast.area == pytest.approx(ref.area, rel=1e-12)
    assert fast.n_components == ref.n_components
    # and the loop twin over scipy's Delaunay
    assert kept_set(fast) == set(map(tuple, np.sort(naive.alpha_tetrahedra(pts, alpha), axis=1)))


def test_brick_cloud_has_qhulls_volume_and_region():
    # 8 corners of a brick are cospherical: its cell may be cut into tetrahedra either way, so
    # compare what does not depend on the cut: volume, area, regions, and the union
    cloud = make_brick_cloud(1500, region=((0, 0.2), (0, 0.1), (0, 0.2)), seed=4)
    pts = cloud.corners.reshape(-1, 3)
    fast = alpha_shape(pts, 0.05)
    ref = alpha_shape(pts, 0.05, kernel="qhull")
    assert fast.volume == pytest.approx(ref.volume, rel=1e-12)
    assert fast.area == pytest.approx(ref.area, rel=1e-9)
    assert fast.n_components == ref.n_components
    q = np.random.default_rng(0).uniform((-0.02, -0.02, -0.02), (0.22, 0.12, 0.22), (20000, 3))
    np.testing.assert_array_equal(fast.contains(q), ref.contains(q))


@pytest.mark.parametrize("gap", [0.0, 0.004])
def test_brick_lattice_volume_is_exact(gap):
    # a perfect packing: with alpha = 0.05 m every cell is kept (the largest, a brick's own box,
    # has R = half its diagonal, 17.8 mm; the gap slabs are thinner), so the envelope is the
    # packing's box
    p = make_packing((3, 4, 5), gap=(gap, gap, gap))
    size = np.array([0.031, 0.008, 0.015])
    extent = np.array([3, 4, 5]) * (size + gap) - gap
    fast = alpha_shape(p.corners.reshape(-1, 3), 0.05)
    assert fast.volume == pytest.approx(np.prod(extent), rel=1e-12)
    assert fast.n_components == 1


def test_separated_brick_lattice_is_its_bricks():
    # 40 mm gaps: a tetrahedron bridging two bricks has R >= 20 mm; a brick's cells have
    # R = 17.8 mm, so alpha = 19 mm keeps each brick alone
    p = make_packing((3, 4, 5), gap=(0.04, 0.04, 0.04))
    alone = alpha_shape(p.corners.reshape(-1, 3), 0.019)
    assert alone.volume == pytest.approx(60 * 0.031 * 0.008 * 0.015, rel=1e-12)
    assert alone.n_components == 60


def test_integer_lattice_with_exact_ties():
    g = np.arange(5.0)
    pts = np.stack(np.meshgrid(g, g, g), -1).reshape(-1, 3)
    for alpha in (0.9, 1.5):
        fast = alpha_shape(pts, alpha)
        assert fast.volume == 64.0
        assert fast.area == 96.0
    assert alpha_shape(pts, 0.8).volume == 0.0  # the cells' radius is sqrt(3) / 2


def test_alpha_larger_than_the_cloud():
    pts = np.random.default_rng(5).uniform(0, 1, (500, 3))
    hull = ConvexHull(pts).volume
    for alpha in (10.0, 1e4):
        fast = alpha_shape(pts, alpha)
        ref = alpha_shape(pts, alpha, kernel="qhull")
        assert fast.volume == pytest.approx(ref.volume, rel=1e-12)
        assert fast.volume <= hull * (1 + 1e-12)
    assert alpha_shape(pts, np.inf).volume == pytest.approx(hull, rel=1e-12)


@pytest.mark.parametrize("pts", [
    np.eye(4, 3),
    np.vstack([np.eye(4, 3), np.eye(4, 3)]),  # every point twice
    np.vstack([np.eye(4, 3), [[0.25, 0.25, 0.25]]]),
    np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0.5, 0.5, 1e-9]]),
])
def test_tiny_clouds(pts):
    fast = alpha_shape(pts, 10.0)
    ref = alpha_shape(pts, 10.0, kernel="qhull")
    assert fast.volume == pytest.approx(ref.volume, rel=1e-12, abs=1e-300)
    assert fast.n_components == ref.n_components


def test_near_duplicate_corners_are_merged():
    # neighbouring bricks of a packing compute a shared corner with different roundings
    p = make_packing((4, 10, 8))
    pts = p.corners.reshape(-1, 3)
    fast = alpha_shape(pts, 0.05)
    assert fast.area == pytest.approx(2 * (0.124 * 0.080 + 0.080 * 0.120 + 0.124 * 0.120),
                                      rel=1e-12)
    assert len(fast.simplices) > 0 and not fast.contains(pts.mean(axis=0)[None] + 1.0).any()


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10**6), n=st.integers(5, 80), snap=st.sampled_from([0.0, 0.25, 0.5]),
       dup=st.booleans())
def test_volume_matches_qhull_on_degenerate_input(seed, n, snap, dup):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 2, (n, 3))
    if snap:  # a lattice: coplanar and cospherical subsets everywhere
        pts = np.round(pts / snap) * snap
    if dup:
        pts = np.vstack([pts, pts[: n // 3]])
    ref = alpha_shape(pts, 0.7, kernel="qhull")
    fast = alpha_shape(pts, 0.7)
    assert fast.volume == pytest.approx(ref.volume, rel=1e-12, abs=1e-12)
    tri = triangulate(pts, 0.7)
    if tri is not None and len(tri.simplices) < 400:
        check_triangulation(tri)


def test_buffers_grow_on_quadratic_triangulations():
    # points on the moment curve (t, t^2, t^3) have a Delaunay triangulation of ~n^2 / 2
    # tetrahedra, far over the ~7 per point the buffers start with; points on a sphere around
    # its centre make one cavity of every tetrahedron when the centre comes in
    t = np.linspace(0.0, 1.0, 120)
    curve = np.column_stack([t, t**2, t**3])
    rng = np.random.default_rng(2)
    sphere = rng.normal(size=(3000, 3))
    sphere /= np.linalg.norm(sphere, axis=1)[:, None]
    for pts, alpha in ((curve, 10.0), (np.vstack([sphere, [[0.0, 0.0, 0.0]]]), 5.0)):
        tri = triangulate(pts, alpha)
        assert tri.n_real > 0
        ref = alpha_shape(pts, alpha, kernel="qhull")
        assert alpha_shape(pts, alpha).volume == pytest.approx(ref.volume, rel=1e-12)
    assert triangulate(curve, 10.0).n_real > 10 * len(curve)


def circumcentres(points, simplices):
    """(K, 3) circumcentres, each from its vertices in increasing index (the same rounding
    whichever triangulation lists the tetrahedron)."""
    s = np.sort(simplices, axis=1)
    a = points[s[:, 0]]
    m = 2.0 * (points[s[:, 1:]] - a[:, None, :])  # (K, 3, 3)
    rhs = (points[s[:, 1:]] ** 2).sum(axis=2) - (a**2).sum(axis=1)[:, None]
    return np.linalg.solve(m, rhs[..., None])[..., 0]


@pytest.mark.parametrize("seed", [0, 1])
def test_locality_rule_blocks_give_the_whole_clouds_tetrahedra(seed):
    # docs/algorithms.md, "Blocks": each block triangulates the points within h = alpha of it
    # and keeps the tetrahedra with R < alpha whose circumcentre it owns
    pts = np.random.default_rng(seed).uniform(0, 1, (4000, 3))
    alpha = 0.12
    whole = alpha_shape(pts, alpha)
    cuts = [-np.inf, 0.3, 0.55, np.inf]  # circumcentres may lie outside the cloud
    kept = set()
    volume = 0.0
    for lo, hi in zip(cuts[:-1], cuts[1:], strict=True):
        rows = np.flatnonzero((pts[:, 0] >= lo - alpha) & (pts[:, 0] < hi + alpha))
        block = alpha_shape(pts[rows], alpha)
        tets = rows[block.simplices]
        c = circumcentres(pts, tets)
        own = (c[:, 0] >= lo) & (c[:, 0] < hi)
        kept |= set(map(tuple, np.sort(tets[own], axis=1)))
        volume += naive.tetra_volume(pts, tets[own])
    assert kept == kept_set(whole)
    assert volume == pytest.approx(whole.volume, rel=1e-12)


def test_finish_renumbers_and_measures_every_tetrahedron():
    """finish: the kernel's tetrahedra in the caller's numbering, real ones first, with the
    neighbours remapped and each real tetrahedron's volume and circumradius."""
    from flowpost.geometry import _delaunay_kernels as dk

    pts = np.random.default_rng(5).uniform(0, 1, (200, 3))
    order = dk.brio_order(pts)
    ext, tets, nbr, _dup, status = dk.delaunay(np.ascontiguousarray(pts[order]), 0.3, 0.0)
    assert status == 0
    simplices, neighbors, n_real, six_v, radius, flat = dk.finish(ext, tets, nbr, order)
    vertices = np.vstack([pts, ext[:4]])

    def as_coords(p, rows):
        return {tuple(sorted(map(tuple, p[r]))) for r in rows}

    assert as_coords(vertices, simplices) == as_coords(ext, tets)  # the same tetrahedra
    real = (simplices < len(pts)).all(axis=1)
    assert real[:n_real].all() and not real[n_real:].any()
    for t in range(len(simplices)):
        for i in range(4):
            u = neighbors[t, i]
            if u >= 0:  # across face i: a tetrahedron holding the three other vertices
                assert set(np.delete(simplices[t], i)) <= set(simplices[u])
                assert simplices[t, i] not in simplices[u]
    ref_r = np.array([naive.circumradius(*pts[s]) for s in simplices[:n_real]])
    np.testing.assert_allclose(radius[:n_real], ref_r, rtol=1e-9)
    ref_v = [naive.tetra_volume(pts, simplices[t:t + 1]) for t in range(n_real)]
    np.testing.assert_allclose(np.abs(six_v[:n_real]) / 6, ref_v, rtol=1e-9)
    assert np.isinf(radius[n_real:]).all() and not flat.any()
