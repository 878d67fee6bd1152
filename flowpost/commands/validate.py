"""``flowpost validate RUN_OR_ANALYSIS [--json] [--tolerance 0.15] [--strict]``: our numbers beside
the paper's reference simulation, with the difference and a verdict per row."""

from __future__ import annotations

import json
import pathlib

from flowpost.commands._input import add_input_options, is_analysis, open_input


def _cmd_validate(args) -> int:
    from flowpost.analysis import analyse, load_analysis
    from flowpost.validate import format_table, validate

    path = pathlib.Path(args.input)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such run or analysis file")
    if not 0 <= args.tolerance < 10:
        raise ValueError(f"--tolerance is {args.tolerance}; expected a fraction >= 0 "
                         "(0.15 for 15 %)")
    if is_analysis(path):
        ds, what = load_analysis(path), "an analysis"
    else:
        with open_input(args, path) as run:
            ds = analyse(run, workers=args.workers, field_times=[], progress=None)
        what = "a run, analysed with the defaults"
    rows = validate(ds, tolerance=args.tolerance)
    counts = {v: sum(r.verdict == v for r in rows) for v in ("pass", "FAIL", "n/a", "info")}
    if args.json:
        from flowpost.reference import paper_citation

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
                                   "analyse (no field maps). Exit status 0, or 1 with --strict "
                                   "when a row fails.")
    p.add_argument("input", metavar="RUN_OR_ANALYSIS",
                   help="run file, or an analysis written by flowpost analyse (.nc or .h5)")
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    p.add_argument("--tolerance", type=float, default=0.15, metavar="FRACTION",
                   help="relative tolerance of a verdict (0.15 = 15 %%)")
    p.add_argument("--strict", action="store_true", help="exit with status 1 when a row fails")
    p.add_argument("--workers", type=int, default=None, help="processes of the analysis of a run")
    add_input_options(p)
    p.set_defaults(handler=_cmd_validate)
