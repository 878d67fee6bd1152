"""Packing states (flowpost.engine.dem.saved_state), wall contact classes and the stop rule."""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest

from flowpost import engine
from flowpost.engine.dem.saved_state import (
    StateError,
    read_state,
    rotation_about,
    save_state,
    system_from_state,
    write_state,
)
from flowpost.engine.dem.shapes import brick
from flowpost.engine.dem.system import TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE, ContactParameters, System
from flowpost.engine.dem.walls import Plane
from flowpost.engine.run.scenario import ScenarioError, TimeSpec
from flowpost.engine.run.simulate import StopRule, build_system
from flowpost.engine.setup.preparation import BOX_CONTACT, box_walls, drop_column

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"
SHAPE = brick()
BOX = (0.07, 0.035, 0.3)  # taller than the loose column
DT = 4e-5


def _mean_speed(system):
    return float(np.linalg.norm(system.vel, axis=1).mean())


@pytest.fixture(scope="module")
def settled(tmp_path_factory):
    """30 bricks settled at rest in a closed box (class box), saved to a state file."""
    n = 30
    pos, q = drop_column(SHAPE, n, BOX, seed=3)
    s = System([SHAPE], np.zeros(n, dtype=np.int64), pos, q, np.zeros((n, 3)), np.zeros((n, 3)),
               box_walls(BOX), TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE, DT,
               wall_contacts={"box": BOX_CONTACT})
    s.advance(int(round(0.35 / DT)))
    path = tmp_path_factory.mktemp("state") / "packing.npz"
    save_state(s, path, meta={"seed": 3})
    return s, path


def _from_file(path, walls=None, rotation=None, translation=(0.0, 0.0, 0.0)):
    st = read_state(path).placed(rotation, translation)
    if walls is None:
        walls = [engine.load_scenario({"bricks": {"list": [{"position": [0, 1, 0]}]},
                                       "contact": {"box": {}},
                                       "walls": list(st.walls)}).walls][0]
    return system_from_state(st, [SHAPE], list(walls), TABLE1_BRICK_BRICK,
                             TABLE1_BRICK_SUBSTRATE, DT, wall_contacts={"box": BOX_CONTACT}), st


def test_state_continues_bit_identically(settled):
    s, path = settled
    assert s.n_contacts()[0] > 0 and s.n_contacts()[1] > 0  # history to carry, both kinds
    s2, st = _from_file(path, walls=box_walls(BOX))
    assert st.meta == {"seed": 3}
    # Continue both 1,000 steps: the system that never stopped (the fixture's, advanced here
    # and nowhere else) and the one from the file.
    s.advance(1000)
    s2.advance(1000)
    assert np.abs(s.pos - s2.pos).max() <= 1e-12
    assert np.abs(s.vel - s2.vel).max() <= 1e-12
    e1, e2 = s.energy(), s2.energy()
    for k in ("potential", "elastic", "kinetic_y"):
        assert e1[k] == pytest.approx(e2[k], rel=1e-12, abs=1e-15)


def test_placed_state_reloads_without_a_kick(settled):
    _, path = settled
    st = read_state(path)
    # Moved with its walls, turned about the vertical (gravity keeps its direction in the box).
    s2, placed = _from_file(path, rotation=rotation_about([0, 1, 0], 30.0),
                            translation=(-0.6, 1.6, 0.2))
    peak = 0.0
    for _ in range(int(round(0.02 / DT)) // 25):
        s2.advance(25)
        peak = max(peak, _mean_speed(s2))
    assert abs(peak - st.mean_speed) < 5e-4  # 0.05 cm/s, the bound
    # The same bricks without their history (positions only, every contact new) do jump.
    b = placed
    s3 = System([SHAPE], b.species, b.position, b.orientation, np.zeros_like(b.position),
                np.zeros_like(b.position), list(s2.walls), TABLE1_BRICK_BRICK,
                TABLE1_BRICK_SUBSTRATE, DT, wall_contacts={"box": BOX_CONTACT})
    peak3 = 0.0
    for _ in range(int(round(0.02 / DT)) // 25):
        s3.advance(25)
        peak3 = max(peak3, _mean_speed(s3))
    assert peak3 > 10 * max(peak, 1e-6)


def test_placement_is_rigid(settled):
    _, path = settled
    st = read_state(path)
    R = rotation_about([1.0, 2.0, 0.5], 47.0)
    t = np.array([0.3, -1.0, 2.0])
    p = st.placed(R, t)
    # Distances between bricks and from bricks to their contact points are kept ...
    d0 = np.linalg.norm(st.position[:, None] - st.position[None], axis=2)
    d1 = np.linalg.norm(p.position[:, None] - p.position[None], axis=2)
    np.testing.assert_allclose(d1, d0, atol=1e-12)
    # ... and moving back by the inverse gives the original state.
    back = p.placed(R.T, -R.T @ t)
    for k in ("position", "velocity", "force", "torque", "slot", "wall_slot", "rotation"):
        np.testing.assert_allclose(getattr(back, k), getattr(st, k), atol=1e-12, err_msg=k)
    np.testing.assert_allclose(np.abs(np.sum(back.orientation * st.orientation, axis=1)), 1.0,
                               atol=1e-12)
    # Scalars of the history do not change.
    np.testing.assert_array_equal(p.slot[..., 0], st.slot[..., 0])
    with pytest.raises(ValueError, match="rotation"):
        st.placed(np.diag([1.0, 1.0, -1.0]))


def test_subset_keeps_the_history_among_the_kept_bricks(tmp_path, settled):
    _, path = settled
    st = read_state(path)
    # the column's lower half, by height: bricks of the upper half lose their contacts
    keep = st.position[:, 1] < np.median(st.position[:, 1])
    sub = st.subset(keep)
    rows = np.flatnonzero(keep)
    assert sub.n_bricks == len(rows)
    np.testing.assert_array_equal(sub.position, st.position[rows])
    np.testing.assert_array_equal(sub.angular_momentum, st.angular_momentum[rows])
    # the expected pairs, one by one: both bricks kept, renumbered by rank among the kept
    rank = {int(b): k for k, b in enumerate(rows)}
    expected = [(rank[i], rank[j], p) for p, (i, j) in enumerate(st.pairs.tolist())
                if i in rank and j in rank]
    assert 0 < len(expected) < len(st.pairs)
    assert sub.pairs.tolist() == [[i, j] for i, j, _ in expected]
    for q, (_, _, p) in enumerate(expected):
        c = st.count[p]
        assert sub.count[q] == c
        np.testing.assert_array_equal(sub.slot[q, :c], st.slot[p, :c])
        np.testing.assert_array_equal(sub.feat[q, :c], st.feat[p, :c])
    wexp = [(rank[b], w, e) for b, w, e in st.wall_pairs.tolist() if b in rank]
    assert sub.wall_pairs.tolist() == [list(x) for x in wexp]
    assert len(wexp) < len(st.wall_pairs)  # the upper half touched the walls too
    # the same subset from indices, in any order
    same = st.subset(rows[::-1])
    np.testing.assert_array_equal(same.pairs, sub.pairs)
    # written and read back unchanged; and it continues as a system
    back = read_state(write_state(sub, tmp_path / "lower.npz"))
    for k in ("position", "pairs", "count", "slot", "feat", "wall_pairs", "wall_slot"):
        np.testing.assert_array_equal(getattr(back, k), getattr(sub, k), err_msg=k)
    assert back.meta == st.meta and back.walls == st.walls
    s2 = system_from_state(back, [SHAPE], box_walls(BOX), TABLE1_BRICK_BRICK,
                           TABLE1_BRICK_SUBSTRATE, DT, wall_contacts={"box": BOX_CONTACT})
    assert s2.n_contacts()[0] == int(sub.count.sum())
    with pytest.raises(ValueError, match="keep is a mask of shape"):
        st.subset(keep[:-1])
    with pytest.raises(ValueError, match="keep holds indices"):
        st.subset([0, st.n_bricks])


def test_state_file_errors(tmp_path, settled):
    with pytest.raises(StateError, match="does not exist"):
        read_state(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    np.savez(bad, state_version=np.int64(99))
    with pytest.raises(StateError, match="state_version 99"):
        read_state(bad)
    _, path = settled
    st = read_state(path)
    with pytest.raises(StateError, match="shapes"):
        system_from_state(st, [brick(length=0.03)], [], TABLE1_BRICK_BRICK,
                          TABLE1_BRICK_SUBSTRATE, DT)


def test_wall_class_books_its_own_dissipation():
    # A brick dropped on a plane of class "box": its dissipation goes to the box's names only,
    # and the budget (potential + kinetic + elastic + all dissipation) closes.
    box = ContactParameters(kn=1e5, en2=0.5, kt=4e4, mu=0.3)
    walls = [Plane([0, 0, 0], [0, 1, 0], name="floor", contact="box")]
    q = np.array([[0.9, 0.3, 0.2, 0.1]])
    s = System([SHAPE], [0], [[0, 0.03, 0]], q / np.linalg.norm(q), [[0.3, 0, 0]], [[0, 0, 0]],
               walls, TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE, 5e-6,
               wall_contacts={"box": box})
    e0 = s.total_energy()
    s.advance(int(0.15 / 5e-6))
    e = s.energy()
    assert e["dissipated_box_normal"] > 0 and e["dissipated_box_tangential"] > 0
    assert e["dissipated_bs_normal"] == 0 and e["dissipated_bs_tangential"] == 0
    assert set(e) == set(s.energy_names)
    assert abs(s.total_energy() - e0) < 5e-3 * abs(e0)
    with pytest.raises(ValueError, match="contact 'lid'"):
        System([SHAPE], [0], [[0, 0.03, 0]], [[1, 0, 0, 0]], [[0, 0, 0]], [[0, 0, 0]],
               [Plane([0, 0, 0], [0, 1, 0], contact="lid")], TABLE1_BRICK_BRICK,
               TABLE1_BRICK_SUBSTRATE, 5e-6)


def test_scenario_wall_classes_and_state_keys(settled):
    _, path = settled
    base = {"bricks": {"state": {"file": str(path), "translate": [0, 1, 0],
                                 "remove_at": {"box_floor": 0.0}}},
            "contact": {"box": {"mu": 0.2}}, "scene": {"slope_angle_deg": 45.0}}
    sc = engine.load_scenario(base)
    # The new class takes the scenario's brick_substrate values for the keys it does not give.
    assert sc.wall_contacts["box"] == ContactParameters(1e5, 0.53, 0.42e5, 0.2)
    walls = {w.name: w for w in sc.walls}
    assert walls["box_floor"].remove_at == 0.0 and math.isinf(walls["box_back"].remove_at)
    assert walls["box_back"].contact == "box" and walls["slope"].contact == "brick_substrate"
    assert sc.bricks.position[:, 1].min() > 1.0
    with pytest.raises(ScenarioError, match=r"remove_at.lid is unknown"):
        engine.load_scenario(base, overrides=["bricks.state.remove_at.lid=0.0"])
    no_class = {k: v for k, v in base.items() if k != "contact"}
    with pytest.raises(ScenarioError, match=r"contact is 'box'.*\[contact.box\]"):
        engine.load_scenario(no_class)
    with pytest.raises(ScenarioError, match="exactly one of"):
        engine.load_scenario({"bricks": {"state": str(path), "list": [{"position": [0, 0, 0]}]},
                              "contact": {"box": {}}})


def test_stop_rule():
    rule = StopRule(TimeSpec(dt=1e-3, t_max=10.0, stop_kinetic_energy=0.0, stop_after=0.5,
                             stop_fraction=0.01, stop_hold=0.2))
    # Peak 100 J at 0.1 s; below 1 J from 0.6 s on: stop once it has stayed below for 0.2 s.
    series = [(0.1, 100.0), (0.3, 50.0), (0.6, 0.5), (0.7, 0.9), (0.75, 2.0), (0.8, 0.1),
              (0.9, 0.1), (1.0, 0.1)]
    stops = [rule(t, e) for t, e in series]
    assert stops == [False, False, False, False, False, False, False, True]
    early = StopRule(TimeSpec(1e-3, 10.0, 0.0, 1.0, 0.5, 0.0))
    assert not early(0.2, 10.0) and not early(0.4, 0.1)  # below, but before stop_after
    assert early(1.0, 0.1)


@pytest.mark.slow
def test_case_a_packing_leaves_its_box_with_only_the_floor_removed():
    # mu_BS = 0.6 (case A): the box's walls have their own class (mu 0.2), so the packing falls
    # out of the open floor instead of jamming, as in the paper.
    sc = engine.load_scenario(EXAMPLES / "reference-small-upright.toml",
                              overrides=["contact.brick_substrate.mu=0.6"])
    removed = [w.name for w in sc.walls if w.remove_at == 0.0]
    assert removed == ["box_floor"]
    s = build_system(sc)
    floor_y = next(w for w in sc.walls if w.name == "box_floor").centre[1]
    # The box stands on the slope (5 to 23 cm below its floor), so the bricks that land first
    # must slide out from under it before the rest can follow: a draining hopper. A bound on the
    # time it needs, if nothing jams: the top brick's free fall from the 0.23 m fill to the slope
    # below the floor's downslope edge, 0.46 m, takes sqrt(2 0.46 / g) = 0.31 s; a brick
    # starting from rest slides the box's whole footprint (0.183 m along X, 0.26 m along the
    # slope) at g (sin 45 - 0.6 cos 45) = 2.8 m/s^2 in 0.43 s. By 0.75 s every brick is out of
    # the box unless the packing jams, as it did with the slope's mu = 0.6 on the box's walls.
    t_drain = math.sqrt(2 * 0.46 / 9.81) + math.sqrt(
        2 * 0.183 / math.cos(math.radians(45)) / (9.81 * math.sin(math.radians(45)) * 0.4))
    assert t_drain < 0.75
    s.advance(int(round(0.75 / sc.time.dt)))
    assert np.mean(s.pos[:, 1] < floor_y) > 0.99
    e = s.energy()
    assert e["dissipated_box_tangential"] > 0


def test_simulate_ends_at_the_stop_rule(tmp_path):
    # One brick dropped flat 2 cm onto a plane: it bounces, slides and comes to rest long
    # before t_max, so the stop rule (kinetic energy below 1e-3 of its peak for 0.02 s) ends
    # the run early; the peak is the impact speed's, sqrt(2 g 0.02) = 0.63 m/s.
    import flowpost

    sc = engine.load_scenario({"bricks": {"list": [{"position": [0.0, 0.024, 0.0],
                                                    "velocity": [0.2, 0.0, 0.0]}]},
                               "walls": [{"type": "plane", "point": [0, 0, 0],
                                          "normal": [0, 1, 0]}],
                               "time": {"dt": 2e-5, "t_max": 2.0, "stop_fraction": 1e-3,
                                        "stop_hold": 0.02, "stop_after": 0.05},
                               "output": {"interval": 0.01}})
    path = engine.simulate(sc, tmp_path / "drop.h5", progress=False)
    with flowpost.open_run(path) as run:
        t_end = float(run.time[-1])
        ek = run.energy
        kin = sum(ek[k] for k in ("kinetic_x", "kinetic_y", "kinetic_z", "kinetic_rotation"))
    assert 0.07 <= t_end < 1.0
    assert float(kin[-1]) < 1e-3 * float(kin.max())
