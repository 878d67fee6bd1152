"""``flowpost validate RUN_OR_ANALYSIS [--json] [--tolerance 0.15] [--strict]``: our numbers beside
the paper's reference simulation, with the difference and a verdict per row; ``flowpost validate
--section 6 REF A B``: the claims of Sect. 6 about three runs, with a verdict per claim;
``flowpost validate --section 5 RESULTS.json [--reading R]``: the claims of Sect. 5 about a
sweep's rows, a verdict per claim and reading of the deposit's R and W."""

from __future__ import annotations

import json
import pathlib

from flowpost.commands._input import add_input_options, open_input


def _record(args, path: pathlib.Path) -> tuple[dict, str]:
    """The comparison record of a results file, an analysis or a run (analysed here)."""
    from flowpost.analysis.pipeline import input_kind
    from flowpost.validation.claims import comparison_record, read_record

    kind = input_kind(path, missing="no such results, analysis or run file")
    if path.suffix == ".json":
        return read_record(path), "results"
    if kind == "analysis":
        return read_record(path), "analysis"
    from flowpost.analysis.pipeline import analyse

    with open_input(args, path) as run:
        ds = analyse(run, workers=args.workers, field_times=[], progress=None)
    return comparison_record(ds), "run"


def _cmd_claims(args) -> int:
    from flowpost.validation.claims import check_claims, format_claims, section_claims

    meta = section_claims(args.section)
    if len(args.input) != len(meta["runs"]):
        if args.section == "5":
            raise ValueError(f"--section 5 reads one file, {meta['run_words'][0]}; got "
                             f"{len(args.input)} files")
        raise ValueError(f"--section {args.section} compares {len(meta['runs'])} runs, "
                         f"{', '.join(meta['run_words'])}; got {len(args.input)} file(s)")
    if args.section == "5":
        return _cmd_section5(args, meta)
    paths = [pathlib.Path(p) for p in args.input]
    loaded = [_record(args, p) for p in paths]
    rows = check_claims([r for r, _ in loaded], section=args.section)
    counts = {v: sum(r.verdict == v for r in rows) for v in ("pass", "FAIL", "n/a")}
    if args.json:
        from flowpost.validation.reference import paper_citation

        print(json.dumps({"section": args.section, "title": meta["title"],
                          "paper": paper_citation(),
                          "runs": [{"role": role, "input": str(p), "input_kind": kind}
                                   for role, p, (_, kind) in zip(meta["runs"], paths, loaded,
                                                                 strict=True)],
                          "counts": counts, "rows": [r.as_dict() for r in rows]}, indent=2))
    else:
        print(f"Sect. {args.section}, {meta['title']}: the paper's claims against")
        for words, p, (_, kind) in zip(meta["run_words"], paths, loaded, strict=True):
            print(f"  {words}: {p} ({kind})")
        print(format_claims(rows, meta["runs"]))
        print(f"{counts['pass']} pass, {counts['FAIL']} fail, {counts['n/a']} n/a")
    return 1 if args.strict and counts["FAIL"] else 0


def _cmd_section5(args, meta) -> int:
    """Sect. 5's claims on a sweep's rows: a verdict per claim per reading of R and W, one
    table per scale (reduced and full-size rows never pooled), then each reading's details."""
    from flowpost import sensitivity as sens
    from flowpost.validation.claims import format_claims, reading_tables
    from flowpost.validation.claims_sensitivity import partial_verdict

    path = pathlib.Path(args.input[0])
    rows = sens.read_rows(path)
    readings = None if args.reading in (None, "all") else [args.reading]
    tables = reading_tables(rows, readings)
    beside = None
    if args.beside is not None:
        from flowpost.sensitivity_scales import format_scale_comparison, scale_comparison

        beside = scale_comparison(rows, sens.read_rows(args.beside))
    counts = [{v: sum(r.verdict == v for r in claims) for v in ("pass", "FAIL", "n/a")}
              for t in tables for claims in t["readings"].values()]
    failed = any(c["FAIL"] for c in counts)
    if args.json:
        from flowpost.validation.reference import paper_citation

        print(json.dumps({
            "section": "5", "title": meta["title"], "paper": paper_citation(),
            "runs": [{"role": "study", "input": str(path), "input_kind": "results"}],
            "scales": [{"n_particles": t["scale"][0], "dt": t["scale"][1], "words": t["words"],
                        "n_rows": t["n_rows"],
                        "readings": {name: {
                            "words": sens.READINGS[name][4],
                            "counts": {v: sum(r.verdict == v for r in claims)
                                       for v in ("pass", "FAIL", "n/a")},
                            "rows": [dict(r.as_dict(), partial_verdict=partial_verdict(r))
                                     for r in claims]}
                            for name, claims in t["readings"].items()}}
                       for t in tables],
            **({"beside": {"input": str(args.beside), "cells": beside}}
               if beside is not None else {})}, indent=2))
        return 1 if args.strict and failed else 0
    print(f"Sect. 5, {meta['title']}: the paper's claims against")
    print(f"  {meta['run_words'][0]}: {path} (results), {len(rows)} rows")
    print("  R and W read four ways (docs/validation.md, Section 5; d is the reading of record):")
    for name, (letter, *_, words) in sens.READINGS.items():
        print(f"    {letter} {name}: {words}")
    for t in tables:
        names = list(t["readings"])
        print(f"\n{t['words']}: {t['n_rows']} rows; a verdict per claim and reading "
              "('n/a, FAIL so far': cells missing, those present fail)")
        head = f"{'claim':<34} " + " ".join(
            f"{sens.READINGS[n][0] + ' ' + n:>18}" for n in names)
        print(head)
        print("-" * len(head))
        for k, claim in enumerate(t["readings"][names[0]]):
            cells = []
            for n in names:
                r = t["readings"][n][k]
                part = partial_verdict(r)
                cells.append(f"n/a, {part} so far" if part else r.verdict)
            print(f"{claim.id:<34} " + " ".join(f"{c:>18}" for c in cells))
        for n in names:
            claims = t["readings"][n]
            c = {v: sum(r.verdict == v for r in claims) for v in ("pass", "FAIL", "n/a")}
            print(f"\n{sens.READINGS[n][0]} {n} ({t['words']}): 'study' is the effect that "
                  "decides each claim, in units of the pooled seed sd")
            print(format_claims(claims, meta["runs"]))
            print(f"{c['pass']} pass, {c['FAIL']} fail, {c['n/a']} n/a")
    if beside is not None:
        print(f"\nWhat the size changes: each cell of {path} beside the same cell in "
              f"{args.beside} (R and W of reading a, the main mass at 0.03 m; a run's values, "
              "or their mean and values)")
        print(format_scale_comparison(beside))
    return 1 if args.strict and failed else 0


def _cmd_validate(args) -> int:
    from flowpost.analysis.pipeline import analyse, input_kind, load_analysis
    from flowpost.validation.validate import format_table, validate

    if args.reading is not None and args.section != "5":
        raise ValueError(f"--reading is {args.reading!r} with --section {args.section}; "
                         "expected it with --section 5 only")
    if args.beside is not None and args.section != "5":
        raise ValueError(f"--beside is {args.beside!r} with --section {args.section}; "
                         "expected it with --section 5 only")
    if args.reading not in (None, "all"):
        from flowpost.sensitivity import reading_keys

        reading_keys(args.reading)                   # a one-line error for a wrong name
    if args.section != "4":
        return _cmd_claims(args)
    if len(args.input) != 1:
        raise ValueError(f"validate compares one run with the paper's reference simulation; got "
                         f"{len(args.input)} files (--section 6 compares three)")
    path = pathlib.Path(args.input[0])
    kind = input_kind(path)
    if not 0 <= args.tolerance < 10:
        raise ValueError(f"--tolerance is {args.tolerance}; expected a fraction >= 0 "
                         "(0.15 for 15 %)")
    if kind == "analysis":
        ds, what = load_analysis(path), "an analysis"
    else:
        with open_input(args, path) as run:
            ds = analyse(run, workers=args.workers, field_times=[], progress=None)
        what = "a run, analysed with the defaults"
    rows = validate(ds, tolerance=args.tolerance)
    counts = {v: sum(r.verdict == v for r in rows) for v in ("pass", "FAIL", "n/a", "info")}
    if args.json:
        from flowpost.validation.reference import paper_citation

        print(json.dumps({"input": str(path), "input_kind": what.split(" ")[1].strip(","),
                          "paper": paper_citation(), "tolerance": args.tolerance,
                          "n_particles": int(ds.attrs.get("run_n_particles", 0) or 0),
                          "counts": counts, "rows": [r.as_dict() for r in rows]}, indent=2))
    else:
        n = int(ds.attrs.get("run_n_particles", 0) or 0)
        print(f"{path}: {what}, {n} particles, against Mollon et al. (2012), reference "
              f"simulation; tolerance {100 * args.tolerance:g} %")
        print(format_table(rows))
        print(f"{counts['pass']} pass, {counts['FAIL']} fail, {counts['n/a']} n/a")
    return 1 if args.strict and counts["FAIL"] else 0


def add_parser(sub) -> None:
    p = sub.add_parser("validate", help="our numbers beside the paper's, with verdicts",
                       description="Set a run's (or an analysis's) V/V0 peak and its time, final "
                                   "V/V0, front arrival at the break in slope, stop time and "
                                   "dissipation shares beside the values Mollon et al. (2012) "
                                   "state for their reference simulation (each with its section "
                                   "or figure), with the difference and a verdict per row. A "
                                   "run file is analysed first with the defaults of flowpost "
                                   "analyse (no field maps). With --section 6: the claims the "
                                   "paper makes comparing its reference with cases A and B, in "
                                   "its words (flowpost/paper_claims.toml), each measured on "
                                   "the three runs. With --section 5: the claims of the "
                                   "sensitivity study ([34]) about a sweep's results file "
                                   "(flowpost sweep's results.json), each effect in units of "
                                   "the seed scatter. Exit status 0, or 1 with --strict when a "
                                   "row fails.")
    p.add_argument("input", metavar="RUN_OR_ANALYSIS", nargs="+",
                   help="run (a file, the folder of a series or a quoted glob pattern of its "
                        "files), or an analysis written by flowpost analyse (.nc or .h5); "
                        "with --section 6 three of them (or results files, .json): the "
                        "reference, case A, case B; with --section 5 a sweep's results file "
                        "(DIR/results.json)")
    p.add_argument("--section", choices=("4", "5", "6"), default="4",
                   help="4 (default): one run against the reference simulation's numbers "
                        "(Sects. 3-4); 5: the claims of Sect. 5 about the sensitivity study "
                        "(Table 2's cases on three slopes, with seeds), one row per claim; 6: "
                        "the claims of Sect. 6 about the reference, case A (mu_BS = 0.6) and "
                        "case B (undulating slope), one row per claim")
    p.add_argument("--reading", default=None, metavar="R",
                   help="with --section 5: the reading of the deposit's R and W, a (main03: "
                        "the main mass at 0.03 m), b (main05: at 0.05 m), c (front: the "
                        "x-density front of Appendix A1), d (envelope: the alpha = 0.05 m "
                        "envelope, the reading of record) or all (default): every reading's "
                        "verdicts side by side in one table per scale (bricks, dt)")
    p.add_argument("--beside", default=None, metavar="RESULTS.json",
                   help="with --section 5: another scale's rows of the same study (the "
                        "reduced study beside the full-size one): each cell's R, W, phi_CM, "
                        "phi_ap and main-mass share at both sizes, and whether the mass broke "
                        "into groups at the smaller size only")
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    p.add_argument("--tolerance", type=float, default=0.15, metavar="FRACTION",
                   help="relative tolerance of a verdict (0.15 = 15 %%)")
    p.add_argument("--strict", action="store_true", help="exit with status 1 when a row fails")
    p.add_argument("--workers", type=int, default=None, help="processes of the analysis of a run")
    add_input_options(p)
    p.set_defaults(handler=_cmd_validate)
