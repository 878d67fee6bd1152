import numpy as np
import pytest
import xarray as xr

from flowpost.data import make_moving_front
from flowpost.density import x_density
from flowpost.front import smooth_curve, threshold_crossings, track_front
from flowpost.lowess import lowess_2d
from tests import naive


def surface(values, x, t):
    return xr.DataArray(values, dims=("time", "x"), coords={"time": t, "x": x})


def test_crossings_match_the_explicit_scan():
    rng = np.random.default_rng(0)
    values = rng.uniform(0, 10, size=(50, 30))
    values[3] = 0.0  # never reaches: NaN
    values[4, 0] = 9.0  # above at the first segment
    values[4, -1] = 9.0
    x = np.cumsum(rng.uniform(0.5, 1.5, 30))
    got = threshold_crossings(values, x, 6.0)
    want = naive.threshold_crossings(values, x, 6.0)
    np.testing.assert_allclose(got[0], want[0])
    np.testing.assert_allclose(got[1], want[1])
    assert np.isnan(got[0][3]) and got[0][4] == x[0] and got[1][4] == x[-1]


def test_linear_ramp_crossing_is_exact():
    # density rises linearly 0 -> 10 over x in [0, 1] then falls 10 -> 0 over [1, 2]:
    # the threshold 2.5 is reached at x = 0.25 and left at x = 1.75, on any grid
    x = np.linspace(0, 2, 41)
    row = 10 * np.minimum(x, 2 - x)
    ds = track_front(surface(np.vstack([row, row]), x, [0.0, 1.0]), threshold=2.5)
    np.testing.assert_allclose(ds.x_min, 0.25)
    np.testing.assert_allclose(ds.x_max, 1.75)
    np.testing.assert_allclose(ds.v_front, 0.0, atol=1e-12)


def test_moving_front_speeds_are_recovered_within_5_percent():
    m = make_moving_front(n_particles=3000, n_frames=60, dt=0.02, v_tail=0.5, v_front=1.5, seed=2)
    raw = x_density(m.x, m.time, bin_width=0.01)
    smooth = lowess_2d(raw, frac=0.01)
    ds = track_front(smooth, threshold=5.0)
    core = slice(5, -5)  # the local fits are one-sided at the first and last frames
    v_front = float(ds.v_front[core].mean())
    v_tail = float(ds.v_tail[core].mean())
    assert abs(v_front - m.v_front) < 0.05 * m.v_front
    assert abs(v_tail - m.v_tail) < 0.05 * m.v_tail
    # positions: a threshold far below the plateau (25-75 per segment) is crossed outside the mass,
    # by less than the neighbourhood radius in x, sqrt(frac / pi) * (x range)
    h = np.sqrt(0.01 / np.pi) * float(raw.x[-1] - raw.x[0])
    lead = (ds.x_max - m.front)[core]
    lag = (m.tail - ds.x_min)[core]
    assert 0 < float(lead.min()) and float(lead.max()) < h
    assert 0 < float(lag.min()) and float(lag.max()) < h
    assert ds.v_front.attrs["units"] == "m/s" and ds.x_max.attrs["units"] == "m"


def test_smooth_curve_follows_statsmodels_and_keeps_nans():
    from statsmodels.nonparametric.smoothers_lowess import lowess

    rng = np.random.default_rng(1)
    x = rng.uniform(0, 1, 300)
    y = np.sin(5 * x) + rng.normal(0, 0.1, 300)
    y[7] = np.nan
    got = smooth_curve(x, y, frac=0.2, delta=0.0)
    ok = np.isfinite(y)
    want = lowess(y[ok], x[ok], frac=0.2, it=0, delta=0.0, return_sorted=False)
    np.testing.assert_allclose(got[ok], want)
    assert np.isnan(got[7])


def test_smoothed_positions_give_the_same_constant_speed():
    t = np.linspace(0.0, 1.0, 21)
    x = np.arange(0.005, 3.0, 0.01)
    inside = (x[None, :] > 0.2 + 0.5 * t[:, None]) & (x[None, :] < 0.6 + 2.0 * t[:, None])
    ds = track_front(surface(10.0 * inside, x, t), threshold=5.0, smooth_frac=0.5)
    # positions are within one segment of a straight line, so the lowess line has slope 2 +- 2 %
    np.testing.assert_allclose(ds.v_front[2:-2], 2.0, rtol=0.02)


@pytest.mark.parametrize("bad", [np.zeros((3, 3)), surface(np.zeros((2, 3)), [0, 1, 2], [0, 1]).T])
def test_bad_surface_is_refused(bad):
    with pytest.raises(ValueError, match="density"):
        track_front(bad)


def test_bad_threshold_and_frac_are_refused():
    d = surface(np.zeros((2, 3)), [0.0, 1, 2], [0.0, 1])
    with pytest.raises(ValueError, match="threshold"):
        track_front(d, threshold=np.nan)
    with pytest.raises(ValueError, match="frac"):
        smooth_curve(np.arange(5.0), np.arange(5.0), frac=0.0)
