import numpy as np
import pytest
import xarray as xr

from flowpost.data import make_moving_front
from flowpost.density import x_density
from flowpost.front import (
    particle_front,
    smooth_curve,
    threshold_crossings,
    track_front,
    window_crossings,
)
from flowpost.lowess import lowess_2d
from tests.flowpost import naive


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


def paper_front(seed):
    # the paper's kinematics (Sect. 3.3, Fig. 5b): the front accelerates from rest at 7 m/s^2 on
    # the slope to sqrt(2 * 7 * 1.8) = 5.02 m/s at X = 0, then decelerates at 4.5 m/s^2 on the
    # plane; the slower tail; 30 strays over 0.3 m ahead (at most 2 per 1 cm segment, below 5)
    return make_moving_front(n_particles=6000, n_frames=201, dt=0.01, x_tail0=-2.2,
                             x_front0=-1.8, v_tail=0.0, v_front=0.0, accel=(4.0, 7.0),
                             decel=4.5, n_stray=30, stray_spread=0.3, seed=seed)


@pytest.mark.parametrize("seed", [0, 1])
def test_paper_like_front_is_found_within_a_segment_at_the_default(seed):
    from flowpost.lowess import default_bandwidth

    m = paper_front(seed)
    raw = x_density(m.x, m.time, bin_width=0.01)
    dt = default_bandwidth(raw)[1]          # what analyse uses: 3 frame intervals
    ds = particle_front(m.x, m.time, threshold=5.0, width=0.01, smooth_bandwidth=dt)
    # the mass holds >= 6000 * 0.01 / 3 m = 20 particles per segment, the strays at most 2, so
    # the true threshold front and tail are the mass's ends: within one segment at every frame
    assert np.abs(ds.x_max - m.front).max() <= 0.01
    assert np.abs(ds.x_min - m.tail).max() <= 0.01
    for v, true in ((ds.v_front.values, m.front_speed), (ds.v_tail.values, m.tail_speed)):
        fast = np.abs(true) >= 1.0
        # within 5 % where the end moves at 1 m/s or more, within 5 % of its top speed elsewhere
        assert np.all(np.abs(v - true)[fast] <= 0.05 * np.abs(true[fast]))
        assert np.all(np.abs(v - true)[~fast] <= 0.05 * true.max())


def test_crossing_of_the_smoothed_surface_runs_ahead_of_a_fast_front():
    # what issue 14 reported, kept as a measured fact: a neighbourhood of +-dt in time smears a
    # front moving at v over about +-v dt in x, so at 5 m/s even 2 frames put the crossing of
    # the smoothed surface several segments ahead of the particles
    m = paper_front(0)
    raw = x_density(m.x, m.time, bin_width=0.01)
    ds = track_front(lowess_2d(raw, bandwidth=(0.02, 0.02)), threshold=5.0)
    assert float((ds.x_max - m.front).max()) > 0.03


def test_window_crossings_match_the_explicit_count():
    rng = np.random.default_rng(3)
    frames = [np.sort(rng.normal(0.0, 0.05, n)) for n in (40, 3, 200)]
    kept = [rng.random(len(f)) < 0.9 for f in frames]
    got = window_crossings(frames, width=0.01, threshold=5, kept=kept)
    want = naive.window_crossings([f[k] for f, k in zip(frames, kept, strict=True)], 0.01, 5)
    np.testing.assert_allclose(got[0], want[0])
    np.testing.assert_allclose(got[1], want[1])
    assert np.isnan(got[1][1])          # 3 particles never make 5 in a segment


def test_window_front_is_a_kept_particle():
    rng = np.random.default_rng(5)
    x = rng.normal(0.0, 0.1, (6, 300))
    kept = rng.random(x.shape) < 0.8
    x_min, x_max = window_crossings(x, kept=kept)
    for i in range(len(x)):
        assert x_max[i] in x[i][kept[i]] and x_min[i] in x[i][kept[i]]


def test_time_smoothing_keeps_straight_fronts_and_records_itself():
    t = np.linspace(0.0, 1.0, 21)
    x = np.arange(0.005, 3.0, 0.01)
    inside = (x[None, :] > 0.2 + 0.5 * t[:, None]) & (x[None, :] < 0.6 + 2.0 * t[:, None])
    ds = track_front(surface(10.0 * inside, x, t), threshold=5.0, smooth_bandwidth=0.15)
    # the crossings lie on lines to within the grid's rounding; a local line keeps a line
    np.testing.assert_allclose(ds.v_front[2:-2], 2.0, rtol=0.02)
    assert ds.attrs["smooth_bandwidth"] == 0.15
    np.testing.assert_array_equal(ds.x_max_raw, track_front(surface(10.0 * inside, x, t)).x_max)


def test_smooth_curve_with_a_bandwidth_is_the_local_linear_twin():
    rng = np.random.default_rng(9)
    t = np.sort(rng.uniform(0.0, 1.0, 60))
    y = np.sin(4 * t) + rng.normal(0, 0.05, 60)
    y[10] = np.nan
    got = smooth_curve(t, y, bandwidth=0.1)
    ok = np.isfinite(y)
    want = naive.lowess_2d(np.array([0.0]), t[ok] / 0.1, y[ok, None], None, h=1.0)[:, 0]
    np.testing.assert_allclose(got[ok], want, atol=1e-10)
    assert np.isnan(got[10])


def test_bad_smoothing_arguments_are_refused():
    d = surface(np.zeros((2, 3)), [0.0, 1, 2], [0.0, 1])
    with pytest.raises(ValueError, match="at most one"):
        track_front(d, smooth_frac=0.5, smooth_bandwidth=0.1)
    with pytest.raises(ValueError, match="smooth_bandwidth"):
        track_front(d, smooth_bandwidth=-1.0)
    with pytest.raises(ValueError, match="exactly one"):
        smooth_curve(np.arange(5.0), np.arange(5.0))
    with pytest.raises(ValueError, match="repeated"):
        smooth_curve(np.array([0.0, 1, 1]), np.arange(3.0), bandwidth=0.5)
    with pytest.raises(ValueError, match="kept"):
        window_crossings([np.zeros(3)], kept=[np.ones(2, bool)])
