"""The committed Sect. 5 study (examples/results/sensitivity.json, issue 29): what the file must
hold for docs/validation.md's Fig. 10 and verdicts to stand on it, and those verdicts against
what ``flowpost.validation.claims`` says of the file today.

A stale document fails here: rows added or removed, a rule changed in flowpost/validation/claims.py, or a
verdict edited by hand.
"""

from __future__ import annotations

import json
import pathlib
import re
import tomllib
from collections import Counter

import pytest

from flowpost.sensitivity import read_rows
from flowpost.validation.claims import check_claims

ROOT = pathlib.Path(__file__).resolve().parents[2]
STUDY = ROOT / "examples" / "results" / "sensitivity.json"
SWEEP = ROOT / "examples" / "sensitivity.toml"
DOC = ROOT / "docs" / "validation.md"


@pytest.fixture(scope="module")
def study():
    return json.loads(STUDY.read_text())


def test_every_cell_of_table_2_on_the_three_slopes_has_three_done_seeds(study):
    sweep = tomllib.loads(SWEEP.read_text())
    cases, bases = set(sweep["cases"]), set(sweep["sweep"]["bases"])
    assert len(cases) == 9 and len(bases) == 3                      # Table 2 x three slopes
    done = [r for r in study["rows"] if r["status"] == "done"]
    seeds = Counter((r["case"], r["base"]) for r in done)
    assert set(seeds) == {(c, b) for c in cases for b in bases}     # the 27 cells
    assert min(seeds.values()) >= 3
    # one row a run: the same (case, slope, seed) never counted twice
    assert len({(r["case"], r["base"], r["seed"]) for r in done}) == len(done)


def test_every_run_started_from_the_lying_box_and_its_paths_are_the_repository_s(study):
    """Each row's scenario is one of the sweep's bases, each written with the lying placement
    (flowpost prepare --placement lying, recorded in the scenario's header)."""
    sweep = tomllib.loads(SWEEP.read_text())
    allowed = {str((SWEEP.parent / b).relative_to(ROOT)) for b in sweep["sweep"]["bases"].values()}
    for row in study["rows"]:
        assert row["scenario"] in allowed, row["name"]
        assert not pathlib.PurePath(row["scenario"]).is_absolute()
    for base in allowed:
        header = (ROOT / base).read_text()
        assert "Placement lying" in header and "--placement lying" in header, base
    assert not pathlib.PurePath(study["sweep"]).is_absolute()


def _documented_verdicts() -> dict[str, str]:
    """The verdict column of docs/validation.md's Sect. 5 table ("### The verdicts")."""
    text = DOC.read_text()
    block = text[text.index("### The verdicts"):]
    block = block[:block.index("\n### ", 1)]
    found = re.findall(r"^\| `(\w+)` \| [^|]*(?:\\\|[^|]*)*\| (pass|FAIL|n/a) \|", block,
                       flags=re.M)
    return dict(found)


def test_the_documented_verdicts_are_what_the_claims_say_of_the_committed_rows():
    rows = read_rows(STUDY)
    computed = {r.id: r.verdict for r in check_claims([rows], section="5")}
    documented = _documented_verdicts()
    assert documented, "no verdict table found in docs/validation.md"
    assert documented == computed
    summary = Counter(computed.values())
    line = f"**{summary['pass']} pass, {summary['FAIL']} fail.**"
    assert line in DOC.read_text()
