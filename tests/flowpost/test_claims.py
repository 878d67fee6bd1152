"""The claims of Sect. 6 (flowpost.validation.claims, ``flowpost validate --section 6``): each verdict on
records built so that every claim holds, then with one quantity moved past its rule."""

from __future__ import annotations

import copy
import json
import shutil
import sys

import numpy as np
import pytest
import xarray as xr

from flowpost.validation import claims
from flowpost.validation.claims import check_claims, comparison_record, read_record, section_claims
from tests._progress import run_watched

NAN = None


def _records():
    """Reference, A and B such that every claim of Sect. 6 holds, each margin stated."""
    t = [0.0, 0.5, 1.0, 1.5]
    ref = {"runout": 1.0, "length": 1.0, "width": 1.5, "height": 0.10, "volume_ratio_max": 1.7,
           "solid_fraction_final": 0.40, "share_left_on_slope": 0.05,
           "share_bs_tangential": 0.67, "share_bb_tangential": 0.22, "share_bb_normal": 0.09,
           "series": {"time": t, "velocity_gradient": [NAN, 1.0, 1.0, NAN],
                      "n_flowing_slope": [0, 500, 400, 0]}}
    a = {"runout": 0.6, "length": 0.8, "width": 1.3, "height": 0.15,
         "volume_ratio_max": 1.8,                     # +5.9 % on the reference: slightly
         "solid_fraction_final": 0.41, "share_left_on_slope": 0.35,
         "share_bs_tangential": 0.6, "share_bb_tangential": 0.2, "share_bb_normal": 0.1,
         "layering_correlation": 0.9,
         "series": {"time": t, "solid_fraction": [0.55, 0.40, 0.40, 0.41],
                    "velocity_gradient": [NAN, 1.1, 1.1, NAN],        # <= 1.0 + 20 %
                    "n_flowing_slope": [0, 500, 400, 0],
                    "angular_speed_slope": [0.0, 2.0, 2.0, 0.5],
                    "kinetic": [0.0, 100.0, 50.0, 0.0], "dissipated": [0.0, 100.0, 300.0, 400.0]}}
    b = {"runout": 0.62, "length": 0.82, "width": 1.25, "height": 0.15,
         "volume_ratio_max": 2.3,                     # > 1.8 x 1.2 = 2.16: much greater
         "solid_fraction_final": 0.40, "share_left_on_slope": 0.40,
         "share_bs_tangential": 0.4, "share_bb_tangential": 0.4, "share_bb_normal": 0.15,
         "layering_correlation": 0.8,
         "series": {"time": t, "solid_fraction": [0.55, 0.33, 0.33, 0.40],  # 0.33 < 0.38
                    "velocity_gradient": [NAN, 3.0, 3.0, NAN],
                    "n_flowing_slope": [0, 500, 400, 0],
                    "angular_speed_slope": [0.0, 3.0, 3.0, 0.5],
                    "kinetic": [0.0, 105.0, 52.0, 0.0], "dissipated": [0.0, 98.0, 305.0, 410.0]}}
    return ref, a, b


def _verdicts(ref, a, b):
    return {r.id: r.verdict for r in check_claims([ref, a, b])}


def test_every_claim_of_the_data_file_has_a_measure_and_the_paper_s_words():
    meta = section_claims("6")
    ids = [c["id"] for c in meta["claims"]]
    assert sorted(ids) == sorted(claims.SECTIONS["6"])
    for c in meta["claims"]:
        assert c["paragraph"] in ("[37]", "[38]", "[39]", "[40]") and c["words"] and c["rule"]


@pytest.mark.parametrize("section", ["5", "6"])
def test_the_claims_quote_the_paper(section):
    import pathlib
    import re

    paper = (pathlib.Path(__file__).resolve().parents[3] / "shared" / "reference"
             / "mollon-2012-rock-avalanches.md")
    if not paper.exists():
        pytest.skip("the paper's text is not beside the repository")
    # the markdown's inline maths as the data file writes it: $\\mu^*$ -> mu*,
    # $e_n^2_{BB}$ -> en2_BB, $\\mu^*_{BS}$ -> mu*_BS, $37.5^\\circ$ -> 37.5°, $t$ -> t
    def plain(m):
        maths = m.group(1).replace("\\mu^*", "mu*").replace("^\\circ", "°")
        return re.sub(r"_\{(\w+)\}", r"_\1", maths.replace("e_n^2_", "en2_"))

    text = re.sub(r"\$\s*([^$]*?)\s*\$", plain, paper.read_text())
    text = " ".join(text.split()).replace("( ", "(").replace(" )", ")").replace(" ,", ",")
    for c in section_claims(section)["claims"]:
        for piece in c["words"].split(" ... "):
            assert " ".join(piece.split()) in text, (c["id"], piece)


def test_the_built_records_pass_every_claim():
    got = _verdicts(*_records())
    assert set(got.values()) == {"pass"}, got


MOVES = [
    ("deposits_similar", lambda r, a, b: b.update(runout=0.8)),          # |0.6-0.8|/0.7 = 29 %
    ("shorter_than_reference", lambda r, a, b: a.update(runout=0.98)),   # only -2 %
    ("thicker_than_reference", lambda r, a, b: b.update(height=0.104)),  # only +4 %
    ("remains_on_slope", lambda r, a, b: a.update(share_left_on_slope=0.15)),
    ("remains_on_slope", lambda r, a, b: r.update(share_left_on_slope=0.36)),
    ("dilation_A_slightly_greater", lambda r, a, b: a.update(volume_ratio_max=1.65)),
    ("dilation_A_slightly_greater", lambda r, a, b: a.update(volume_ratio_max=2.1)),  # +24 %
    ("dilation_B_much_greater", lambda r, a, b: b.update(volume_ratio_max=2.1)),      # < 2.16
    ("solid_fraction_B_lower_in_flow",
     lambda r, a, b: b["series"].update(solid_fraction=[0.55, 0.39, 0.39, 0.40])),   # -2.5 %
    ("same_final_density", lambda r, a, b: b.update(solid_fraction_final=0.37)),     # 10 %
    ("B_velocity_gradient",
     lambda r, a, b: b["series"].update(velocity_gradient=[NAN, -1.0, -1.0, NAN])),
    ("B_velocity_gradient",
     lambda r, a, b: b["series"].update(velocity_gradient=[NAN, 1.2, 1.2, NAN])),    # < 1.32
    ("A_regular_as_reference",
     lambda r, a, b: a["series"].update(velocity_gradient=[NAN, 1.5, 1.5, NAN])),
    ("B_spins_more_on_slope",
     lambda r, a, b: b["series"].update(angular_speed_slope=[0.0, 2.05, 2.05, 0.5])),
    ("energy_envelopes_identical",
     lambda r, a, b: b["series"].update(kinetic=[0.0, 130.0, 52.0, 0.0])),           # 23 %
    ("A_dissipates_by_substrate_friction", lambda r, a, b: a.update(share_bs_tangential=0.45)),
    ("B_dissipates_between_bricks", lambda r, a, b: b.update(share_bb_tangential=0.3)),
    ("layering_survives", lambda r, a, b: a.update(layering_correlation=0.3)),
]


@pytest.mark.parametrize("claim, move", MOVES, ids=[f"{c}-{k}" for k, (c, _) in
                                                    enumerate(MOVES)])
def test_a_quantity_past_its_rule_fails_its_claim(claim, move):
    ref, a, b = copy.deepcopy(_records())
    move(ref, a, b)
    assert _verdicts(ref, a, b)[claim] == "FAIL"


def test_a_record_without_series_gives_n_a_with_the_reason():
    ref, a, b = _records()
    ref = {k: v for k, v in ref.items() if k not in ("series", "solid_fraction_final")}
    rows = {r.id: r for r in check_claims([ref, a, b])}
    assert rows["A_regular_as_reference"].verdict == "n/a"
    assert "reference" in rows["A_regular_as_reference"].note
    assert rows["same_final_density"].verdict == "n/a"
    # what needs only A and B still gets its verdict
    assert rows["B_velocity_gradient"].verdict == "pass"


def test_the_flow_window_mean_takes_the_frames_from_0_4_to_1_8_s():
    rec = {"series": {"time": [0.3, 0.4, 1.0, 1.8, 1.9],
                      "solid_fraction": [9.0, 0.3, None, 0.5, 9.0]}}
    assert claims.record_measures(rec)["solid_fraction_flow"] == pytest.approx(0.4)


def test_the_flow_gradient_weighs_each_frame_by_its_flowing_bricks():
    # 36 bricks still moving at 1.2 s read 38 /s; beside 5000 at 4 /s they hardly count
    rec = {"series": {"time": [0.5, 1.0, 1.2], "velocity_gradient": [4.0, 4.0, 38.0],
                      "n_flowing_slope": [5000, 4000, 36]}}
    expected = (9000 * 4.0 + 36 * 38.0) / 9036
    assert claims.record_measures(rec)["velocity_gradient_flow"] == pytest.approx(expected)
    del rec["series"]["n_flowing_slope"]
    assert claims.record_measures(rec)["velocity_gradient_flow"] is None


def test_the_wrong_number_of_runs_is_refused():
    with pytest.raises(ValueError, match="compares 3 runs"):
        check_claims(_records()[:2])


def test_comparison_record_counts_the_particles_upslope_and_the_shares_so_far():
    t = np.array([0.0, 1.0])
    x = np.array([-0.15, -0.05, 0.05, 0.15])
    ds = xr.Dataset(
        {"volume": ("time", [1.0, 1.0]), "volume_ratio": ("time", [1.0, 1.0]),
         "n_evicted": ("time", [0, 0]),
         "x_density": (("time", "x"), [[0, 0, 0, 10], [3, 1, 4, 2]]),
         "dissipated": ("time", [0.0, 10.0]),
         "dissipated_bs_tangential": ("time", [0.0, 6.0]),
         "dissipated_bs_normal": ("time", [0.0, 1.0]),
         "dissipated_bb_tangential": ("time", [0.0, 2.0]),
         "dissipated_bb_normal": ("time", [0.0, 1.0])},
        coords={"time": t, "x": x}, attrs={"transition_x": 0.0})
    r = comparison_record(ds)
    assert r["share_left_on_slope"] == pytest.approx(4 / 10)
    assert r["series"]["share_bs_so_far"] == [None, 0.7]
    assert r["series"]["share_bb_so_far"] == [None, 0.3]
    json.dumps(r)    # a record is JSON as it is


def test_read_record_refuses_what_is_not_a_record(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such results"):
        read_record(tmp_path / "gone.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="is not JSON"):
        read_record(bad)
    other = tmp_path / "other.json"
    other.write_text('{"a": 1}')
    with pytest.raises(ValueError, match="no key 'runout'"):
        read_record(other)


def _cli(*args):
    exe = shutil.which("flowpost")
    cmd = [exe] if exe else [sys.executable, "-m", "flowpost.cli"]
    return run_watched([*cmd, *map(str, args)])


def test_validate_section_6_prints_the_claims_table(tmp_path):
    paths = []
    for name, rec in zip(("ref", "A", "B"), _records(), strict=True):
        paths.append(tmp_path / f"{name}.json")
        paths[-1].write_text(json.dumps(rec))
    out = _cli("validate", "--section", "6", *paths)
    assert out.returncode == 0, out.stderr
    for claim in claims.SECTIONS["6"]:
        assert claim in out.stdout
    assert "15 pass, 0 fail, 0 n/a" in out.stdout
    got = json.loads(_cli("validate", "--section", "6", "--json", *paths).stdout)
    assert got["counts"] == {"pass": 15, "FAIL": 0, "n/a": 0}
    assert [r["role"] for r in got["runs"]] == ["reference", "A", "B"]
    # one claim failing: exit 1 with --strict
    ref, a, b = _records()
    a["share_bs_tangential"] = 0.3
    paths[1].write_text(json.dumps(a))
    assert _cli("validate", "--section", "6", "--strict", *paths).returncode == 1
    wrong = _cli("validate", "--section", "6", *paths[:2])
    assert wrong.returncode != 0 and "compares 3 runs" in wrong.stderr
