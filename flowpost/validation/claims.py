"""The paper's claims about several runs, each measured and given a verdict: ``flowpost validate
--section 6 REF A B`` (Mollon et al. 2012, Sect. 6) and ``flowpost validate --section 5
RESULTS.json`` (Sect. 5, the sensitivity study: one file of a sweep's rows).

The claims, in the paper's words with their paragraphs, are package data
(``flowpost/validation/paper_claims.toml``); each has a rule, registered under its id, that
returns the values it compares and a verdict:

- ``pass`` / ``FAIL``: the rule holds / does not;
- ``n/a``: a value the rule needs is not known (a record written before the value was kept).

Sect. 6's rules (:mod:`flowpost.validation.claims_interface`, with the thresholds its words
"similar", "greater", "much" ... stand for) read the runs' *records*: what a comparison needs of
one run (:mod:`flowpost.validation.records`: :func:`comparison_record`, :func:`read_record`,
:func:`record_measures`). Sect. 5's claims read a sweep's rows instead; their rules and
thresholds (``LITTLE_SD`` and the others) are in :mod:`flowpost.validation.claims_sensitivity`.
Here: a section's claims checked (:func:`check_claims`) and written out (:func:`format_claims`),
and Sect. 5's under each reading of R and W (:func:`reading_tables`). The public names of the
records and of Sect. 6's thresholds are importable from here too.
"""

from __future__ import annotations

import functools
import importlib.resources
import tomllib
from typing import NamedTuple

from flowpost.slope_flow import FLOW_WINDOW
from flowpost.validation.claims_interface import CHECKS as CHECKS_6
from flowpost.validation.claims_interface import (
    LARGE_PART,
    MARGIN,
    MOST,
    MUCH,
    SAME_DENSITY,
    SIMILAR,
    SURVIVES,
)
from flowpost.validation.claims_sensitivity import CHECKS as CHECKS_5
from flowpost.validation.records import SERIES, comparison_record, read_record, record_measures

__all__ = ["ClaimRow", "comparison_record", "read_record", "record_measures", "check_claims",
           "format_claims", "section_claims", "SECTIONS", "SERIES", "FLOW_WINDOW", "SIMILAR",
           "SAME_DENSITY", "MARGIN", "MUCH", "LARGE_PART", "MOST", "SURVIVES", "reading_tables"]


class ClaimRow(NamedTuple):
    """One claim and its verdict.

    Attributes
    ----------
    id, paragraph, figure, words, measure, rule : str
        From ``paper_claims.toml``.
    values : tuple of str
        Each run's value, formatted (``-``: not known, ``.``: not used by the claim).
    comparison : str
        The numbers the rule compares.
    verdict : str
        ``pass``, ``FAIL`` or ``n/a``.
    note : str
        Why a verdict is ``n/a`` ("" otherwise).
    """

    id: str
    paragraph: str
    figure: str
    words: str
    measure: str
    rule: str
    values: tuple
    comparison: str
    verdict: str
    note: str

    def as_dict(self) -> dict:
        return self._asdict() | {"values": list(self.values)}


@functools.cache
def _data() -> dict:
    text = (importlib.resources.files("flowpost.validation") / "paper_claims.toml").read_text()
    return tomllib.loads(text)


def section_claims(section: str) -> dict:
    """The section's entry of ``paper_claims.toml``: ``title``, ``runs``, ``run_words`` and
    ``claims`` (a list of dicts).

    Examples
    --------
    >>> s = section_claims("6")
    >>> s["runs"], s["claims"][0]["paragraph"]
    (['reference', 'A', 'B'], '[37]')
    """
    sections = _data()["sections"]
    if str(section) not in sections:
        raise ValueError(f"section is {section!r}; the paper's claims are kept for sections "
                         f"{sorted(sections)}")
    return sections[str(section)]


# -- a section's claims, checked ---------------------------------------------------------------

SECTIONS = {"5": CHECKS_5, "6": CHECKS_6}
"""Section -> claim id -> function of the runs' measures (Sect. 5: of a sweep's rows)."""

_MEASURES = {"5": list, "6": record_measures}


def check_claims(records, section: str = "6") -> list[ClaimRow]:
    """Measure each claim of a section on the runs' records and give its verdict.

    Parameters
    ----------
    records : sequence
        One record per run (:func:`comparison_record` or :func:`read_record`), in the order of
        the section's ``runs`` (Sect. 6: the reference, case A, case B); for Sect. 5 one
        item, a sweep's rows (:func:`flowpost.sensitivity.read_rows`).
    section : str

    Returns
    -------
    list of ClaimRow
        In the order of ``paper_claims.toml``.

    Examples
    --------
    >>> ref = {"runout": 0.85, "length": 0.9, "width": 1.5, "height": 0.1}
    >>> a = {"runout": 0.6, "length": 0.8, "width": 1.3, "height": 0.14}
    >>> b = {"runout": 0.62, "length": 0.82, "width": 1.25, "height": 0.15}
    >>> rows = {r.id: r for r in check_claims([ref, a, b])}
    >>> rows["shorter_than_reference"].verdict, rows["deposits_similar"].verdict
    ('pass', 'pass')
    >>> rows["same_final_density"].verdict      # no solid fractions in these records
    'n/a'
    """
    meta = section_claims(section)
    records = list(records)
    if len(records) != len(meta["runs"]):
        raise ValueError(f"section {section} compares {len(meta['runs'])} runs "
                         f"({', '.join(meta['runs'])}); got {len(records)}")
    measures = [_MEASURES[str(section)](r) for r in records]
    checks = SECTIONS[str(section)]
    rows = []
    for claim in meta["claims"]:
        values, comparison, verdict, note = checks[claim["id"]](*measures)
        rows.append(ClaimRow(claim["id"], claim["paragraph"], claim["figure"], claim["words"],
                             claim["measure"], claim["rule"], tuple(values), comparison,
                             verdict, note))
    return rows


def format_claims(rows, labels) -> str:
    """The rows as text: one line per claim (id, paragraph, each run's value, verdict), then the
    comparison and, for ``n/a``, why.

    Examples
    --------
    >>> r = ClaimRow("x", "[38]", "Fig. 14", "words", "V/V0 peak", "rule", ("1.7", "1.8", "."),
    ...              "A +5.9 %", "pass", "")
    >>> print(format_claims([r], ["ref", "A", "B"]).splitlines()[2])
    x                                  [38]          1.7        1.8          .  pass
    """
    head = (f"{'claim':<34} {'para':<6} " + " ".join(f"{str(x)[:10]:>10}" for x in labels)
            + "  verdict")
    lines = [head, "-" * len(head)]
    for r in rows:
        short = all(len(v) <= 10 for v in r.values)
        cells = " ".join(f"{v:>10}" for v in r.values) if short else " ".join(
            f"{'(below)':>10}" for _ in r.values)
        lines.append(f"{r.id:<34} {r.paragraph:<6} {cells}  {r.verdict}")
        if not short:
            for label, v in zip(labels, r.values, strict=True):
                if v != ".":
                    lines.append(f"    {label}: {v}")
        if r.comparison:
            lines.append(f"    {r.comparison}")
        if r.note:
            lines.append(f"    ({r.note})")
    return "\n".join(lines)


def reading_tables(rows, readings=None) -> list[dict]:
    """Sect. 5's claims on a sweep's rows under each reading of R and W, scale by scale.

    Parameters
    ----------
    rows : sequence of dict
        A sweep's rows (:func:`flowpost.sensitivity.read_rows`).
    readings : sequence of str, optional
        Names or letters of :data:`flowpost.sensitivity.READINGS`; default all four.

    Returns
    -------
    list of dict
        One per scale of the done rows (:func:`flowpost.sensitivity.by_scale`: reduced and
        full-size rows are never pooled), largest first: ``scale`` (bricks, dt), ``words``, ``n_rows`` and
        ``readings``, reading name -> the :class:`ClaimRow` list of :func:`check_claims` on
        :func:`flowpost.sensitivity.rows_for_reading`.
    """
    from flowpost import sensitivity as sens

    names = [sens.reading_keys(r)[0] for r in (readings or sens.READINGS)]
    uses_rw = {c["id"] for c in section_claims("5")["claims"]} - {"slope_raises_both_angles"}
    out = []
    # a failed run's row records no scale and counts in no cell: the done rows are grouped
    done = [r for r in rows if r.get("status", "done") == "done"] or list(rows)
    for scale, group in sens.by_scale(done).items():
        tables = {}
        for name in names:
            letter, r_key, w_key = sens.READINGS[name][:3]
            claims = check_claims([sens.rows_for_reading(group, name)], section="5")
            if not any(r.get(r_key) is not None and r.get(w_key) is not None for r in group):
                why = (f"no row holds R and W of reading {letter} ({name}: {r_key}, {w_key}); "
                       "rows made before the readings existed hold reading a only")
                claims = [c._replace(note=why, values=("-",), comparison="")
                          if c.id in uses_rw else c for c in claims]
            tables[name] = claims
        out.append({"scale": scale, "words": sens.scale_words(scale), "n_rows": len(group),
                    "readings": tables})
    return out
