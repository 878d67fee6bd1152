import numpy as np
import pytest
import xarray as xr

from flowpost.data import make_moving_front
from flowpost.fronts.density import x_density
from flowpost.fronts.front import (
    PLANE_BANDWIDTH,
    decelerating_fit,
    front_on_plane,
    particle_front,
    smooth_curve,
    threshold_crossings,
    track_front,
    window_crossings,
)
from flowpost.fronts.lowess import lowess_2d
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
    from flowpost.fronts.lowess import default_bandwidth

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


# ---------------------------------------------------------------------------------------------
# The front on the horizontal plane (Fig. 5b, issue 27)
# ---------------------------------------------------------------------------------------------

FRAMES = np.arange(-10, 51) * 0.01            # 0.01 s frames, t = 0 exactly at index 10


def test_front_at_constant_speed_gives_that_speed_at_every_frame():
    # x = v t is non-decreasing, so the monotone fit is x itself, and a weighted least-squares
    # line through points on a line is that line, one-sided windows included: slope v exactly
    v = 1.7
    curve = front_on_plane(FRAMES, v * FRAMES - 0.2, transition_x=-0.2)
    np.testing.assert_allclose(curve.velocity, v, rtol=1e-9)
    np.testing.assert_allclose(curve.x, v * curve.time, atol=1e-12)
    assert curve.velocity.attrs["units"] == "m/s" and curve.x.attrs["units"] == "m"


def test_uniform_deceleration_gives_v0_minus_a_t_within_a_h():
    # x = v0 t - a t^2 / 2 up to the stop at t_s = v0 / a = 0.5 s. Around t0, x(t0 + s) =
    # x(t0) + v(t0) s - a s^2 / 2, so the fitted slope is v(t0) - (a / 2) b, b the weighted
    # least-squares slope of s^2 against s: a weighted mean of the secant slopes s_i + s_j of
    # the window's pairs, so |b| < 2 h, and b = 0 where the window is symmetric (a full window
    # of evenly spaced frames): exact in the interior, within a h at the ends
    v0, a, h = 2.0, 4.0, PLANE_BANDWIDTH
    x = np.where(FRAMES < 0, v0 * FRAMES, v0 * FRAMES - 0.5 * a * FRAMES ** 2)
    curve = front_on_plane(FRAMES, x, stop_time=v0 / a, bandwidth=h)
    t = curve.time.values
    err = curve.velocity.values - (v0 - a * t)
    assert np.all(np.abs(err) < a * h)
    full = (t - t[0] >= h) & (t[-1] - t >= h)
    assert full.sum() > 30
    np.testing.assert_allclose(err[full], 0.0, atol=1e-9)
    assert np.abs(err[~full]).max() > 0.01       # the ends do carry the one-sided bias


def test_jittery_front_never_steps_back_and_never_moves_backwards():
    rng = np.random.default_rng(4)
    truth = np.where(FRAMES < 0, 2.0 * FRAMES, 2.0 * FRAMES - 2.0 * FRAMES ** 2)
    jitter = rng.uniform(-0.015, 0.015, len(FRAMES))
    jitter -= np.where(rng.random(len(FRAMES)) < 0.2, 0.02, 0.0)    # dips back by 2 cm
    raw = truth + jitter
    curve = front_on_plane(FRAMES, raw)
    assert np.any(np.diff(curve.x_raw) < -0.01)                     # the input does step back
    assert np.all(np.diff(curve.x) >= 0) and np.all(curve.x >= 0)
    assert np.all(curve.velocity >= 0)
    # the least-squares non-decreasing fit is max_j min_k of the means of raw[j..k] (j <= i <= k):
    # with raw = truth + e, truth non-decreasing and |e| <= E, each such mean lies within E of
    # truth[i] from the side that bounds the max-min, so the fit is within E of the truth
    k = np.searchsorted(FRAMES, curve.time.values)
    assert np.abs(curve.x.values - truth[k]).max() <= np.abs(jitter).max()


def test_velocity_sign_survives_rounding():
    # a front at rest 7.4 m out with rare 1e-13 m creeps: the textbook weighted covariance
    # sum w (t - tbar)(x - xbar) comes out slightly negative at 25 of these 400 frames (the
    # rounding of xbar); summed as terms of one sign it cannot
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.005, 0.015, 400))
    raw = 7.4 + np.cumsum(rng.random(400) < 0.05) * 1e-13
    curve = front_on_plane(t, raw, transition_x=7.1, bandwidth=0.04)
    assert np.all(curve.velocity >= 0.0)


def test_monotone_fit_and_slope_match_their_slow_twins():
    rng = np.random.default_rng(8)
    t = np.cumsum(rng.uniform(0.005, 0.015, 120))                  # uneven frames
    raw = 0.1 + 1.5 * (t - t[0]) + rng.normal(0.0, 0.01, len(t))
    curve = front_on_plane(t, raw, transition_x=0.1, bandwidth=0.04)
    on = t >= t[np.flatnonzero(raw >= 0.1)[0]]
    np.testing.assert_allclose(curve.x, np.maximum(naive.isotonic_regression(raw[on] - 0.1), 0),
                               atol=1e-12)
    np.testing.assert_allclose(curve.velocity, naive.local_slope(curve.time, curve.x, 0.04),
                               rtol=1e-9, atol=1e-9)


def test_curve_runs_from_the_arrival_to_the_stop():
    raw = np.array([-0.3, -0.1, 0.0, 0.05, -0.02, 0.2, 0.3, 0.35, 0.4, 0.4])
    t = np.arange(10) * 0.01
    curve = front_on_plane(t, raw, stop_time=0.075, bandwidth=0.02)
    # the first frame at or beyond X = 0 is the third (exactly at it); the stop falls between
    # the 8th and 9th frames; the dip behind the line after the arrival stays in the curve
    np.testing.assert_allclose(curve.time, t[2:8])
    assert curve.attrs["arrival_time"] == t[2] and curve.attrs["stop_time"] == t[7]
    np.testing.assert_allclose(curve.x_raw, raw[2:8])
    # 0.05 then -0.02 is the one violation: pooled into their mean, below which 0 stays
    np.testing.assert_allclose(curve.x[:3], [0.0, 0.015, 0.015])
    assert len(front_on_plane(t, raw, stop_time=np.nan, bandwidth=0.02).time) == 8


def test_frames_without_a_front_are_left_out_and_short_curves_have_no_velocity():
    t = np.arange(6) * 0.01
    raw = np.array([-0.1, 0.0, np.nan, 0.04, 0.06, 0.08])
    curve = front_on_plane(t, raw, bandwidth=0.015)
    np.testing.assert_allclose(curve.time, t[[1, 3, 4, 5]])
    # the window of 0.01 s holds no other frame once the 0.02 s frame is gone: no slope there
    assert np.isnan(curve.velocity[0]) and np.all(curve.velocity[1:] >= 0)
    never = front_on_plane(t, raw - 1.0)
    assert len(never.time) == 0 and np.isnan(never.attrs["arrival_time"])
    last = front_on_plane(t, np.where(t < 0.05, -1.0, 0.1))
    assert len(last.time) == 1 and np.isnan(last.velocity[0])


@pytest.mark.parametrize("kwargs, name", [
    ({"time": [0.0, 0.02, 0.01]}, "time"),
    ({"x_front": np.zeros(4)}, "x_front"),
    ({"x_front": [0.0, np.inf, 0.1]}, "x_front"),
    ({"transition_x": np.nan}, "transition_x"),
    ({"transition_x": "plane"}, "transition_x"),
    ({"stop_time": -1.0}, "stop_time"),
    ({"stop_time": "end"}, "stop_time"),
    ({"bandwidth": 0.0}, "bandwidth"),
    ({"bandwidth": 0.01}, "bandwidth"),              # no more than the frame interval
])
def test_bad_plane_arguments_are_refused(kwargs, name):
    args = {"time": [0.0, 0.01, 0.02], "x_front": [0.0, 0.02, 0.04], **kwargs}
    with pytest.raises(ValueError, match=f"^{name} "):
        front_on_plane(**args)


def test_decelerating_fit_matches_a_general_constrained_solver():
    # a three-stage front (decelerations 5, 1 and 5 m/s^2 from 2.2 m/s) with jitter and dips:
    # the fit never moves back and never speeds up, and its squared error is the constrained
    # minimum (SLSQP over the fitted values, tests/flowpost/naive.py)
    rng = np.random.default_rng(7)
    t = np.arange(0.0, 0.6, 0.01)
    v = np.maximum(2.2 - 5.0 * np.minimum(t, 0.1) - 1.0 * np.clip(t - 0.1, 0, 0.3)
                   - 5.0 * np.clip(t - 0.4, 0, None), 0.0)
    truth = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * 0.01)])
    raw = truth + rng.uniform(-0.01, 0.01, len(t)) - 0.02 * (rng.random(len(t)) < 0.15)
    fit, vel = decelerating_fit(t, raw)
    chords = np.diff(fit) / np.diff(t)
    assert np.all(np.diff(chords) <= 1e-9) and chords[-1] >= -1e-12
    assert np.all(np.diff(vel) <= 1e-9) and np.all(vel >= -1e-12)
    twin = naive.decelerating_fit(t, raw)
    assert np.sum((fit - raw) ** 2) <= np.sum((twin - raw) ** 2) * (1 + 1e-6) + 1e-12
    np.testing.assert_allclose(fit, twin, atol=2e-4)
    # the truth is itself concave and non-decreasing, so the fit is no further from it than the
    # data's error allows: within the largest jitter (3 cm) everywhere
    assert np.abs(fit - truth).max() < 0.03
    # already concave data is returned as it is; one frame has no velocity
    exact = 2.0 * t - 1.5 * t ** 2
    np.testing.assert_allclose(decelerating_fit(t, exact)[0], exact, atol=1e-10)
    f1, v1 = decelerating_fit([0.0], [0.3])
    assert f1.tolist() == [0.3] and np.isnan(v1).all()


def test_fig_5b_draws_a_non_decreasing_non_negative_curve():
    from flowpost import plots

    rng = np.random.default_rng(2)
    t = np.arange(0.0, 1.2, 0.01)
    truth = 0.5 + np.minimum(2.0 * (t - 0.4) - 1.25 * (t - 0.4) ** 2, 0.8)
    raw = truth + rng.uniform(-0.015, 0.015, len(t)) - 0.02 * (rng.random(len(t)) < 0.2)
    results = xr.Dataset({"x_max_raw": ("time", raw)}, coords={"time": t},
                         attrs={"transition_x": 0.5})
    assert np.any(np.diff(raw[t > 0.4]) < 0)
    main, local = plots.fig_5(results).axes[2].lines[:2]
    for line in (main, local):
        x, v = line.get_xdata(), line.get_ydata()
        assert len(x) == np.sum(t >= t[np.flatnonzero(raw >= 0.5)[0]])
        assert np.all(np.diff(x) >= 0) and x[0] >= 0 and np.all(v >= 0)
    # the main curve, the decelerating fit, never speeds up
    assert np.all(np.diff(main.get_ydata()) <= 1e-9)
    far = xr.Dataset({"x_max_raw": ("time", raw - 2.0)}, coords={"time": t},
                     attrs={"transition_x": 0.5})
    texts = " ".join(a.get_text() for ax in plots.fig_5(far).axes for a in ax.texts)
    assert "never reached the horizontal plane" in texts
