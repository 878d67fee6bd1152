"""docs/validation.md's Sect. 6 verdict table, as Markdown, from the committed results files
(``reference.json``, ``case-A.json``, ``case-B.json`` beside this script)::

    python examples/results/section6_table.py

``flowpost validate --section 6`` prints the same rows as text; this writes them as the table
that ``tests/flowpost/test_committed_cases.py`` reads back.
"""

from __future__ import annotations

import pathlib
from collections import Counter

from flowpost.validation.claims import check_claims, read_record

HERE = pathlib.Path(__file__).resolve().parent


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def main() -> None:
    records = [read_record(HERE / f) for f in ("reference.json", "case-A.json", "case-B.json")]
    rows = check_claims(records, section="6")
    print("| claim | paragraph | the paper's words | reference | A | B | comparison | verdict |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        comparison = r.comparison + (f" ({r.note})" if r.note else "")
        print(f"| `{r.id}` | {r.paragraph} | {_cell(r.words)} | "
              + " | ".join(_cell(v) for v in r.values)
              + f" | {_cell(comparison)} | {r.verdict} |")
    count = Counter(r.verdict for r in rows)
    print(f"\n**{count['pass']} pass, {count['FAIL']} fail, {count['n/a']} n/a.**")


if __name__ == "__main__":
    main()
