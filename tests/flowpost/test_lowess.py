import numpy as np
import pytest
import xarray as xr
from hypothesis import given, settings
from hypothesis import strategies as st
from statsmodels.nonparametric.smoothers_lowess import lowess as sm_lowess

from flowpost.fronts.lowess import lowess_2d
from tests.flowpost import naive

skmisc_loess = pytest.importorskip("skmisc.loess")


def surface(values, x, t):
    return xr.DataArray(values, dims=("time", "x"), coords={"time": t, "x": x})


def noisy(nx=30, nt=20, seed=1):
    rng = np.random.default_rng(seed)
    x, t = np.linspace(-0.5, 1.0, nx), np.linspace(0.0, 2.0, nt)
    y = np.sin(3 * x[None, :]) * np.cos(2 * t[:, None]) + rng.normal(0, 0.1, (nt, nx))
    return surface(y, x, t)


def skmisc_fit(u, v, y, frac):
    """skmisc.loess on the scaled grid, degree 1, no normalisation, exact (direct) surface."""
    uu, vv = np.meshgrid(u, v)
    n = uu.size
    # skmisc reads its (n, 2) input column-major: np.column_stack([u, v]) would be misread as
    # interleaved pairs; the concatenation lays u then v out as its reader expects
    xy = np.concatenate([uu.ravel(), vv.ravel()]).reshape(n, 2)
    model = skmisc_loess.loess(
        xy, y.ravel(), span=frac, degree=1, family="gaussian", normalize=False, surface="direct"
    )
    model.fit()
    return model.outputs.fitted_values.reshape(y.shape)


@pytest.mark.parametrize("frac", [0.05, 0.1, 0.3])
def test_matches_scikit_misc_loess(frac):
    d = noisy()
    x, t = d.x.values, d.time.values
    u = (x - x[0]) / (x[-1] - x[0])  # the default scaling: both axes to [0, 1]
    v = (t - t[0]) / (t[-1] - t[0])
    np.testing.assert_allclose(lowess_2d(d, frac=frac).values, skmisc_fit(u, v, d.values, frac),
                               atol=1e-10)


def test_matches_direct_weighted_least_squares_twin_on_uneven_times():
    rng = np.random.default_rng(3)
    x = np.linspace(0, 1, 25)
    t = np.sort(rng.uniform(0, 1, 15))  # uneven: the FFT interior path is not used
    y = rng.normal(size=(15, 25))
    frac = 0.08
    q = int(frac * y.size)
    u, v = x, (t - t[0]) / (t[-1] - t[0])
    np.testing.assert_allclose(lowess_2d(surface(y, x, t), frac=frac).values,
                               naive.lowess_2d(u, v, y, q), atol=1e-10)


def test_fast_interior_path_matches_twin_on_a_larger_even_grid():
    # 60 x 40 grid with frac 0.02: q = 48, many points lie farther than h from every edge
    d = noisy(nx=60, nt=40, seed=5)
    x, t = d.x.values, d.time.values
    u, v = (x - x[0]) / (x[-1] - x[0]), (t - t[0]) / (t[-1] - t[0])
    np.testing.assert_allclose(lowess_2d(d, frac=0.02).values,
                               naive.lowess_2d(u, v, d.values, 48), atol=1e-10)


@pytest.mark.parametrize("frac", [0.01, 0.2])
def test_plane_is_reproduced_exactly_by_ours_and_by_skmisc(frac):
    x, t = np.linspace(0.0, 3.5, 70), np.linspace(0.0, 2.0, 40)
    plane = 4.0 + 2.5 * x[None, :] - 7.0 * t[:, None]
    d = surface(plane, x, t)
    np.testing.assert_allclose(lowess_2d(d, frac=frac).values, plane, rtol=0, atol=1e-11)
    np.testing.assert_allclose(lowess_2d(d, frac=frac, iterations=3).values, plane, atol=1e-11)
    u, v = x / 3.5, t / 2.0
    np.testing.assert_allclose(skmisc_fit(u, v, plane, frac), plane, atol=1e-9)


def test_constant_in_time_matches_statsmodels_one_dimensional_lowess():
    # with t_scale huge, distances are |x - x0| and every frame of the q nearest columns is in the
    # neighbourhood: q = k * nt points is exactly k nearest columns, i.e. 1-D lowess with frac k/nx
    rng = np.random.default_rng(7)
    nx, nt, k = 80, 10, 16
    x = np.sort(rng.uniform(0, 1, nx))
    profile = np.cos(4 * x) + rng.normal(0, 0.2, nx)
    t = np.linspace(0.0, 1.0, nt)
    d = surface(np.tile(profile, (nt, 1)), x, t)
    ours = lowess_2d(d, frac=k / nx, scale=(1.0, 1e9)).values
    ref = sm_lowess(profile, x, frac=k / nx, it=0, delta=0.0, return_sorted=False)
    np.testing.assert_allclose(ours, np.tile(ref, (nt, 1)), atol=1e-8)


def test_robust_iterations_resist_an_outlier():
    rng = np.random.default_rng(11)
    x, t = np.linspace(0, 1, 40), np.linspace(0, 1, 30)
    plane = 1.0 + x[None, :] + t[:, None]
    spiked = plane + rng.normal(0, 0.01, plane.shape)
    spiked[15, 20] += 1000.0
    d = surface(spiked, x, t)
    plain = lowess_2d(d, frac=0.05).values
    robust = lowess_2d(d, frac=0.05, iterations=3).values
    # q = 60 neighbours: the spike's tricube weight share is at most 1/sum(w) ~ 1/20, so the plain
    # fit near it is off by tens; the bisquare gives the spike weight 0, leaving noise-level error
    assert np.abs(plain - plane).max() > 10.0
    assert np.abs(robust - plane).max() < 0.05


def test_keeps_coords_and_attrs():
    d = noisy()
    d.attrs["units"] = "1"
    out = lowess_2d(d, frac=0.1)
    assert out.dims == d.dims and out.attrs["units"] == "1" and out.attrs["lowess_frac"] == 0.1
    np.testing.assert_array_equal(out.x, d.x)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(frac=0.0), "frac"),
        (dict(frac=1.5), "frac"),
        (dict(frac=0.001), "frac"),  # too few neighbours
        (dict(iterations=-1), "iterations"),
        (dict(scale=(1.0, 0.0)), "scale"),
    ],
)
def test_bad_parameters_name_the_argument(kwargs, word):
    with pytest.raises(ValueError, match=word):
        lowess_2d(noisy(), **kwargs)


def test_bad_surfaces_are_refused():
    with pytest.raises(ValueError, match="density"):
        lowess_2d(np.zeros((3, 3)))
    d = noisy()
    with pytest.raises(ValueError, match="density"):
        lowess_2d(d.transpose())
    bad = d.copy()
    bad.values[0, 0] = np.nan
    with pytest.raises(ValueError, match="density"):
        lowess_2d(bad)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 1000), a=st.floats(-10, 10), b=st.floats(-10, 10))
def test_affine_equivariance(seed, a, b):
    # local least squares is linear in y and reproduces constants: lowess(a y + b) = a lowess(y) + b
    d = noisy(nx=20, nt=12, seed=seed)
    base = lowess_2d(d, frac=0.1).values
    moved = lowess_2d(d * a + b, frac=0.1).values
    np.testing.assert_allclose(moved, a * base + b, atol=1e-9 * (1 + abs(a) + abs(b)))


@pytest.mark.parametrize("iterations", [0, 2])
def test_single_frame_is_statsmodels_lowess_including_robustness(iterations):
    # one frame: distances are |x - x0|, so the fit is 1-D LOWESS with the same frac, and the
    # bisquare iterations (residuals over 6 median |e|) are statsmodels' `it`
    rng = np.random.default_rng(12)
    x = np.sort(rng.uniform(0, 1, 200))
    y = np.sin(6 * x) + rng.normal(0, 0.2, 200)
    y[50] += 5.0  # an outlier for the robust iterations to remove
    d = surface(y[None, :], x, [0.0])
    ours = lowess_2d(d, frac=0.1, iterations=iterations).values[0]
    ref = sm_lowess(y, x, frac=0.1, it=iterations, delta=0.0, return_sorted=False)
    np.testing.assert_allclose(ours, ref, atol=1e-10)


def test_fixed_bandwidth_matches_the_twin_on_even_and_uneven_grids():
    # even 60 x 40 grid: most points are fitted by FFT, the rest directly
    d = noisy(nx=60, nt=40, seed=5)
    x, t = d.x.values, d.time.values
    dx, dt = 4.0 * (x[1] - x[0]), 3.5 * (t[1] - t[0])
    want = naive.lowess_2d((x - x[0]) / dx, (t - t[0]) / dt, d.values, None, h=1.0)
    np.testing.assert_allclose(lowess_2d(d, bandwidth=(dx, dt)).values, want, atol=1e-10)
    rng = np.random.default_rng(4)
    tu = np.sort(rng.uniform(0, 2, 25))
    du = surface(rng.normal(size=(25, 60)), x, tu)
    want = naive.lowess_2d((x - x[0]) / 0.08, (tu - tu[0]) / 0.25, du.values, None, h=1.0)
    np.testing.assert_allclose(lowess_2d(du, bandwidth=(0.08, 0.25)).values, want, atol=1e-10)


def test_fixed_bandwidth_reproduces_a_plane_and_records_itself():
    x, t = np.linspace(0.0, 3.5, 70), np.linspace(0.0, 2.0, 40)
    plane = 4.0 + 2.5 * x[None, :] - 7.0 * t[:, None]
    out = lowess_2d(surface(plane, x, t), bandwidth=(0.2, 0.1), iterations=2)
    np.testing.assert_allclose(out.values, plane, atol=1e-11)
    assert out.attrs["lowess_bandwidth"] == [0.2, 0.1] and "lowess_frac" not in out.attrs


def test_default_is_three_segments_by_three_frames_whatever_the_extent():
    # a bump far from the edges, then the same bump on a domain three times longer: with a fixed
    # neighbourhood the smoothed bump is identical (a fraction of the grid would not be)
    rng = np.random.default_rng(8)
    x = 0.005 + 0.01 * np.arange(100)
    t = 0.01 * np.arange(30)
    y = np.zeros((30, 100))
    y[5:25, 30:70] = rng.poisson(20, (20, 40))
    d = surface(y, x, t)
    d.attrs["bin_width"] = 0.01
    longer = surface(np.hstack([y, np.zeros((30, 200))]), 0.005 + 0.01 * np.arange(300), t)
    longer.attrs["bin_width"] = 0.01
    short, long_ = lowess_2d(d), lowess_2d(longer)
    np.testing.assert_allclose(short.attrs["lowess_bandwidth"], [0.03, 0.03])
    np.testing.assert_allclose(long_.values[:, :100], short.values, atol=1e-10)
    np.testing.assert_allclose(lowess_2d(d, bandwidth=(0.03, 0.03)).values, short.values,
                               atol=1e-10)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(bandwidth=(0.1, 0.0)), "bandwidth"),
        (dict(bandwidth=0.1), "bandwidth"),
        (dict(bandwidth=(0.1, 0.1), frac=0.1), "one of them"),
        (dict(scale=(1.0, 1.0)), "scale"),
    ],
)
def test_bad_bandwidth_names_the_argument(kwargs, word):
    with pytest.raises(ValueError, match=word):
        lowess_2d(noisy(), **kwargs)
