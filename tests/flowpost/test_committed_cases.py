"""The committed Sect. 6 runs (examples/results/reference.json, case-A.json, case-B.json; issue
28): what each must hold for docs/validation.md's Sect. 6 table to stand on it, and that table's
verdicts against what ``flowpost.validation.claims`` says of the three files today.

A stale document fails here: a run redone, a rule changed in flowpost/validation/claims.py, or a verdict
edited by hand.
"""

from __future__ import annotations

import json
import pathlib
import re
import tomllib
from collections import Counter

import pytest

from flowpost.validation.claims import check_claims, read_record

ROOT = pathlib.Path(__file__).resolve().parents[2]
RESULTS = ROOT / "examples" / "results"
DOC = ROOT / "docs" / "validation.md"
CASES = {"case-A": RESULTS / "case-A.json", "case-B": RESULTS / "case-B.json"}


@pytest.mark.parametrize("name", sorted(CASES))
def test_each_case_is_a_full_size_run_from_the_lying_box_to_its_stop(name):
    """6,300 bricks released from the packing and the lying box of its scenario (the header
    flowpost prepare wrote says so), run until the scenario's stop: the stop rule (kinetic
    energy below ``stop_fraction`` of its peak for ``stop_hold``, after ``stop_after``) or
    ``t_max``, read from the committed per-frame series."""
    record = json.loads(CASES[name].read_text())
    text = (ROOT / "examples" / f"{name}.toml").read_text()
    scenario = tomllib.loads(text)
    assert "Placement lying" in text and "--placement lying" in text
    assert record["n_particles"] == 6300
    assert record["release"] == scenario["bricks"]["state"]["file"]
    assert "6300" in record["release"]
    t = record["series"]["time"]
    kinetic = record["series"]["kinetic"]
    assert len(t) == record["n_frames"] == len(kinetic)
    stop = scenario["time"]
    frame = t[1] - t[0]
    reached_t_max = t[-1] >= stop["t_max"] - 0.5 * frame
    peak = max(kinetic)
    held = [k for tt, k in zip(t, kinetic, strict=True) if tt >= t[-1] - stop["stop_hold"] + 1e-9]
    stop_rule = (t[-1] >= stop["stop_after"]
                 and all(k < stop["stop_fraction"] * peak for k in held))
    assert reached_t_max or stop_rule, (t[-1], held[-3:], peak)
    for key in ("engine_version", "wall_time_simulation_s", "command"):
        assert record[key], key


def _documented_verdicts() -> dict[str, str]:
    """The verdict column of docs/validation.md's Sect. 6 table ("### The verdicts of Sect. 6")."""
    text = DOC.read_text()
    block = text[text.index("### The verdicts of Sect. 6"):]
    block = block[:block.index("\n### ", 1)]
    return dict(re.findall(r"^\| `(\w+)` \|.*\| (pass|FAIL|n/a) \|$", block, flags=re.M))


def test_the_documented_verdicts_are_what_the_claims_say_of_the_committed_runs():
    records = [read_record(RESULTS / "reference.json")] + [read_record(p) for p in
                                                          CASES.values()]
    computed = {r.id: r.verdict for r in check_claims(records, section="6")}
    documented = _documented_verdicts()
    assert documented, "no Sect. 6 verdict table found in docs/validation.md"
    assert documented == computed
    summary = Counter(computed.values())
    line = f"**{summary['pass']} pass, {summary['FAIL']} fail, {summary['n/a']} n/a.**"
    assert line in DOC.read_text()
