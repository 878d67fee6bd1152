"""Each full-size cell of the sensitivity study beside the reduced seeds of the same cell
(flowpost.sensitivity_scales): the values set side by side and the verdict on the reduced-scale
explanation (the mass broke into groups at 600 bricks, not at 6,300), each derived here by hand.
"""

from __future__ import annotations

import json
import math
import pathlib
import shutil
import sys

import pytest

from flowpost.sensitivity_scales import BROKEN_BELOW, scale_comparison
from tests._progress import run_watched

ROOT = pathlib.Path(__file__).resolve().parents[2]


def row(case, slope, n_deposit, n_particles, runout=1.0, seed=None, status="done"):
    return {"name": f"case{case}-slope{slope}" + (f"-seed{seed}" if seed is not None else ""),
            "case": f"case{case}", "slope_deg": slope, "seed": seed, "status": status,
            "n_deposit": n_deposit, "n_particles": n_particles, "runout": runout,
            "width": 2 * runout, "travel_angle_deg": 40.0 + case, "fahrboeschung_deg": 30.0,
            "dt": 5e-6 if n_particles == 6300 else 2e-5}


def test_a_cell_that_broke_only_at_reduced_scale_holds_the_explanation():
    full = [row(0, 65.0, 5839, 6300, runout=1.035)]
    reduced = [row(0, 65.0, n, 600, runout=r, seed=k)
               for k, (n, r) in enumerate([(416, 0.48), (381, 0.38), (369, 0.36)])]
    [cell] = scale_comparison(full, reduced)
    assert (cell["case"], cell["slope_deg"], cell["n_full"], cell["n_reduced"]) == (0, 65.0, 1, 3)
    assert cell["full"][0] == 6300 and cell["reduced"][0] == 600
    v = cell["values"]
    assert v["main_share"]["full"] == [pytest.approx(5839 / 6300)]
    assert v["main_share"]["reduced"] == pytest.approx([416 / 600, 381 / 600, 369 / 600])
    assert v["runout"]["reduced"] == [0.48, 0.38, 0.36] and v["width"]["full"] == [2.07]
    # 0.93 >= 0.8 at full size; 0.69, 0.64, 0.62 < 0.8 at reduced scale
    assert cell["explanation"] == "holds"


@pytest.mark.parametrize("full_share, reduced_shares, verdict", [
    (0.70, (0.60, 0.65, 0.70), "does not hold"),    # both sizes broke
    (0.93, (0.92, 0.93, 0.89), "n/a"),              # no break-up at reduced scale to explain
    (0.93, (0.74, 0.85, 0.76), "n/a"),              # the reduced seeds disagree
    (0.93, (), "n/a"),                              # no reduced row of the cell
])
def test_the_explanation_needs_every_reduced_seed_broken(full_share, reduced_shares, verdict):
    full = [row(7, 45.0, round(full_share * 6300), 6300)]
    reduced = [row(7, 45.0, round(s * 600), 600, seed=k) for k, s in enumerate(reduced_shares)]
    [cell] = scale_comparison(full, reduced)
    assert cell["explanation"] == verdict


def test_a_full_size_cell_of_three_seeds_and_the_threshold_itself():
    # the full-size scatter cell: three seeds, one of them exactly at the threshold (not below)
    at = round(BROKEN_BELOW * 6300)
    full = [row(0, 45.0, n, 6300, seed=k) for k, n in enumerate([at, 6000, 5900])]
    reduced = [row(0, 45.0, 300, 600, seed=k) for k in range(3)]
    [cell] = scale_comparison(full, reduced)
    assert cell["n_full"] == 3 and cell["values"]["main_share"]["full"][0] == BROKEN_BELOW
    assert cell["explanation"] == "holds"


def test_cells_come_by_slope_then_case_and_unfinished_rows_are_left_out():
    full = [row(7, 45.0, 6000, 6300), row(0, 65.0, 6000, 6300), row(0, 37.5, 6000, 6300),
            row(3, 65.0, 6000, 6300, status="failed")]
    out = scale_comparison(full, [row(0, 65.0, 400, 600)])
    assert [(c["slope_deg"], c["case"]) for c in out] == [(37.5, 0), (45.0, 7), (65.0, 0)]
    assert math.isnan(scale_comparison([row(0, 45.0, None, 6300)], [])[0]["values"][
        "main_share"]["full"][0])


def test_one_scale_beside_itself_is_refused():
    with pytest.raises(ValueError, match="share a scale"):
        scale_comparison([row(0, 45.0, 500, 600)], [row(0, 45.0, 500, 600)])


def _cli(*args):
    exe = shutil.which("flowpost")
    cmd = [exe] if exe else [sys.executable, "-m", "flowpost.cli"]
    return run_watched([*cmd, *map(str, args)])


def test_validate_section_5_sets_the_committed_full_size_cells_beside_the_reduced_study():
    full_path = ROOT / "examples/results/sensitivity-full.json"
    reduced_path = ROOT / "examples/results/sensitivity.json"
    out = _cli("validate", "--section", "5", full_path, "--beside", reduced_path, "--json")
    assert out.returncode == 0, out.stderr
    cells = json.loads(out.stdout)["beside"]["cells"]
    full = [r for r in json.loads(full_path.read_text())["rows"] if r["status"] == "done"]
    reduced = json.loads(reduced_path.read_text())["rows"]
    assert len(cells) == len({(r["case"], r["slope_deg"]) for r in full})
    for cell in cells:
        mine = [r for r in full if r["case"] == f"case{cell['case']}"
                and r["slope_deg"] == cell["slope_deg"]]
        theirs = [r for r in reduced if r["case"] == f"case{cell['case']}"
                  and r["slope_deg"] == cell["slope_deg"]]
        assert cell["values"]["runout"]["full"] == [r["runout"] for r in mine]
        assert cell["values"]["fahrboeschung_deg"]["reduced"] == [
            r["fahrboeschung_deg"] for r in theirs]
        assert cell["values"]["main_share"]["reduced"] == pytest.approx(
            [r["n_deposit"] / r["n_particles"] for r in theirs])
    text = _cli("validate", "--section", "5", full_path, "--beside", reduced_path)
    assert text.returncode == 0, text.stderr
    assert "What the size changes" in text.stdout and "case 0 at 65 deg" in text.stdout
    # case 0 at 65 degrees: 5,839 of 6,300 bricks in the main mass; 416, 381, 369 of 600
    assert "full 0.93" in text.stdout and "reduced 0.65 (0.69, 0.64, 0.61)" in text.stdout


def test_beside_is_refused_outside_section_5_and_names_a_missing_file(tmp_path):
    out = _cli("validate", "--section", "6", "a.json", "b.json", "c.json", "--beside", "d.json")
    assert out.returncode == 2 and "--beside is 'd.json' with --section 6" in out.stderr
    missing = tmp_path / "none.json"
    out = _cli("validate", "--section", "5", ROOT / "examples/results/sensitivity-full.json",
               "--beside", missing)
    assert out.returncode != 0 and f"{missing}: no such results file" in out.stderr
