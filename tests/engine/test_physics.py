"""Physics of the engine against analytic expectations (derived in each test)."""

import math

import numpy as np
import pytest

from flowpost.core import quaternion as quat
from flowpost.engine import drop_test
from flowpost.engine.dem.shapes import brick
from flowpost.engine.dem.system import ContactParameters, System
from flowpost.engine.dem.walls import Plane

G = 9.81
B = brick()
HALF_HEIGHT = B.half_extents[1] + B.sweep_radius  # 4 mm: centre above the lowest point, flat


@pytest.mark.parametrize("en2", [0.2, 0.53, 0.9])
def test_flat_drop_rebounds_to_en2_times_height(en2):
    # Loading stores (1/2) kn h_max^2 per contact; unloading along f = en2 kn h returns en2 of
    # it, so the rebound reaches en2 (H + h_max) - h_max ~ en2 H (h_max ~ 0.1 mm << H = 5 cm).
    H = 0.05
    ds = drop_test(height=H, contact={"kn": 1e5, "en2": en2, "kt": 4.2e4, "mu": 0.46},
                   duration=0.25, output_interval=2e-4)
    gap = ds.position[:, 1].values - HALF_HEIGHT
    first_impact = int(np.argmax(gap < 0))
    # The apex of the first rebound: the maximum before the second impact.
    after = gap[first_impact:]
    second = first_impact + int(np.argmax((after[1:] < 0) & (after[:-1] >= 0))) + 1
    apex = gap[first_impact:second].max() if second > first_impact + 1 else after.max()
    assert apex == pytest.approx(en2 * H, rel=0.02)
    # No tangential motion or rotation appears in a flat drop.
    assert np.abs(ds.position[:, [0, 2]].values).max() < 1e-9
    assert np.abs(ds.angular_velocity.values).max() < 1e-6


def _incline_run(theta_deg, mu, duration=0.2):
    theta = math.radians(theta_deg)
    n = np.array([math.sin(theta), math.cos(theta), 0.0])
    down = np.array([math.cos(theta), -math.sin(theta), 0.0])
    q = quat.from_axis_angle([0, 0, 1], -theta)  # flat on the incline, length downslope
    x0 = n * (HALF_HEIGHT - 2e-6)
    cp = ContactParameters(kn=1e5, en2=0.53, kt=4.2e4, mu=mu)
    s = System([B], [0], [x0], [q], [[0, 0, 0]], [[0, 0, 0]], [Plane([0, 0, 0], n)], cp, cp,
               5e-6)
    t, xs = [], []
    for _ in range(int(duration / 1e-3)):
        s.advance(200)
        t.append(s.time)
        xs.append(float(np.dot(s.pos[0], down)))
    return np.array(t), np.array(xs), s


@pytest.mark.parametrize("theta_deg", [30.0, 40.0])
def test_incline_slides_with_coulomb_acceleration(theta_deg):
    mu = 0.46
    assert math.tan(math.radians(theta_deg)) > mu
    t, xs, _ = _incline_run(theta_deg, mu)
    # Sliding block: m a = m g sin(theta) - mu m g cos(theta). Fit x(t) = x0 + v0 t + a t^2 / 2
    # after the initial settling into contact (first 20 ms).
    keep = t > 0.02
    a = 2 * np.polyfit(t[keep], xs[keep], 2)[0]
    th = math.radians(theta_deg)
    assert a == pytest.approx(G * (math.sin(th) - mu * math.cos(th)), rel=0.02)


def test_incline_sticks_below_friction_angle():
    mu = 0.46
    theta_deg = 20.0
    assert math.tan(math.radians(theta_deg)) < mu
    t, xs, s = _incline_run(theta_deg, mu, duration=0.1)
    # The brick starts just touching and settles into the plane in a few damped bounces (during
    # which it may slip by some microns, as fn drops on each unloading). Once settled, the
    # tangential springs carry m g sin(theta) < mu m g cos(theta): it must stay at rest, its
    # position fixed to well below the elastic creep scale m g sin(theta) / (4 kt) ~ 1.3e-7 m.
    settled = t >= 0.03
    assert np.ptp(xs[settled]) < 1e-7
    assert np.linalg.norm(s.vel[0]) < 1e-6


def _closed_box(n_bricks, seed):
    rng = np.random.default_rng(seed)
    L = 0.2
    walls = [Plane([0, 0, 0], [0, 1, 0]), Plane([0, L, 0], [0, -1, 0]),
             Plane([-L / 2, 0, 0], [1, 0, 0]), Plane([L / 2, 0, 0], [-1, 0, 0]),
             Plane([0, 0, -L / 2], [0, 0, 1]), Plane([0, 0, L / 2], [0, 0, -1])]
    # A 4 x 4 x 4 lattice of 4.5 cm cells (more than a brick's 3.4 cm bounding diameter).
    g = -0.0675 + 0.045 * np.arange(4)
    cells = np.array([[x, y + 0.0675 + 0.03, z] for y in g for x in g for z in g])
    pos = cells[:n_bricks]
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1) + np.eye(n_bricks)
    assert d.min() > 2 * B.bounding_radius
    q = quat.normalise(rng.normal(size=(n_bricks, 4)))
    v = rng.normal(scale=0.5, size=(n_bricks, 3))
    w = rng.normal(scale=20.0, size=(n_bricks, 3))
    return pos, q, v, w, walls


def test_energy_is_conserved_without_dissipation():
    # en2 = 1 and mu = 0: the contact law is elastic and frictionless, so the total energy
    # (potential + kinetic + elastic) of 50 bricks bouncing in a closed box must stay constant;
    # velocity Verlet keeps it within its O(dt^2) error.
    pos, q, v, w, walls = _closed_box(50, seed=4)
    cp = ContactParameters(kn=1e5, en2=1.0, kt=4e4, mu=0.0)
    s = System([B], np.zeros(50, dtype=np.int64), pos, q, v, w, walls, cp, cp, 5e-6)
    e0 = s.total_energy()
    energies = []
    for _ in range(20):
        res = s.advance(10_000)
        assert not res.unstable
        e = s.energy()
        energies.append(e["potential"] + sum(e[k] for k in e if k.startswith("kinetic"))
                        + e["elastic"])
    assert s.time == pytest.approx(1.0)
    collisions = s.energy()
    assert collisions["elastic"] >= 0
    np.testing.assert_allclose(energies, e0, rtol=5e-3)


def test_isolated_pair_conserves_momentum():
    # Two bricks collide in free space (no gravity, no walls): linear and angular momentum of the
    # pair are conserved whatever the contact law does (forces are equal and opposite, torques
    # about a common point cancel).
    rng = np.random.default_rng(7)
    cp = ContactParameters(kn=1e5, en2=0.13, kt=2.7e4, mu=0.86)
    pos = np.array([[-0.02, 0.003, 0.001], [0.02, -0.002, 0.0]])
    q = quat.normalise(rng.normal(size=(2, 4)))
    v = np.array([[1.0, 0.1, 0.0], [-1.5, 0.0, 0.2]])
    w = rng.normal(scale=10.0, size=(2, 3))
    s = System([B], [0, 0], pos, q, v, w, [], cp, cp, 5e-6, gravity=(0.0, 0.0, 0.0))

    def momenta():
        p = (s.mass[:, None] * s.vel).sum(axis=0)
        ang = (np.cross(s.pos, s.mass[:, None] * s.vel) + s.angmom).sum(axis=0)
        return p, ang

    p0, l0 = momenta()
    touched = False
    for _ in range(60):
        s.advance(100)
        touched |= s.n_contacts()[0] > 0
    assert touched, "the bricks never collided; the test set-up is wrong"
    p1, l1 = momenta()
    np.testing.assert_allclose(p1, p0, atol=1e-12 * np.abs(p0).max() + 1e-15)
    np.testing.assert_allclose(l1, l0, atol=1e-10 * np.abs(l0).max())
    # And the collision dissipated energy (en2 < 1): the dissipated terms are positive.
    e = s.energy()
    assert e["dissipated_bb_normal"] > 0
