"""The flow on the slope (flowpost.slope_flow): the mean angular speeds and the vertical
velocity gradient, against statsmodels' OLS with segment dummies and analytic profiles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flowpost.slope_flow import MIN_FLOWING, slope_axes, slope_flow
from tests.flowpost import naive


def _layer(n, theta, rng, along=(0.8, 1.6), thick=0.1):
    """Particles on the slope, ``along`` m upslope of the break (x_t = 0), heights in a layer."""
    s, nrm = slope_axes(theta)
    a = rng.uniform(*along, n)
    h = rng.uniform(0.0, thick, n)
    z = rng.uniform(-0.2, 0.2, n)
    p = -a[:, None] * s + h[:, None] * nrm + z[:, None] * [0.0, 0.0, 1.0]
    return p, a, h, s


@pytest.mark.parametrize("theta", [30.0, 45.0, 65.0])
def test_a_linear_profile_gives_its_shear_rate_on_any_slope(theta):
    rng = np.random.default_rng(1)
    p, a, h, s = _layer(400, theta, rng)
    # a base speed that differs from segment to segment (the head faster than the tail)
    # must not leak into it: the fit compares particles of one segment only
    v = (0.5 + 1.5 * np.floor(a / 0.1) + 4.0 * h)[:, None] * s
    r = slope_flow(p, v, None, theta)
    assert r.velocity_gradient == pytest.approx(4.0, rel=1e-9)
    assert r.n_flowing == 400 and math.isnan(r.angular_speed_mean)
    # pooled over the zone, the same profile reads otherwise: the segments are what makes it
    one = slope_flow(p, v, None, theta, segment=10.0).velocity_gradient
    assert abs(one - 4.0) > 0.05


def test_the_gradient_is_statsmodels_ols_with_segment_dummies():
    rng = np.random.default_rng(2)
    p, a, h, s = _layer(300, 45.0, rng)
    v = (1.0 + 2.0 * a + 3.0 * h + rng.normal(0, 0.3, 300))[:, None] * s
    v += rng.normal(0, 0.1, (300, 3))
    got = slope_flow(p, v, None, 45.0).velocity_gradient
    assert got == pytest.approx(naive.velocity_gradient(p, v, 45.0), rel=1e-9)


def test_only_the_flowing_particles_of_the_slope_zone_count():
    rng = np.random.default_rng(3)
    p, a, h, s = _layer(200, 45.0, rng)
    v = (1.0 + 5.0 * h)[:, None] * s
    # at rest (speed 0): out; near the break (x > -0.2 m) and on the plane: out
    still = p.copy()
    near = np.column_stack([rng.uniform(-0.19, 0.5, 100), rng.uniform(0, 0.1, 100),
                            np.zeros(100)])
    pos = np.vstack([p, still, near])
    vel = np.vstack([v, np.zeros_like(v), np.tile([3.0, 0.0, 0.0], (100, 1))])
    w = np.vstack([np.full((200, 3), 1.0), np.zeros((200, 3)), np.full((100, 3), 10.0)])
    r = slope_flow(pos, vel, w, 45.0)
    assert r.n_flowing == 200
    assert r.velocity_gradient == pytest.approx(5.0, rel=1e-9)
    # |(1, 1, 1)| on the 200 flowing, 0 on the 200 at rest; the 100 near the break are out
    assert r.angular_speed_slope == pytest.approx(math.sqrt(3) / 2)
    assert r.angular_speed_mean == pytest.approx((200 * math.sqrt(3) + 100 * 10 * math.sqrt(3))
                                                 / 500)


def test_too_few_or_a_single_layer_is_nan_not_zero():
    rng = np.random.default_rng(4)
    p, a, h, s = _layer(MIN_FLOWING - 1, 45.0, rng)
    assert math.isnan(slope_flow(p, s[None, :] * np.ones((len(p), 1)), None,
                                 45.0).velocity_gradient)
    p, a, h, s = _layer(100, 45.0, rng, thick=0.0)
    r = slope_flow(p, np.tile(s, (100, 1)), None, 45.0)
    assert r.n_flowing == 100 and math.isnan(r.velocity_gradient)
    r = slope_flow(p, np.tile(s, (100, 1)), None, math.nan)
    assert math.isnan(r.velocity_gradient) and math.isnan(r.angular_speed_slope)


def test_the_analysis_carries_the_series_with_units():
    import os
    import tempfile

    from flowpost.analysis.pipeline import analyse
    from flowpost.data import make_run_file

    path = make_run_file(os.path.join(tempfile.mkdtemp(), "r.h5"), n_frames=3, n_particles=120)
    ds = analyse(path, workers=1, field_times=[])
    for name, unit in (("angular_speed_mean", "rad/s"), ("angular_speed_slope", "rad/s"),
                       ("velocity_gradient", "1/s"), ("n_flowing_slope", "1")):
        assert ds[name].dims == ("time",) and ds[name].attrs["units"] == unit
    assert np.all(ds.angular_speed_mean.values >= 0)


_BLAS = r"""
import numpy as np
from flowpost.slope_flow import slope_flow
rng = np.random.default_rng(3)
n = 400_000   # long enough that BLAS would split a dot product over its threads
p = np.column_stack([rng.uniform(-2, -0.2, n), rng.uniform(0, 0.3, n), rng.uniform(-0.2, 0.2, n)])
p[:, 1] += -p[:, 0]                                   # above the 45 degree slope
v = rng.normal(0, 1, (n, 3)) + [1.0, -1.0, 0.0]
print(repr(slope_flow(p, v, None, 45.0).velocity_gradient))
"""


def test_the_gradient_is_the_same_to_the_last_bit_on_any_blas_thread_count():
    # a Dask worker runs BLAS on one thread, a plain process on every CPU: a frame's numbers
    # must not depend on which process took it (bench/cluster.py compares every bit)
    import os
    import subprocess
    import sys

    got = []
    for t in ("1", "2"):
        env = dict(os.environ, OMP_NUM_THREADS=t, OPENBLAS_NUM_THREADS=t, MKL_NUM_THREADS=t)
        out = subprocess.run([sys.executable, "-c", _BLAS], env=env, capture_output=True,
                             text=True, timeout=600)
        assert out.returncode == 0, out.stderr
        got.append(out.stdout.strip())
    assert got[0] == got[1]
