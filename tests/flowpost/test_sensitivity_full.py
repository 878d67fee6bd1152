"""The Sect. 5 study at the paper's scale (examples/sensitivity-full.toml, issue 44): the sweep's
27 cells, and each row of examples/results/sensitivity-full.json once it exists.

Every expected value is derived from the sweep file, the scenario files and the paper's stated
scale (6,300 bricks, Sect. 3.3 [23]: "In all simulations performed, the value of the time
increment within the model was 5e-6 second"), never copied from a row.
"""

from __future__ import annotations

import json
import math
import pathlib
import tomllib
import warnings

import pytest

from flowpost.engine.run.scenario import load_scenario
from flowpost.engine.studies.sweep_runner import load_sweep, seed_overrides
from flowpost.sensitivity import READINGS, slope_of
from flowpost.validation.reference import PAPER_N_PARTICLES

ROOT = pathlib.Path(__file__).resolve().parents[2]
FULL = ROOT / "examples" / "sensitivity-full.toml"
REDUCED = ROOT / "examples" / "sensitivity.toml"
ROWS = ROOT / "examples" / "results" / "sensitivity-full.json"
PAPER_DT = 5e-6
"""The paper's time step, s (Sect. 3.3 [23])."""


@pytest.fixture(scope="module")
def sweep():
    return load_sweep(FULL, check_scenarios=False)


@pytest.fixture(scope="module")
def scenarios(sweep):
    """run name -> its scenario with its overrides (loads each 6,300-brick packing once a
    base: the overrides change contacts and the release's placement, not the bricks)."""
    return {r.name: load_scenario(r.scenario, overrides=r.overrides) for r in sweep.runs}


def _check_sweep_cells(sweep, scenarios):
    """The 27 cells of the reduced study, each once unseeded at full size, plus two seeds of
    case 0 at 45 degrees; every run 6,300 bricks at dt = 5e-6 s from the lying box."""
    reduced = load_sweep(REDUCED, check_scenarios=False)
    reduced_raw = tomllib.loads(REDUCED.read_text())
    full_raw = tomllib.loads(FULL.read_text())
    cases = set(reduced_raw["cases"])
    bases = set(reduced_raw["sweep"]["bases"])
    assert set(full_raw["cases"]) == cases and set(full_raw["sweep"]["bases"]) == bases
    unseeded = {(r.case, r.base): r for r in sweep.runs if r.seed is None}
    assert len(unseeded) == len(cases) * len(bases) == 27
    assert len([r for r in sweep.runs if r.seed is None]) == 27        # one run a cell
    # a case's overrides are the reduced study's, less its t_max (the full-size stop rule)
    reduced_over = {(r.case, r.base): tuple(o for o in r.overrides
                                            if not o.startswith(("time.t_max", "bricks.state")))
                    for r in reduced.runs}
    for (case, base), r in unseeded.items():
        assert r.overrides == reduced_over[(case, base)], r.name
        # the same slope as the reduced cell's base
        small = next(s for s in reduced.runs if (s.case, s.base) == (case, base))
        small_sc = load_scenario(small.scenario, overrides=small.overrides)
        assert scenarios[r.name].scene.slope_angle_deg == small_sc.scene.slope_angle_deg
    for r in sweep.runs:
        sc = scenarios[r.name]
        assert sc.bricks.count == PAPER_N_PARTICLES, r.name
        assert sc.time.dt == PAPER_DT, r.name
        assert sc.time.stop_fraction > 0 and sc.time.t_max >= 3.0, r.name
        assert "Placement lying" in pathlib.Path(r.scenario).read_text(), r.name
    # the extra seeds: case 0 at 45 degrees, the reduced study's release perturbation
    seeded = [r for r in sweep.runs if r.seed is not None]
    assert [(r.case, r.base, r.seed) for r in seeded] == [("case0", "slope45", 1),
                                                          ("case0", "slope45", 2)]
    for r in seeded:
        assert r.overrides == seed_overrides(r.scenario, r.seed)
    # the first runs, in the order the study needs them
    assert [r.name for r in sweep.runs[:6]] == [
        "case0-slope65", "case0-slope37.5", "case7-slope45", "case3-slope65",
        "case0-slope45-seed1", "case0-slope45-seed2"]
    # case0-slope65 is `flowpost simulate examples/slope-65.toml`: no override at all
    first = sweep.runs[0]
    assert pathlib.Path(first.scenario) == ROOT / "examples" / "slope-65.toml"
    assert first.overrides == ()
    # the reference and case A exist: they go last
    assert [r.name for r in sweep.runs[-2:]] == ["case0-slope45", "case8-slope45"]


def test_the_sweep_file_holds_the_27_cells_at_full_size(sweep, scenarios):
    _check_sweep_cells(sweep, scenarios)


def _resolved(p) -> pathlib.Path:
    p = pathlib.Path(p)
    return (p if p.is_absolute() else ROOT / p).resolve()


def test_each_full_size_row_is_a_6300_brick_run_at_dt_5e_6_to_its_stop(sweep, scenarios):
    """Each done row of examples/results/sensitivity-full.json: its run is a run of the sweep
    (its base with the case's overrides), of the paper's bricks and time step, ended by the
    stop rule or at t_max, with its wall time. With no file yet, the sweep's cells instead."""
    if not ROWS.exists():
        warnings.warn(f"{ROWS.name} does not exist yet: checked the sweep file's cells only",
                      stacklevel=1)
        _check_sweep_cells(sweep, scenarios)
        return
    _check_rows(ROWS, sweep, scenarios)


def _check_rows(path, sweep, scenarios):
    data = json.loads(path.read_text())
    rows = [r for r in data["rows"] if r.get("status") == "done"]
    assert rows, f"{path} holds no done row"
    assert not pathlib.PurePath(data["sweep"]).is_absolute()
    assert _resolved(data["sweep"]) == FULL.resolve()
    specs = {r.name: r for r in sweep.runs}
    for row in rows:
        name = row["name"]
        spec = specs[name]
        sc = scenarios[name]
        assert (row["case"], row["base"], row["seed"]) == (spec.case, spec.base, spec.seed)
        assert _resolved(row["scenario"]) == pathlib.Path(spec.scenario).resolve(), name
        assert tuple(row["overrides"]) == spec.overrides, name
        # the scale: the paper's, and the scenario's
        assert row["n_particles"] == sc.bricks.count == PAPER_N_PARTICLES, name
        assert row["dt"] == sc.time.dt == PAPER_DT, name
        assert row["t_max"] == sc.time.t_max, name
        assert slope_of(row) == sc.scene.slope_angle_deg, name
        # ended as the engine ends a run: at t_max, or by the stop rule, which cannot hold
        # before stop_after + stop_hold
        t_end, interval = row["t_end"], sc.output.interval
        at_t_max = abs(t_end - sc.time.t_max) <= interval / 2
        by_rule = t_end >= sc.time.stop_after + sc.time.stop_hold - 1e-9 and not at_t_max
        assert at_t_max or by_rule, name
        assert row["n_frames"] == round(t_end / interval) + 1, name      # no frame missing
        if by_rule:
            assert row["stop_time"] is not None and row["stop_time"] <= t_end, name
        assert isinstance(row["wall_s"], int | float) and row["wall_s"] > 0, name
        assert row["metrics"] == "flowpost.sensitivity.run_row" and row["engine_version"]
        # every reading of R and W measured
        for _, r_key, w_key, n_key, _ in READINGS.values():
            assert all(isinstance(row.get(k), int | float) and math.isfinite(row[k])
                       for k in (r_key, w_key, n_key)), (name, r_key)


def test_the_row_checks_catch_a_row_of_another_scale(tmp_path, sweep, scenarios):
    """The checks above on a row made here from the scenario of case0-slope65 (a run to
    t_max): it passes; with the reduced time step, a missing reading or a frame short, not."""
    spec = sweep.runs[0]
    sc = scenarios[spec.name]
    n_frames = round(sc.time.t_max / sc.output.interval) + 1
    row = {"name": spec.name, "case": spec.case, "base": spec.base, "seed": spec.seed,
           "status": "done", "scenario": str(pathlib.Path(spec.scenario).relative_to(ROOT)),
           "overrides": list(spec.overrides), "n_particles": sc.bricks.count,
           "dt": sc.time.dt, "t_max": sc.time.t_max, "slope_deg": sc.scene.slope_angle_deg,
           "t_end": sc.time.t_max, "n_frames": n_frames, "stop_time": None, "wall_s": 3600.0,
           "metrics": "flowpost.sensitivity.run_row", "engine_version": "0.1.0"}
    for _, *keys, _ in READINGS.values():
        row.update(dict.fromkeys(keys, 1.0))
    path = tmp_path / "rows.json"

    def check(r):
        path.write_text(json.dumps({"sweep": "examples/sensitivity-full.toml", "rows": [r]}))
        _check_rows(path, sweep, scenarios)

    check(row)
    for change in ({"dt": 2e-5}, {"width_envelope": None}, {"n_frames": n_frames - 1},
                   {"t_end": 0.5, "n_frames": 51}, {"overrides": ["time.t_max=2.5"]},
                   {"n_particles": 600}):
        with pytest.raises(AssertionError):
            check({**row, **change})
