"""The paper's experiments as scenario files (examples/), and the preparation stage.

Geometry expected values are derived from the paper (Sect. 3.1: a 0.4 x 0.2 x 0.6 m box, "a
height of 1 m"; Sect. 5: the same launch height for the three slope angles) and from the
placements documented in flowpost/engine/setup/release_box.py: lying (the floor parallel to the slope, 5 mm
from it, its centre 1 m above the horizontal plane), upright on the slope, and above it (floor
centre at height 1.6 m, so x = -(1.6 - 1) / tan(theta)).
"""

from __future__ import annotations

import math
import pathlib
import tomllib

import numpy as np
import pytest

from flowpost import engine
from flowpost.core import quaternion as quat
from flowpost.engine.dem.shapes import brick
from flowpost.engine.dem.system import TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE
from flowpost.engine.run.simulate import simulate
from flowpost.engine.setup import preparation as prep

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"

FILES = {
    # file: (bricks, slope angle, brick-substrate mu, full size, placement)
    "reference.toml": (6300, 45.0, 0.46, True, "lying"),
    "slope-37.5.toml": (6300, 37.5, 0.46, True, "lying"),
    "slope-65.toml": (6300, 65.0, 0.46, True, "lying"),
    "case-A.toml": (6300, 45.0, 0.60, True, "lying"),
    "case-B.toml": (6300, 45.0, 0.46, True, "lying"),
    "reference-small.toml": (600, 45.0, 0.46, False, "lying"),
    "reference-small-37.5.toml": (600, 37.5, 0.46, False, "lying"),
    "reference-small-65.toml": (600, 65.0, 0.46, False, "lying"),
    "reference-upright.toml": (6300, 45.0, 0.46, True, "upright"),
    "slope-37.5-upright.toml": (6300, 37.5, 0.46, True, "upright"),
    "slope-65-upright.toml": (6300, 65.0, 0.46, True, "upright"),
    "case-A-upright.toml": (6300, 45.0, 0.60, True, "upright"),
    "case-B-upright.toml": (6300, 45.0, 0.46, True, "upright"),
    "reference-small-upright.toml": (600, 45.0, 0.46, False, "upright"),
    "reference-small-37.5-upright.toml": (600, 37.5, 0.46, False, "upright"),
    "reference-small-65-upright.toml": (600, 65.0, 0.46, False, "upright"),
    "reference-above-slope.toml": (6300, 45.0, 0.46, True, "above-slope"),
    "reference-small-above-slope.toml": (600, 45.0, 0.46, False, "above-slope"),
}
#: the full-size box's sides at 6,300 bricks, m, along the flow, across it and up: lying, the
#: 0.2 m side is the height; upright (and above the slope), the 0.6 m side
SIDES = {"lying": (0.4, 0.6, 0.2), "upright": (0.4, 0.2, 0.6), "above-slope": (0.4, 0.2, 0.6)}


def test_every_scenario_file_is_listed():
    """A scenario file in examples/ that this module does not check would escape it."""
    # the sweep files are checked by tests/engine/test_sweep.py and test_sensitivity_full.py
    found = {p.name for p in EXAMPLES.glob("*.toml")} - {"sensitivity.toml", "seeds-small.toml",
                                                         "sensitivity-full.toml"}
    assert found == set(FILES)


@pytest.fixture(scope="module")
def loaded():
    return {name: engine.load_scenario(EXAMPLES / name) for name in FILES}


def _wall(sc, name):
    return next(w for w in sc.walls if w.name == name)


def _crest(sc):
    """Height of the scene's undulating mesh above the mean slope plane (0 without one), m."""
    meshes = [w for w in sc.walls if isinstance(w, engine.walls.TriangleMesh)]
    if not meshes:
        return 0.0
    theta = math.radians(sc.scene.slope_angle_deg)
    v = meshes[0].vertices
    return float(np.max(v[:, 0] * math.sin(theta) + v[:, 1] * math.cos(theta)))


@pytest.mark.parametrize("name", list(FILES))
def test_example_loads_with_the_papers_set_up(loaded, name):
    count, angle, mu_bs, full, placement = FILES[name]
    sc = loaded[name]
    assert sc.bricks.count == count
    assert sc.scene.slope_angle_deg == angle
    assert sc.brick_substrate.mu == pytest.approx(mu_bs)
    # Table 1 everywhere else.
    bb, bs = TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE
    assert (sc.brick_brick.kn, sc.brick_brick.en2, sc.brick_brick.mu) == (bb.kn, bb.en2, bb.mu)
    assert sc.brick_brick.kt == pytest.approx(bb.kt)
    assert (sc.brick_substrate.kn, sc.brick_substrate.en2) == (bs.kn, bs.en2)
    assert sc.output.interval == pytest.approx(0.01)
    if full:
        assert sc.time.dt == pytest.approx(5e-6)
    # The slope is y = -x tan(theta) for x < 0; its outward unit normal (sin, cos, 0), and the
    # unit vector down the slope (cos, -sin, 0).
    theta = math.radians(angle)
    normal = np.array([math.sin(theta), math.cos(theta), 0.0])
    down = np.array([math.cos(theta), -math.sin(theta), 0.0])
    floor = _wall(sc, "box_floor")
    x0, y0 = floor.centre[0], floor.centre[1]
    tan = math.tan(theta)
    walls = ("box_floor", "box_back", "box_front", "box_left", "box_right")
    if placement == "lying":
        # The floor parallel to the slope (its crests on case B) and 5 mm from it along the
        # normal, its centre 1 m above the horizontal plane, the whole box upslope of the
        # break; its downslope face is box_front; every wall removed at t = 0.
        np.testing.assert_allclose(floor.normal, normal, atol=1e-12)
        assert y0 == pytest.approx(1.0)
        assert floor.centre @ normal - _crest(sc) == pytest.approx(0.005, abs=1e-5)
        np.testing.assert_allclose(_wall(sc, "box_front").normal, -down, atol=1e-12)
        foot = -floor.centre @ down        # distance up the slope from the break
        assert foot - 0.2 * (1.0 if full else (600 / 6300) ** (1 / 3)) > 0.0
        for wall in walls:
            assert _wall(sc, wall).remove_at == 0.0
    elif placement == "upright":
        # Standing on the slope: the floor horizontal, its centre 1 m above the horizontal
        # plane, its upslope edge 5 cm above the slope; only the floor removed.
        np.testing.assert_allclose(floor.normal, [0.0, 1.0, 0.0], atol=1e-12)
        assert y0 == pytest.approx(1.0)
        assert y0 + (x0 - floor.half_u) * tan == pytest.approx(0.05, abs=1e-9)
        assert x0 + floor.half_u < 0.0
    else:
        # Above the slope: its centre 1 m vertically above the slope, 1.6 m above the plane.
        assert y0 == pytest.approx(1.6)
        assert y0 + x0 * tan == pytest.approx(1.0)
    if placement != "lying":
        assert floor.remove_at == 0.0
        for wall in walls[1:]:
            assert math.isinf(_wall(sc, wall).remove_at)
    # The box's walls touch the bricks with their own class (docs/scenarios.md: Table 1's
    # brick-substrate stiffness and restitution, a smooth wall's mu = 0.2).
    for wall in walls:
        assert _wall(sc, wall).contact == "box"
    assert sc.wall_contacts["box"] == engine.ContactParameters(bs.kn, bs.en2, bs.kt, 0.2)
    # A settled random packing with its contact history, not a lattice.
    assert sc.state is not None and sc.state.n_bricks == count
    assert len(sc.state.pairs) > count  # several touching neighbours per brick
    # The stop rule of the paper's kind: kinetic energy a small fraction of its peak.
    assert sc.time.stop_fraction == pytest.approx(1e-3) and sc.time.stop_hold > 0
    # The box at full size, scaled by (600 / 6300)^(1/3) when small.
    s = 1.0 if full else (600 / 6300) ** (1 / 3)
    length, width, height = SIDES[placement]
    assert 2 * floor.half_u == pytest.approx(length * s)
    assert 2 * floor.half_v == pytest.approx(width * s)
    assert 2 * _wall(sc, "box_back").half_u == pytest.approx(height * s)
    # Every brick starts inside the box, above its floor, and above the slope.
    d = sc.bricks.position - floor.centre
    up = floor.normal
    along = np.asarray(floor.u)
    assert np.all(d @ up > 0.0) and np.all(d @ up < height * s)
    assert np.all(np.abs(d @ along) < floor.half_u)
    assert np.all(np.abs(sc.bricks.position[:, 2]) < floor.half_v)
    assert np.all(sc.bricks.position @ normal > 0.0)


@pytest.mark.parametrize("angle", [37.5, 45.0, 65.0])
def test_lying_placement_is_derived_from_the_slope(angle):
    """The lying box for any slope angle: turned by -theta about Z, its floor's centre at the
    launch height (1 m) and 5 mm from the slope y = -x tan(theta) along the normal, so (from
    x sin + y cos = 0.005) at x = (0.005 - cos) / sin."""
    theta = math.radians(angle)
    p = prep.box_placement("lying", (0.4, 0.6, 0.2), angle)
    assert p.rotate_deg == -angle
    expected = [(0.005 - math.cos(theta)) / math.sin(theta), 1.0, 0.0]
    np.testing.assert_allclose(p.origin, expected, atol=5e-6)   # written to 10 um
    # the box's frame turned: its floor normal is the slope's, its +X points down the slope
    R = p.rotation
    np.testing.assert_allclose(R @ [0, 1, 0], [math.sin(theta), math.cos(theta), 0], atol=1e-12)
    np.testing.assert_allclose(R @ [1, 0, 0], [math.cos(theta), -math.sin(theta), 0], atol=1e-12)
    # its foot up the slope: u = -x cos + y sin = 1 / sin(theta) - 0.005 / tan(theta)
    assert p.along_slope(angle) == pytest.approx(1 / math.sin(theta) - 0.005 / math.tan(theta),
                                                 abs=1e-5)
    # the reduced box too, and on a surface 17 mm above the mean plane (case B's crests)
    q = prep.box_placement("lying", prep.scaled_box(600, (0.4, 0.6, 0.2)), angle, standoff=0.017)
    assert q.origin @ [math.sin(theta), math.cos(theta), 0] == pytest.approx(0.022, abs=1e-5)
    with pytest.raises(ValueError, match="past the break"):
        prep.box_placement("lying", (0.4, 0.6, 0.2), angle, base_height=0.1)


@pytest.mark.parametrize("name", ["case-B.toml", "case-B-upright.toml"])
def test_case_b_slope_is_an_undulating_mesh_of_brick_size(loaded, name):
    sc = loaded[name]
    meshes = [w for w in sc.walls if isinstance(w, engine.walls.TriangleMesh)]
    assert len(meshes) == 1
    v = meshes[0].vertices
    # Signed distance to the mean 45 degree plane y = -x: 1 mm clearance plus
    # 8 mm (1 - cos), i.e. 1 to 17 mm, peak to trough 16 mm (about the brick's 15 mm width).
    off = (v[:, 1] + v[:, 0]) / math.sqrt(2)
    assert off.min() == pytest.approx(0.001, abs=1e-6)
    assert off.max() == pytest.approx(0.017, abs=1e-4)
    # Wavelength 62 mm along the slope: the crests (offset 17 mm) are 62 mm apart.
    u = (v[:, 1] - v[:, 0]) / math.sqrt(2)
    crests = np.unique(np.round(u[off > 0.0169], 6))
    assert np.diff(crests) == pytest.approx(0.062, abs=1e-6)
    # The mesh runs from the break to a wavelength past the box's upslope end, and across the
    # whole scene, so the mass meets the undulations wherever it goes.
    floor = _wall(sc, "box_floor")
    corners = [floor.centre + a * floor.half_u * np.asarray(floor.u) for a in (-1, 1)]
    top = max((c[1] - c[0]) / math.sqrt(2) for c in corners)
    assert u.min() == pytest.approx(0.0, abs=1e-9)
    assert u.max() >= top + 0.062 - 1e-9
    np.testing.assert_allclose([v[:, 2].min(), v[:, 2].max()], sc.scene.extent_z)
    # The smooth plane of the scene is below the mesh everywhere (never reached through it).
    assert sc.scene.slope_angle_deg == 45.0


@pytest.mark.parametrize("name", ["reference-small.toml", "reference-small-upright.toml"])
def test_small_packing_has_a_settled_bulk_density(loaded, name):
    sc = loaded[name]
    shape = sc.shapes[0]
    floor = _wall(sc, "box_floor")
    R = quat.to_matrix(sc.bricks.orientation)
    n = np.asarray(floor.normal)
    # each brick's furthest point from the floor along its normal: |R^T n| . half extents
    reach = np.abs(np.einsum("nij,i->nj", R, n)) @ shape.half_extents + shape.sweep_radius
    top = np.max((sc.bricks.position - floor.centre) @ n + reach)
    area = 4 * floor.half_u * floor.half_v
    fraction = sc.bricks.count * shape.volume / (area * top)
    # Paper Sect. 3.1: bulk density 1,000 kg/m^3 of 1,700 kg/m^3 bricks, 0.588; the shallow box
    # settles looser (its walls are a larger share of its surface: docs/scenarios.md); a fill
    # height measured to the highest brick point slightly underestimates it.
    assert 0.45 < fraction < 0.62
    # Below the walls' top.
    assert top < 2 * _wall(sc, "box_back").half_u


# ---------------------------------------------------------------------------------------------
# Preparation


def _aabb_overlap(pos, q, half):
    ext = np.abs(quat.to_matrix(q)) @ half
    d = np.abs(pos[:, None, :] - pos[None, :, :])
    s = ext[:, None, :] + ext[None, :, :]
    hit = np.all(d < s, axis=2)
    np.fill_diagonal(hit, False)
    return hit.any()


def test_drop_column_bricks_do_not_overlap_and_stay_in_the_box():
    shape = brick()
    box = (0.1, 0.05, 0.2)
    pos, q = prep.drop_column(shape, 80, box, seed=3)
    half = shape.half_extents + shape.sweep_radius
    assert not _aabb_overlap(pos, q, half)
    ext = np.abs(quat.to_matrix(q)) @ half
    assert np.all(pos[:, 1] - ext[:, 1] > 0)
    assert np.all(np.abs(pos[:, 0]) + ext[:, 0] <= box[0] / 2 + 1e-12)
    assert np.all(np.abs(pos[:, 2]) + ext[:, 2] <= box[1] / 2 + 1e-12)
    # Seeded: the same seed gives the same column, another seed another one.
    pos2, _ = prep.drop_column(shape, 80, box, seed=3)
    pos3, _ = prep.drop_column(shape, 80, box, seed=4)
    np.testing.assert_array_equal(pos, pos2)
    assert not np.allclose(pos, pos3)


def test_prepare_settles_once_and_reuses_the_cache(tmp_path):
    box = (0.08, 0.04, 0.1)
    a = prep.prepare(6, box, seed=1, cache_dir=tmp_path)
    files = list(tmp_path.glob("*.npz"))
    assert len(files) == 1
    # At rest on the floor: every brick's lowest point within a brick height of y = 0 or on
    # another brick, none below the floor, and the r.m.s. speed at the stop under 2 cm/s.
    shape = brick()
    R = quat.to_matrix(a.orientation)
    low = a.position[:, 1] - (np.abs(R[:, 1, :]) @ shape.half_extents + shape.sweep_radius)
    assert np.all(low > -1e-4)
    assert math.sqrt(2 * a.kinetic_energy / (6 * shape.mass)) < 0.05
    mtime = files[0].stat().st_mtime_ns
    b = prep.prepare(6, box, seed=1, cache_dir=tmp_path)
    np.testing.assert_array_equal(a.position, b.position)
    assert files[0].stat().st_mtime_ns == mtime
    c = prep.prepare(6, box, seed=2, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("*.npz"))) == 2
    assert not np.allclose(a.position, c.position)


@pytest.mark.parametrize("angle", [37.5, 45.0, 65.0])
def test_release_places_the_box_at_the_same_launch_height(angle):
    p = prep.Packing(np.array([[0.01, 0.005, -0.002]]), np.array([[1.0, 0.0, 0.0, 0.0]]),
                     (0.1, 0.05, 0.2), 0, 0.0, 0.0)
    tan = math.tan(math.radians(angle))
    # Above the slope: the floor centre 1 m vertically above the slope and 1.6 m above the
    # horizontal plane, whose slope point is at y = 0.6 = -x tan(theta).
    sc = engine.load_scenario(prep.release_scenario(p, angle, placement="above-slope"))
    x0 = -(1.6 - 1.0) / tan
    np.testing.assert_allclose(sc.bricks.position[0], [x0 + 0.01, 1.605, -0.002], atol=1e-9)
    floor = _wall(sc, "box_floor")
    np.testing.assert_allclose(floor.centre, [x0, 1.6, 0.0], atol=1e-12)
    # Side walls face into the box.
    for name, inward in (("box_back", [1, 0, 0]), ("box_front", [-1, 0, 0]),
                         ("box_left", [0, 0, 1]), ("box_right", [0, 0, -1])):
        np.testing.assert_allclose(_wall(sc, name).normal, inward)
    # Standing on the slope: the floor centre 1 m above the horizontal plane, the floor's
    # upslope edge (0.05 m upslope of the centre) 5 cm above the slope there.
    floor = _wall(engine.load_scenario(prep.release_scenario(p, angle, placement="upright")),
                  "box_floor")
    x_up = floor.centre[0] - 0.05
    assert floor.centre[1] == pytest.approx(1.0)
    assert floor.centre[1] - (-x_up * tan) == pytest.approx(0.05, abs=1e-12)
    assert floor.centre[0] + 0.05 < 0.0  # the whole floor is upslope of the break
    # Lying (the default): the brick turned with the box by -theta about Z, and moved with it.
    theta = math.radians(angle)
    sc = engine.load_scenario(prep.release_scenario(p, angle))
    floor = _wall(sc, "box_floor")
    c, s_ = math.cos(theta), math.sin(theta)
    turn = np.array([[c, s_, 0.0], [-s_, c, 0.0], [0.0, 0.0, 1.0]])   # R_z(-theta)
    np.testing.assert_allclose(sc.bricks.position[0], turn @ [0.01, 0.005, -0.002]
                               + floor.centre, atol=1e-8)
    np.testing.assert_allclose(quat.to_matrix(sc.bricks.orientation[0]), turn, atol=1e-8)
    assert [w.name for w in sc.walls if w.remove_at == 0.0] == list(prep.BOX_WALLS)
    gate = engine.load_scenario(prep.release_scenario(p, angle, release="gate"))
    assert [w.name for w in gate.walls if w.remove_at == 0.0] == ["box_floor", "box_front"]


def test_release_refuses_a_box_cutting_the_slope():
    p = prep.Packing(np.zeros((1, 3)) + [0, 0.01, 0], np.array([[1.0, 0, 0, 0]]),
                     (0.4, 0.2, 0.6), 0, 0.0, 0.0)
    with pytest.raises(ValueError, match="cuts"):
        prep.release_scenario(p, 80.0, drop_height=0.05, base_height=0.1,
                              placement="above-slope")
    with pytest.raises(ValueError, match="must exceed"):
        prep.release_scenario(p, 45.0, drop_height=1.0, base_height=0.5,
                              placement="above-slope")
    with pytest.raises(ValueError, match="past the break"):
        prep.release_scenario(p, 45.0, base_height=0.1, clearance=0.02, placement="upright")
    with pytest.raises(ValueError, match="placement"):
        prep.release_scenario(p, 45.0, placement="tilted")
    with pytest.raises(ValueError, match="release"):
        prep.release_scenario(p, 45.0, release="lid")
    with pytest.raises(ValueError, match="holds the mass"):
        prep.release_scenario(p, 45.0, release="floor")      # lying, the front face stays
    with pytest.raises(ValueError, match="axis-aligned"):
        prep.lattice_release_scenario(60, (0.1, 0.05, 0.3))


def test_scaled_box_keeps_the_fill():
    # Volume per brick is the same: box volume / count.
    full = np.prod(prep.scaled_box(6300)) / 6300
    small = np.prod(prep.scaled_box(600)) / 600
    assert small == pytest.approx(full)
    assert prep.scaled_box(6300) == pytest.approx((0.4, 0.2, 0.6))


# ---------------------------------------------------------------------------------------------
# The larger time step of reference-small (docs/scenarios.md): a brick's rebound and a small
# deposit barely change from dt = 5e-6 s (the paper's) to the chosen one.


#: reference-small's time step.
SMALL_DT = 2e-5


def _rebound_height(dt):
    ds = engine.drop_test(height=0.1, duration=0.3, dt=dt, output_interval=2e-4)
    y = ds.position.values[:, 1]
    vy = ds.velocity.values[:, 1]
    after = np.argmax(vy > 0)  # first sample moving up: after the first impact
    low = y[0] - 0.1  # centre height when the brick touches the plane
    return float(y[after:].max() - low)


def test_drop_test_rebound_barely_changes_with_the_larger_time_step():
    small = _rebound_height(5e-6)
    # Paper Sect. 2 [15]: for a flat vertical fall the rebound height is e_n^2 times the drop
    # height (0.53 x 0.1 m); the spheropolyhedron's four corner contacts make it approximate.
    assert small == pytest.approx(0.53 * 0.1, rel=0.1)
    assert _rebound_height(SMALL_DT) == pytest.approx(small, rel=0.02)



def _collapse(dt, seed):
    box = (0.08, 0.04, 0.1)
    p = prep.Packing(*prep.drop_column(brick(), 30, box, seed=seed), box, seed, 0.0, 0.0)
    data = prep.release_scenario(p, 45.0, drop_height=0.05, base_height=0.25, dt=dt,
                                 placement="above-slope",
                                 t_max=1.0, output_interval=0.01, extent_x=(-0.5, 0.5))
    return engine.load_scenario(data)


@pytest.mark.slow  # six 30-brick collapses at two time steps: 1 to 3 minutes
def test_small_deposit_barely_changes_with_the_larger_time_step(tmp_path):
    import flowpost

    names = ("dissipated_bs_normal", "dissipated_bs_tangential", "dissipated_bb_normal",
             "dissipated_bb_tangential")
    dx, shares = [], []
    for seed in range(5, 11):
        row = []
        for dt in (5e-6, SMALL_DT):
            path = simulate(_collapse(dt, seed), tmp_path / f"s{seed}-{dt:g}.h5",
                            progress=False)
            with flowpost.open_run(path) as run:
                x = run.frame(run.n_frames - 1).position[:, 0]
                d = np.array([float(run.energy[k].values[-1]) for k in names])
            row.append((x.mean(), d / d.sum()))
        dx.append(row[1][0] - row[0][0])
        shares.append(row[1][1] - row[0][1])
    dx = np.array(dx)
    # Single bricks follow chaotic paths, so compare the mass as a whole over six seeds. The
    # centre of mass travels about 0.31 m (from x = -0.2 m); the larger step shortens that
    # travel systematically (measured: by 1.7 cm on average, 5 %, on every seed), which is
    # the bias docs/scenarios.md reports. Bound: 2.5 cm (8 % of the travel) on the mean, and
    # the dissipation shares within 5 points on average.
    assert abs(dx.mean()) < 0.025
    np.testing.assert_allclose(np.mean(shares, axis=0), 0.0, atol=0.05)


@pytest.mark.slow  # six 6,300-brick and three 600-brick systems built and stepped 40 times
# (the other upright files and the above-slope ones are the same states moved:
# test_the_two_placements_differ_...)
@pytest.mark.parametrize("name", [n for n in FILES if FILES[n][4] == "lying"]
                         + ["reference-upright.toml"])
def test_every_scenario_runs_for_a_short_duration(tmp_path, name):
    import flowpost

    count = FILES[name][0]
    sc = engine.load_scenario(EXAMPLES / name,
                              overrides=["output.interval=1e-4", "time.t_max=2e-4"])
    path = simulate(sc, tmp_path / "run.h5", progress=False)
    with flowpost.open_run(path) as run:
        assert run.n_frames == 3 and run.n_particles == count
        f = run.frame(2)
    g_t = 9.81 * 2e-4
    # A settled packing: its contacts and the side walls' friction act too, but with the
    # floor gone the mass as a whole falls, at most as fast as in free fall (lying, the floor is
    # 5 mm from the slope, which the bricks reach in 32 ms: after the 0.2 ms run).
    assert -1.001 * g_t < f.velocity[:, 1].mean() < -0.5 * g_t


PAIRS = {
    # file upright on the slope: (the same release 1 m above the slope, bricks)
    "reference-upright.toml": ("reference-above-slope.toml", 6300),
    "reference-small-upright.toml": ("reference-small-above-slope.toml", 600),
}


@pytest.mark.parametrize("name", list(PAIRS))
def test_the_two_placements_differ_in_the_box_s_place_only(name):
    """The upright box stands on the slope (docs/scenarios.md); the files of the earliest
    reading, 1 m above the slope, release the same state and box, moved as one rigid body;
    nothing but the placement differs."""
    other, count = PAIRS[name]
    sc = engine.load_scenario(EXAMPLES / name)
    base = engine.load_scenario(EXAMPLES / other)
    assert sc.bricks.count == base.bricks.count == count
    floor = _wall(sc, "box_floor")
    assert floor.remove_at == 0.0
    shift = floor.centre - _wall(base, "box_floor").centre
    assert shift[1] == pytest.approx(-0.6) and shift[0] < 0.0  # lower, and further upslope
    for wall in ("box_floor", "box_back", "box_front", "box_left", "box_right"):
        w, b = _wall(sc, wall), _wall(base, wall)
        np.testing.assert_allclose(w.centre, b.centre + shift, atol=1e-12)
        assert (w.remove_at, w.contact) == (b.remove_at, b.contact)
    np.testing.assert_allclose(sc.bricks.position, base.bricks.position + shift, atol=1e-12)
    assert (sc.brick_brick, sc.brick_substrate, sc.time.dt) == (
        base.brick_brick, base.brick_substrate, base.time.dt)


def test_prepare_scenario_takes_the_box_s_sides(tmp_path):
    """``box`` (flowpost prepare --box): the paper's sides in another order give that box, scaled
    to the count."""

    def walls_and_fill(box):
        out = prep.prepare_scenario(tmp_path / "s.toml", count=600, lattice=True, box=box,
                                    placement="upright")
        engine.load_scenario(out)  # a valid scenario
        fill = tomllib.loads(out.read_text())["bricks"]["fill"]
        return np.subtract(fill["box_max"], fill["box_min"])

    s = (600 / 6300) ** (1 / 3)
    upright = walls_and_fill((0.4, 0.2, 0.6))
    shallow = walls_and_fill((0.4, 0.6, 0.2))
    # spans of the fill along X, Y (up), Z: the box's length, height and width, less 0.1 mm
    # clear of each wall on every side
    np.testing.assert_allclose(upright, np.array([0.4, 0.6, 0.2]) * s - 2e-4, atol=1e-9)
    np.testing.assert_allclose(shallow, np.array([0.4, 0.2, 0.6]) * s - 2e-4, atol=1e-9)
    with pytest.raises(ValueError, match="box is"):
        prep.prepare_scenario(tmp_path / "t.toml", count=600, lattice=True, box=(0.4, -1, 0.2),
                              placement="upright")
