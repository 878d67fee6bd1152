"""`flowpost validate`: the paper's values, our metrics beside them, verdicts; the nominal volume;
the paper's marks on Figs. 7 and 9."""

import json
import math
import shutil
import sys

import numpy as np
import pytest
import xarray as xr

from flowpost.analysis.pipeline import analyse, nominal_volume, save_analysis
from flowpost.data import make_run_file
from flowpost.run_metrics import report_metrics
from flowpost.validation.reference import PAPER_N_PARTICLES, paper_citation, paper_reference, paper_value
from flowpost.validation.validate import format_table, validate
from tests._progress import run_watched

FLOWPOST = shutil.which("flowpost")
MECHS = ["bs_tangential", "bs_normal", "bb_tangential", "bb_normal"]


def _run(*args):
    cmd = [FLOWPOST] if FLOWPOST else [sys.executable, "-m", "flowpost.cli"]
    return run_watched([*cmd, *map(str, args)])


def _dataset(n_particles=6300, shares=(0.70, 0.05, 0.20, 0.05)):
    """A hand-made analysis of the paper's reference: V/V0 1 -> 2.0 at 0.64 s -> 1.5 at 1.6 s,
    the front crossing X = 0 between 0.6 s (-0.04 m) and 0.7 s (+0.06 m), kinetic energy
    peaking at 0.7 s and below 1 % of the peak from 1.3 s, 100 J dissipated of 100 J released."""
    t = np.round(np.arange(0.0, 1.61, 0.02), 10)           # 0.64 s is a frame
    ratio = np.interp(t, [0.0, 0.64, 1.6], [1.0, 2.0, 1.5])
    x_max = np.interp(t, [0.0, 0.6, 0.7, 1.6], [-0.8, -0.04, 0.06, 0.7])
    ek = np.interp(t, [0.0, 0.7, 1.28, 1.3, 1.6], [0.0, 50.0, 0.6, 0.4, 0.0])
    total = 100.0 * np.clip(t / 1.3, 0, 1)
    data = {"volume": ("time", 0.040 * ratio), "volume_ratio": ("time", ratio),
            "n_evicted": ("time", np.zeros(len(t), int)), "x_max": ("time", x_max),
            "potential": ("time", 100.0 - total), "kinetic_x": ("time", ek),
            "kinetic_y": ("time", 0 * t), "kinetic_z": ("time", 0 * t),
            "kinetic_rotation": ("time", 0 * t)}
    for m, s in zip(MECHS, shares, strict=True):
        data[f"dissipated_{m}"] = ("time", s * total)
        data[f"share_{m}"] = ((), s)
    data["dissipated_final"] = ((), 100.0)
    # segments: -0.55 and +0.45 away from the break (0.2 m), +0.05 at it
    seg = np.array([[45.0, 0, 5, 0], [5.0, 5, 20, 5], [20.0, 0, 0, 0]])
    data["segment_dissipation"] = (("segment", "mechanism"), seg)
    return xr.Dataset(data, coords={"time": t, "segment": [-0.55, 0.05, 0.45],
                                    "mechanism": ["bs_tangential", "bs_normal",
                                                  "bb_tangential", "bb_normal"]},
                      attrs={"run_n_particles": n_particles, "transition_x": 0.0,
                             "slope_angle_deg": 45.0, "energy_source": "file"})


def test_the_paper_values_have_sources_and_are_metrics_of_a_report():
    rows = paper_reference()
    keys = [r.key for r in rows]
    assert len(set(keys)) == len(keys)
    for r in rows:
        assert r.source.startswith(("Sect.", "Fig.")), r.key
        assert r.compare in ("relative", "at_most", "info")
    table = {r.key: r.value for r in rows}
    # the numbers of Sect. 4 as printed there
    assert table["volume_ratio_max"] == 1.9 and table["volume_ratio_max_time"] == 0.64
    assert table["volume_ratio_final"] == 1.4 and table["stop_time"] == 1.4
    assert table["share_bs_tangential"] == 0.662 and table["share_bb_tangential"] == 0.242
    assert table["share_collisions"] == pytest.approx(1 - 0.662 - 0.242)
    assert table["n_particles"] == PAPER_N_PARTICLES == 6300
    assert paper_citation().startswith("Mollon, Richefeu, Villard & Daudon (2012)")
    # every key is one a report's metrics.json has (or the slope, from the analysis attrs)
    ds = _dataset()
    ds["volume_nominal"] = ((), 0.04)
    ds["volume_ratio_nominal"] = ("time", ds.volume.values / 0.04)
    produced = {name for name, *_ in report_metrics(ds)} | {"slope_angle_deg"}
    assert set(keys) <= produced, set(keys) - produced
    with pytest.raises(KeyError, match="no value for 'runout'"):
        paper_value("runout")


def test_verdicts_of_a_hand_made_analysis():
    rows = {r.key: r for r in validate(_dataset())}
    r = rows["volume_ratio_max"]                      # 2.0 vs 1.9: +5.26 %
    assert (r.ours, r.verdict) == (pytest.approx(2.0), "pass")
    assert r.relative == pytest.approx(0.1 / 1.9)
    assert rows["volume_ratio_max_time"].ours == pytest.approx(0.64)
    assert rows["volume_ratio_final"].ours == pytest.approx(1.5)      # +7.1 %: pass
    assert rows["volume_ratio_final"].verdict == "pass"
    # the front: -0.04 at 0.6 s, +0.06 at 0.7 s -> zero at 0.6 + 0.1 * 0.04 / 0.1 = 0.64 s
    assert rows["front_arrival_time"].ours == pytest.approx(0.64)
    # kinetic energy 0.6 J at 1.28 s (>= 1 % of 50 J = 0.5 J), 0.4 J at 1.30 s: stops at 1.30 s
    assert rows["stop_time"].ours == pytest.approx(1.30)
    assert rows["stop_time"].verdict == "pass"                       # -7.1 %
    assert rows["dissipated_fraction"].ours == pytest.approx(1.0)
    # 0.70 vs 0.662: +5.7 % pass; 0.20 vs 0.242: -17.4 % FAIL
    assert rows["share_bs_tangential"].verdict == "pass"
    assert rows["share_bb_tangential"].verdict == "FAIL"
    assert rows["share_bb_tangential"].difference == pytest.approx(0.20 - 0.242)
    # collisions 0.05 + 0.05 = 0.10 <= 0.096 * 1.15 = 0.110: pass (a bound)
    assert rows["share_collisions"].ours == pytest.approx(0.10)
    assert rows["share_collisions"].verdict == "pass"
    # away from the break: (45 + 20) / (50 + 20) = 0.929, +3.2 % of 0.9
    assert rows["share_bs_tangential_away"].ours == pytest.approx(65 / 70)
    # at the paper's size the sizes are compared: 0.04 m^3 at t = 0 (pass), 0.06 at the end
    # (57 L: +5.3 %, pass), front 0.7 m (0.8: -12.5 %, pass)
    assert rows["volume_initial"].verdict == "pass"
    assert rows["volume_final"].ours == pytest.approx(0.06)
    assert rows["front_final_x"].ours == pytest.approx(0.7)
    assert rows["n_particles"].verdict == "info"
    assert rows["slope_angle_deg"].ours == 45.0
    # no nominal volume in this analysis
    assert rows["volume_ratio_nominal_final"].verdict == "n/a"


def test_tolerance_moves_verdicts_and_sizes_need_the_papers_size():
    # 2.0 vs 1.9 is +5.3 %: a 5 % tolerance fails it, 6 % passes it
    assert {r.key: r for r in validate(_dataset(), 0.05)}["volume_ratio_max"].verdict == "FAIL"
    assert {r.key: r for r in validate(_dataset(), 0.06)}["volume_ratio_max"].verdict == "pass"
    small = {r.key: r for r in validate(_dataset(n_particles=600))}
    for key in ("volume_initial", "volume_final", "front_final_x"):
        assert small[key].verdict == "n/a" and "600 bricks" in small[key].note
    assert small["volume_ratio_max"].verdict == "pass"        # a ratio: compared at any size
    # collisions 0.2 > 0.110: the bound fails
    big = {r.key: r for r in validate(_dataset(shares=(0.5, 0.1, 0.3, 0.1)))}
    assert big["share_collisions"].verdict == "FAIL"
    with pytest.raises(ValueError, match="tolerance is -0.1"):
        validate(_dataset(), -0.1)
    text = format_table(validate(_dataset()))
    assert "share_bb_tangential" in text and "FAIL" in text and "Sect. 4.2 [31]" in text


def test_nominal_volume_from_the_scene():
    class Scene:
        scene = {}

    assert nominal_volume(Scene()) is None
    Scene.scene = {"release_box_min": [-0.2, 1.0, -0.1], "release_box_max": [0.2, 1.6, 0.1]}
    v, how = nominal_volume(Scene())
    assert v == pytest.approx(0.4 * 0.6 * 0.2) and "release box" in how
    Scene.scene["nominal_volume"] = 0.040     # an explicit value wins over the box
    Scene.scene["nominal_volume_source"] = "packing"
    assert nominal_volume(Scene()) == (0.040, "packing")


def test_analysis_and_report_give_v_over_the_nominal_volume(tmp_path):
    path = make_run_file(tmp_path / "r.h5", n_frames=4, n_particles=60, seed=5,
                         nominal_volume=0.002)
    ds = analyse(path, workers=1, field_times=[], progress=False)
    assert float(ds.volume_nominal) == 0.002
    np.testing.assert_allclose(ds.volume_ratio_nominal.values, ds.volume.values / 0.002)
    rows = {name: value for name, value, *_ in report_metrics(ds)}
    assert rows["volume_nominal"] == 0.002
    assert rows["volume_ratio_nominal_final"] == pytest.approx(float(ds.volume[-1]) / 0.002)
    # without one, neither variable nor row
    plain = analyse(make_run_file(tmp_path / "p.h5", n_frames=2, n_particles=30), workers=1,
                    field_times=[], progress=False)
    assert "volume_nominal" not in plain
    assert "volume_nominal" not in {name for name, *_ in report_metrics(plain)}


def test_engine_records_the_nominal_volume_of_a_packing_and_of_a_fill():
    engine = pytest.importorskip("flowpost.engine")
    from flowpost.engine.run.simulate import _parameters

    sc = engine.load_scenario("examples/reference-small.toml")
    scene = _parameters(sc)["scene"]
    # 600 swept bricks over the packing's recorded bulk solid fraction
    phi = sc.state.meta["bulk_solid_fraction"]
    solid = len(sc.bricks.species) * sc.shapes[0].volume
    assert scene["nominal_volume"] == pytest.approx(solid / phi, rel=1e-12)
    assert "bulk solid fraction" in scene["nominal_volume_source"]
    fill = engine.load_scenario("tests/engine/data/small_collapse.toml")
    box = fill.data["bricks"]["fill"]
    expected = math.prod(b - a for a, b in zip(box["box_min"], box["box_max"], strict=True))
    assert _parameters(fill)["scene"]["nominal_volume"] == pytest.approx(expected)


def test_figures_mark_the_papers_values():
    from flowpost.plots import fig_7, fig_9

    ds = _dataset().drop_vars(["segment_dissipation", "segment"])   # panel (b) says "no data"
    ax = fig_7(ds).axes[0]
    stars = [ln for ln in ax.lines if ln.get_marker() == "*"]
    assert len(stars) == 1
    np.testing.assert_allclose(np.ravel(stars[0].get_xydata()), [0.64, 1.9])
    finals = [ln for ln in ax.lines if ln.get_label() == "paper: final 1.4"]
    assert len(finals) == 1 and np.allclose(finals[0].get_ydata(), 1.4)
    assert not any(ln.get_marker() == "*" for ln in fig_7(ds, paper=False).axes[0].lines)
    texts = " ".join(t.get_text() for t in fig_9(ds).axes[0].texts)
    # shares as fractions of 1, as in every output (flowpost.report.UNITS)
    assert "BS friction: 0.662 / 0.700" in texts and "BB friction: 0.242 / 0.200" in texts
    assert not fig_9(ds, paper=False).axes[0].texts


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    base = tmp_path_factory.mktemp("val")
    run = make_run_file(base / "run.h5", n_frames=5, n_particles=80, seed=4)
    nc = save_analysis(analyse(run, workers=1, field_times=[], progress=False), base / "a.nc")
    return run, nc


def test_cli_validates_a_run_and_an_analysis_alike(synthetic):
    run, nc = synthetic
    r = _run("validate", run, "--workers", "1")
    assert r.returncode == 0, r.stderr
    # make_run_file books 60 % to BS friction: -9.4 % of 66.2 %, a pass; 20 % BB friction
    # against 24.2 % is -17.4 %, a fail
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("share_bs_tangential "))
    assert "-9.4%" in line and " pass " in line
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("share_bb_tangential "))
    assert "-17.4%" in line and "FAIL" in line
    assert "tolerance 15 %" in r.stdout
    j = _run("validate", nc, "--json")
    assert j.returncode == 0, j.stderr
    data = json.loads(j.stdout)
    assert data["input_kind"] == "analysis" and data["tolerance"] == 0.15
    assert data["n_particles"] == 80
    rows = {row["key"]: row for row in data["rows"]}
    assert rows["share_bs_tangential"]["ours"] == pytest.approx(0.6)
    assert rows["share_bs_tangential"]["verdict"] == "pass"
    assert rows["volume_final"]["verdict"] == "n/a"
    assert data["counts"]["FAIL"] == sum(row["verdict"] == "FAIL" for row in data["rows"])
    assert _run("validate", nc, "--strict").returncode == 1
    loose = json.loads(_run("validate", nc, "--json", "--tolerance", "0.2").stdout)
    assert {row["key"]: row for row in loose["rows"]}["share_bb_tangential"]["verdict"] == "pass"


@pytest.mark.parametrize("args, message", [
    (["missing.h5"], "missing.h5: no such run or analysis file"),
    (["garbage.h5"], "garbage.h5"),
    (["ANALYSIS", "--tolerance", "-1"], "--tolerance is -1.0"),
])
def test_cli_bad_input_is_one_line_and_status_2(tmp_path, synthetic, args, message):
    (tmp_path / "garbage.h5").write_text("not a run\n")
    args = [str(synthetic[1]) if a == "ANALYSIS" else
            (str(tmp_path / a) if a.endswith(".h5") else a) for a in args]
    r = _run("validate", *args)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and lines[0].startswith("flowpost validate:")
