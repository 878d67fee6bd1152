"""The claims of Sect. 5 (flowpost.validation.claims, ``flowpost validate --section 5 RESULTS.json``): each
verdict on a synthetic sweep built so that every claim holds, then with one quantity moved past
its rule; and the seed statistics they stand on (flowpost.sensitivity).

The synthetic study: cases 0-8 on 37.5, 45 and 65 degrees, three seeds a cell at the cell's mean
- sd, mean, mean + sd, so that every cell's sample sd, and the pooled seed sd, is exactly SD.
"""

from __future__ import annotations

import copy
import json
import shutil
import sys

import pytest

from flowpost import sensitivity
from flowpost.validation import claims
from flowpost.validation import claims_sensitivity as claims_5
from flowpost.validation.claims import check_claims, section_claims
from tests._progress import run_watched

SD = {"runout": 0.01, "width": 0.02, "travel_angle_deg": 0.3, "fahrboeschung_deg": 0.3}
"""The seed sd of each quantity (m, m, degrees, degrees)."""
SLOPE_MEAN = {  # case 0 on each slope
    "runout": {37.5: 0.50, 45.0: 0.505, 65.0: 0.53},     # 65: +0.025 on the nearer (45)
    "width": {37.5: 0.80, 45.0: 0.81, 65.0: 0.85},
    "travel_angle_deg": {37.5: 30.0, 45.0: 35.0, 65.0: 45.0},   # +15 deg = 50 sd
    "fahrboeschung_deg": {37.5: 28.0, 45.0: 32.0, 65.0: 40.0},
}
CASE_SHIFT = {  # added to case 0's mean on every slope: (R, W, phi_CM, phi_ap)
    1: (0.01, 0.02, 0.3, 0.3), 2: (-0.01, -0.02, -0.3, -0.3),       # 1 sd: little
    5: (0.01, -0.02, 0.3, -0.3), 6: (-0.01, 0.02, -0.3, 0.3),
    3: (0.03, 0.05, 1.0, 1.0), 4: (-0.03, -0.05, -1.0, -1.0),       # 3 sd, share 0.1-0.25
    7: (0.30, -0.20, -6.0, -5.0), 8: (-0.15, 0.10, 3.0, 2.5),       # the largest, 10-30 sd
}
QUANTITIES = tuple(SD)


def study_rows(sd_scale=None, seeds=3):
    """The synthetic study's rows (one per case, slope and seed), as a sweep writes them."""
    sd_scale = sd_scale or {}
    rows = []
    for case in range(9):
        shift = dict(zip(QUANTITIES, CASE_SHIFT.get(case, (0.0,) * 4), strict=True))
        for slope in (37.5, 45.0, 65.0):
            for seed, k in zip(range(seeds), (-1, 0, 1) if seeds == 3 else (0,) * seeds,
                               strict=False):
                row = {"name": f"case{case}-slope{slope:g}-seed{seed}", "case": f"case{case}",
                       "base": f"slope{slope:g}", "slope_deg": slope, "seed": seed,
                       "status": "done", "length": 0.4, "height": 0.05}
                for q in QUANTITIES:
                    sd = SD[q] * sd_scale.get(q, 1.0)
                    row[q] = SLOPE_MEAN[q][slope] + shift[q] + k * sd
                rows.append(row)
    return rows


def move(rows, value, case=None, slope=None, quantity="runout"):
    """Add ``value`` to ``quantity`` of every row of ``case`` (all when None) on ``slope``."""
    for r in rows:
        if (case is None or r["case"] == f"case{case}") and (slope is None
                                                              or r["slope_deg"] == slope):
            r[quantity] += value
    return rows


def verdicts(rows):
    return {r.id: r.verdict for r in check_claims([rows], section="5")}


# -- the statistics ------------------------------------------------------------------------------


def test_each_cell_has_its_seed_mean_and_sd_and_the_slope_pools_them():
    rows = study_rows()
    table = sensitivity.cells(rows, "width")
    cell = table[("case7", 45.0)]
    assert cell.n == 3
    assert cell.mean == pytest.approx(0.81 - 0.20)
    assert cell.sd == pytest.approx(SD["width"])                    # (-sd, 0, +sd), ddof 1
    assert sensitivity.seed_sd(table, 45.0) == pytest.approx(SD["width"])
    # two cells of other sds: pooled by their degrees of freedom
    t = {("a", 45.0): sensitivity.Cell(0.0, 1.0, 2, ()),
         ("b", 45.0): sensitivity.Cell(0.0, 2.0, 4, ())}
    assert sensitivity.seed_sd(t, 45.0) == pytest.approx(((1 * 1 + 3 * 4) / 4) ** 0.5)
    # failed runs and missing values are left out
    rows[0]["status"] = "failed"
    rows[1]["width"] = None
    assert sensitivity.cells(rows, "width")[("case0", 37.5)].n == 1


def test_case_effects_are_in_seed_sds_and_shares_of_the_largest():
    effects = {(e["case"], e["quantity"], e["slope_deg"]): e
               for e in sensitivity.case_effects(study_rows())}
    e = effects[("case7", "runout", 65.0)]
    assert e["effect"] == pytest.approx(0.30) and e["z"] == pytest.approx(30.0)
    assert e["share"] == pytest.approx(1.0)
    e = effects[("case3", "travel_angle_deg", 37.5)]
    assert e["z"] == pytest.approx(1.0 / 0.3) and e["share"] == pytest.approx(1.0 / 6.0)
    assert not any(k[0] == "case0" for k in effects)
    s = {e["case"]: e for e in sensitivity.slope_effects(study_rows(), "fahrboeschung_deg",
                                                         37.5, 65.0)}
    assert s["case4"]["effect"] == pytest.approx(12.0)
    assert s["case4"]["z"] == pytest.approx(40.0)
    assert s["case4"]["share"] == pytest.approx(12.0 / 5.0)         # over mu_BS's 5 degrees


# -- the claims ------------------------------------------------------------------------------------


def test_every_claim_of_section_5_has_a_measure_and_the_paper_s_words():
    meta = section_claims("5")
    assert meta["runs"] == ["study"]
    assert sorted(c["id"] for c in meta["claims"]) == sorted(claims.SECTIONS["5"])
    for c in meta["claims"]:
        assert c["paragraph"] == "[34]" and c["figure"] == "Fig. 10" and c["rule"]


def test_the_built_study_passes_every_claim():
    rows = {r.id: r for r in check_claims([study_rows()], section="5")}
    assert {k: r.verdict for k, r in rows.items()} == dict.fromkeys(claims.SECTIONS["5"], "pass")
    # the value shown is the deciding effect in seed sds: mu_BS's smallest (W at 10 sd)
    assert rows["mu_bs_strong"].values == ("10.0 sd",)
    # the damping cases' largest: 1 sd
    assert rows["damping_little_on_dimensions"].values == ("1.0 sd",)
    assert "share" in rows["mu_bb_limited"].comparison


MOVES = [
    # phi_CM of case 2 at 45 deg below its 37.5 deg value: not larger on the steeper slope
    ("slope_raises_both_angles", lambda r: move(r, -6.5, 2, 45.0, "travel_angle_deg")),
    # phi_ap 28, 28.5, 29.5 deg: rising, 5 sd from 37.5 to 65 deg, but a share 0.3 of
    # mu_BS's 5 degrees
    ("slope_raises_both_angles",
     lambda r: move(move(r, -3.5, None, 45.0, "fahrboeschung_deg"), -10.5, None, 65.0,
                    "fahrboeschung_deg")),
    # R 0.1 m longer at 45 deg than at 37.5 deg: 10.5 sd and a share 0.35 (> 0.25)
    ("slope_little_on_dimensions", lambda r: move(r, 0.1, None, 45.0, "runout")),
    # W of case 4 at 65 deg below its 45 deg value: not systematic
    ("steep_slope_slightly_wider_longer", lambda r: move(r, -0.06, 4, 65.0, "width")),
    # W 0.24 m wider at 65 deg: a share 1.2 of the largest case effect, not slightly
    ("steep_slope_slightly_wider_longer", lambda r: move(r, 0.2, None, 65.0, "width")),
    # case 5's W at 65 deg 0.07 m off case 0: 3.5 sd and a share 0.35 (> 0.25)
    ("damping_little_on_dimensions", lambda r: move(r, 0.09, 5, 65.0, "width")),
    # case 4's phi_CM at 37.5 deg 4.5 deg off: 15 sd and a share 0.75 (> 0.5)
    ("mu_bb_limited", lambda r: move(r, -3.5, 4, 37.5, "travel_angle_deg")),
    # case 3 moves R at 45 deg more than mu_BS does: mu_BS's share < 1
    ("mu_bs_strong", lambda r: move(r, 0.35, 3, 45.0, "runout")),
]


@pytest.mark.parametrize("claim, change", MOVES,
                         ids=[f"{c}-{k}" for k, (c, _) in enumerate(MOVES)])
def test_a_quantity_past_its_rule_fails_its_claim(claim, change):
    rows = change(copy.deepcopy(study_rows()))
    assert verdicts(rows)[claim] == "FAIL"


def test_a_wide_seed_scatter_makes_mu_bs_not_strong():
    # W's seed sd 0.4 m: case 7's 0.2 m is half a seed sd
    rows = {r.id: r for r in check_claims([study_rows({"width": 20.0})], section="5")}
    assert rows["mu_bs_strong"].verdict == "FAIL"
    assert "case7 W" in rows["mu_bs_strong"].comparison
    assert rows["damping_little_on_dimensions"].verdict == "pass"    # all within the scatter


def test_missing_cells_and_unknown_scatter_give_n_a_with_the_reason():
    rows = [r for r in study_rows() if not (r["case"] == "case8" and r["slope_deg"] == 65.0)]
    got = {r.id: r for r in check_claims([rows], section="5")}
    assert got["mu_bs_strong"].verdict == "n/a"
    assert "case 8 at 65 deg" in got["mu_bs_strong"].note
    assert got["mu_bb_limited"].verdict == "pass"                    # needs no case 8
    # one seed a cell: no seed scatter; what needs z is n/a, the rest is judged on the shares
    one = {r.id: r for r in check_claims([study_rows(seeds=1)], section="5")}
    assert one["mu_bs_strong"].verdict == "n/a" and "seed scatter" in one["mu_bs_strong"].note
    assert one["damping_little_on_dimensions"].verdict == "pass"
    assert "shares alone" in one["damping_little_on_dimensions"].note


def _cli(*args):
    exe = shutil.which("flowpost")
    cmd = [exe] if exe else [sys.executable, "-m", "flowpost.cli"]
    return run_watched([*cmd, *map(str, args)])


def test_validate_section_5_prints_the_claims_table(tmp_path):
    path = tmp_path / "rows.json"
    path.write_text(json.dumps({"name": "sensitivity", "rows": study_rows()}))
    out = _cli("validate", "--section", "5", path)
    assert out.returncode == 0, out.stderr
    assert "Sect. 5, Sensitivity study" in out.stdout and "81 rows" in out.stdout
    for claim in claims.SECTIONS["5"]:
        assert claim in out.stdout
    assert "10.0 sd" in out.stdout
    assert "6 pass, 0 fail, 0 n/a" in out.stdout
    got = json.loads(_cli("validate", "--section", "5", "--json", path).stdout)
    (scale,) = got["scales"]
    assert scale["n_rows"] == 81 and scale["n_particles"] is None
    assert scale["readings"]["main03"]["counts"] == {"pass": 6, "FAIL": 0, "n/a": 0}
    # the synthetic rows hold reading a only: the others' R and W claims are n/a
    assert scale["readings"]["envelope"]["counts"] == {"pass": 1, "FAIL": 0, "n/a": 5}
    assert got["runs"] == [{"role": "study", "input": str(path), "input_kind": "results"}]
    # one claim failing: exit 1 with --strict
    rows = move(study_rows(), 0.35, 3, 45.0, "runout")
    path.write_text(json.dumps(rows))                                # a bare list of rows
    failing = _cli("validate", "--section", "5", "--strict", path)
    assert failing.returncode == 1 and "FAIL" in failing.stdout
    wrong = _cli("validate", "--section", "5", path, path)
    assert wrong.returncode == 2 and "reads one file" in wrong.stderr
    path.write_text('{"rows": []}')
    empty = _cli("validate", "--section", "5", path)
    assert empty.returncode == 2 and "holds no rows" in empty.stderr


# -- readings, scales and the full-size study ----------------------------------------------------


def with_readings(rows, moved=None):
    """``rows`` with every reading's R and W (:data:`flowpost.sensitivity.READINGS`) equal to
    reading a's, but ``moved``: reading -> a function changing that reading's rows in place."""
    out = copy.deepcopy(rows)
    for r in out:
        r["n_particles"], r["dt"] = 6300, 5e-6
        for _, r_key, w_key, n_key, _ in sensitivity.READINGS.values():
            r[r_key], r[w_key], r[n_key] = r["runout"], r["width"], 100
    for name, change in (moved or {}).items():
        _, r_key, w_key, _ = sensitivity.reading_keys(name)
        change(out, r_key, w_key)
    return out


def test_each_reading_is_judged_on_its_own_r_and_w():
    def wider_at_45(rows, r_key, w_key):        # the case of slope_little_on_dimensions' MOVE
        for r in rows:
            if r["slope_deg"] == 45.0:
                r[r_key] += 0.1
    rows = with_readings(study_rows(), {"envelope": wider_at_45})
    (table,) = claims.reading_tables(rows)
    assert table["scale"] == (6300, 5e-6) and table["n_rows"] == 81
    got = {name: {r.id: r.verdict for r in t} for name, t in table["readings"].items()}
    assert list(got) == list(sensitivity.READINGS)
    for name in ("main03", "main05", "front"):
        assert set(got[name].values()) == {"pass"}, name
    assert got["envelope"]["slope_little_on_dimensions"] == "FAIL"
    assert got["envelope"]["slope_raises_both_angles"] == "pass"     # angles: one reading
    only = claims.reading_tables(rows, ["d"])[0]["readings"]
    assert list(only) == ["envelope"]


def test_reduced_and_full_size_rows_are_never_pooled():
    full = with_readings(study_rows())
    reduced = copy.deepcopy(study_rows())
    for r in reduced:
        r["n_particles"] = 600
        r["runout"] += 5.0                    # pooled, this would be a huge seed scatter
    tables = claims.reading_tables(full + reduced, ["a"])
    assert [t["scale"] for t in tables] == [(6300, 5e-6), (600, None)]
    assert [t["n_rows"] for t in tables] == [81, 81]
    for t in tables:
        assert {r.verdict for r in t["readings"]["main03"]} == {"pass"}
        e = sensitivity.case_effects([r for r in (full if t["scale"][0] == 6300 else reduced)],
                                     ["runout"])[0]
        assert e["seed_sd"] == pytest.approx(SD["runout"])


def _one_run_a_cell(rows):
    """The full-size design: seed 0 of every cell, and all three of case 0 at 45 degrees."""
    return [r for r in rows if r["seed"] == 0 or (r["case"] == "case0"
                                                   and r["slope_deg"] == 45.0)]


def test_one_run_a_cell_borrows_the_scatter_of_case_0_at_45_degrees():
    rows = _one_run_a_cell(study_rows())
    assert len(rows) == 27 + 2
    table = sensitivity.cells(rows, "runout")
    assert table[("case0", 45.0)].n == 3 and table[("case7", 65.0)].n == 1
    # 65 degrees has no cell of two runs: it takes case 0 at 45 degrees' sd, pooled
    assert sensitivity.scatter(table, 65.0) == (pytest.approx(SD["runout"]), True)
    assert sensitivity.scatter(table, 45.0) == (pytest.approx(SD["runout"]), False)
    e = {(x["case"], x["slope_deg"]): x for x in sensitivity.case_effects(rows, ["runout"])}
    # case 7 at 65 deg: seed 0 is the cell mean - sd, case 0 at 65 deg likewise
    assert e[("case7", 65.0)]["z"] == pytest.approx(0.30 / SD["runout"])
    got = {r.id: r for r in check_claims([rows], section="5")}
    assert got["mu_bs_strong"].verdict == "pass"
    assert "borrowed from case0 at 45 deg (3 runs), pooled" in got["mu_bs_strong"].note
    assert {r.verdict for r in got.values()} == {"pass"}
    # no cell of two runs anywhere: the claims that need z are n/a again
    bare = [r for r in rows if r["seed"] == 0]
    assert {r.id: r.verdict for r in check_claims([bare], section="5")}["mu_bs_strong"] == "n/a"


def test_missing_cells_give_n_a_with_the_verdict_of_the_cells_present():
    # the first full-size cells only: case 0 on the three slopes, case 7 at 45, case 3 at 65
    keep = {("case0", 37.5), ("case0", 45.0), ("case0", 65.0), ("case7", 45.0),
            ("case3", 65.0)}
    rows = [r for r in _one_run_a_cell(study_rows()) if (r["case"], r["slope_deg"]) in keep]
    # case 0's W lower at 65 degrees than at 45: the claim fails on the cells present
    move(rows, -0.1, 0, 65.0, "width")
    got = {r.id: r for r in check_claims([rows], section="5")}
    steep = got["steep_slope_slightly_wider_longer"]
    assert steep.verdict == "n/a" and claims_5.partial_verdict(steep) == "FAIL"
    assert "no run for case 1 at 37.5 deg" in steep.note
    assert "case0 W" in steep.comparison
    # nothing of cases 1, 2, 5, 6: no verdict at all
    damping = got["damping_little_on_dimensions"]
    assert damping.verdict == "n/a" and claims_5.partial_verdict(damping) is None
    # case 7 at 45 degrees is mu_BS's only effect there: strong so far
    assert claims_5.partial_verdict(got["mu_bs_strong"]) == "pass"


def test_validate_reading_prints_one_table_of_every_reading(tmp_path):
    path = tmp_path / "rows.json"
    rows = with_readings(study_rows(), {"b": lambda rs, r_key, w_key: move(
        rs, 0.1, None, 45.0, r_key)})
    small = copy.deepcopy(study_rows())
    for r in small:
        r["n_particles"], r["dt"] = 600, 2e-5
    path.write_text(json.dumps({"rows": rows + small}))
    out = _cli("validate", "--section", "5", path)
    assert out.returncode == 0, out.stderr
    text = out.stdout
    assert "6300 bricks, dt = 5e-06 s: 81 rows" in text and "600 bricks, dt = 2e-05 s: 81 rows" in text
    line = next(ln for ln in text.splitlines() if ln.startswith("slope_little_on_dimensions "))
    assert line.split()[1:] == ["pass", "FAIL", "pass", "pass"]       # readings a, b, c, d
    assert "b main05" in text and "d envelope" in text
    one = _cli("validate", "--section", "5", "--reading", "envelope", path)
    heads = [ln.split()[1:] for ln in one.stdout.splitlines() if ln.startswith("claim ")
             and "para" not in ln]
    assert one.returncode == 0 and heads == [["d", "envelope"], ["d", "envelope"]]
    strict = _cli("validate", "--section", "5", "--reading", "b", "--strict", path)
    assert strict.returncode == 1
    assert _cli("validate", "--section", "5", "--reading", "d", "--strict", path).returncode == 0
    bad = _cli("validate", "--section", "5", "--reading", "e", path)
    assert bad.returncode == 2 and "reading is 'e'; expected one of a (main03)" in bad.stderr
    wrong = _cli("validate", "--section", "6", "--reading", "a", path, path, path)
    assert wrong.returncode == 2 and "--reading" in wrong.stderr
