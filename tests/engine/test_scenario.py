import math
import tomllib

import numpy as np
import pytest

from flowpost.engine.dem.walls import Plane, Rectangle
from flowpost.engine.run.scenario import ScenarioError, apply_overrides, load_scenario
from flowpost.engine.run.toml_text import dump_toml

DATA = "tests/engine/data/small_collapse.toml"


def _minimal(**extra):
    d = {"bricks": {"list": [{"position": [0.0, 0.1, 0.0]}]}}
    d.update(extra)
    return d


def test_example_scenario_loads():
    sc = load_scenario(DATA)
    assert sc.name == "small_collapse"
    assert sc.bricks.count == 60
    assert sc.brick_brick.kt == pytest.approx(0.27e5)
    assert sc.brick_substrate.en2 == 0.53
    names = [w.name for w in sc.walls]
    assert names == ["slope", "horizontal", "back", "left", "right", "gate"]
    assert sc.walls[-1].remove_at == 0.05
    assert isinstance(sc.walls[0], Plane) and isinstance(sc.walls[3], Rectangle)
    # Bricks start inside the fill box.
    lo, hi = np.array([-0.36, 0.37, -0.05]), np.array([-0.19, 0.47, 0.05])
    assert np.all(sc.bricks.position > lo) and np.all(sc.bricks.position < hi)
    np.testing.assert_allclose(np.linalg.norm(sc.bricks.orientation, axis=1), 1.0)


def test_fill_bricks_do_not_overlap():
    from flowpost.engine.dem.contacts import pair_contacts

    sc = load_scenario(DATA)
    b, shape = sc.bricks, sc.shapes[0]
    for i in range(b.count):
        for j in range(i + 1, b.count):
            if np.linalg.norm(b.position[i] - b.position[j]) < 2 * shape.bounding_radius:
                c = pair_contacts(shape, b.position[i], b.orientation[i], shape, b.position[j],
                                  b.orientation[j])
                assert len(c.feature) == 0


def test_defaults_are_table_1_and_paper_dt():
    sc = load_scenario(_minimal())
    assert (sc.brick_substrate.kn, sc.brick_substrate.en2, sc.brick_substrate.mu) == (1e5, 0.53,
                                                                                      0.46)
    assert sc.brick_substrate.kt == pytest.approx(0.42e5)
    assert (sc.brick_brick.en2, sc.brick_brick.mu) == (0.13, 0.86)
    assert sc.brick_brick.kt == pytest.approx(0.27e5)
    assert sc.time.dt == 5e-6 and sc.output.interval == 0.01
    assert sc.shapes[0].outer_dimensions.tolist() == pytest.approx([0.031, 0.008, 0.015])


@pytest.mark.parametrize("data, key", [
    (_minimal(time={"dtt": 1e-6}), "time.dtt"),
    (_minimal(time={"dt": 0.0}), "time.dt"),
    (_minimal(time={"dt": -1e-6}), "time.dt"),
    (_minimal(time={"dt": "small"}), "time.dt"),
    (_minimal(contact={"brick_brick": {"en2": 1.5}}), "contact.brick_brick.en2"),
    (_minimal(contact={"brick_brick": {"en2": 0.0}}), "contact.brick_brick.en2"),
    (_minimal(contact={"brick_substrate": {"kn": -1e5}}), "contact.brick_substrate.kn"),
    (_minimal(contact={"brick_substrate": {"kt": -1.0}}), "contact.brick_substrate.kt"),
    (_minimal(contact={"brick_substrate": {"mu": -0.1}}), "contact.brick_substrate.mu"),
    (_minimal(contact={"brick_glass": {}}), "contact.brick_glass"),
    (_minimal(output={"interval": 1e-7}), "output.interval"),
    (_minimal(scene={"slope_angle_deg": 95.0}), "scene.slope_angle_deg"),
    (_minimal(walls=[{"type": "cylinder"}]), "walls[0].type"),
    (_minimal(walls=[{"type": "plane", "point": [0, 0, 0]}]), "walls[0].normal"),
    ({"bricks": {"list": [{"position": [0, 0]}]}}, "bricks.list[0].position"),
    ({"bricks": {}}, "bricks"),
    ({"bricks": {"fill": {"count": 10**6, "box_min": [0, 0, 0], "box_max": [0.1, 0.1, 0.1]}}},
     "bricks.fill.count"),
    (_minimal(extra=1), "extra"),
])
def test_bad_scenarios_name_the_key(data, key):
    with pytest.raises(ScenarioError, match=key.replace("[", r"\[").replace("]", r"\]")):
        load_scenario(data)


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[time\ndt = 1")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(bad)


def test_overrides():
    sc = load_scenario(DATA, overrides=["contact.brick_substrate.mu=0.6", "time.t_max=0.1",
                                        "walls.3.remove_at=0.02", "name=changed"])
    assert sc.brick_substrate.mu == 0.6
    assert sc.time.t_max == 0.1
    assert sc.walls[2 + 3].remove_at == 0.02  # the two scene planes come first
    assert sc.name == "changed"
    # The recorded TOML carries the overrides.
    assert tomllib.loads(sc.toml)["contact"]["brick_substrate"]["mu"] == 0.6
    d = apply_overrides({"a": {"b": 1}}, ["a.c=[1, 2]"])
    assert d == {"a": {"b": 1, "c": [1, 2]}}
    with pytest.raises(ScenarioError, match="key.path=value"):
        apply_overrides({}, ["nonsense"])
    with pytest.raises(ScenarioError, match="not an item"):
        apply_overrides({"w": [{}]}, ["w.4.x=1"])
    with pytest.raises(ScenarioError, match="contact.brick_substrate.muu"):
        load_scenario(DATA, overrides=["contact.brick_substrate.muu=0.6"])


def test_toml_round_trip():
    sc = load_scenario(DATA)
    again = tomllib.loads(sc.toml)
    assert again == sc.data
    assert load_scenario(again).bricks.position.tolist() == sc.bricks.position.tolist()
    assert dump_toml({"x": math.inf}) == "x = inf"
