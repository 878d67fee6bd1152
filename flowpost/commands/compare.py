"""``flowpost compare RUN.h5 ... [-o FILE] [--band]``: Figure 10 across runs, or seed bands."""

from __future__ import annotations

import pathlib


def _band(args, out, table) -> int:
    import csv

    from flowpost.analysis import analyse, load_analysis
    from flowpost.commands._input import is_analysis
    from flowpost.io import open_run
    from flowpost.plots import DPI
    from flowpost.plots.compare import fig_band
    from flowpost.validate import BAND_METRICS, band_table

    analyses = []
    for path in map(pathlib.Path, args.runs):
        if not path.exists():
            raise FileNotFoundError(f"{path}: no such run or analysis file")
        if is_analysis(path):
            analyses.append(load_analysis(path))
        else:
            with open_run(path) as run:
                analyses.append(analyse(run, workers=args.workers, field_times=[],
                                        progress=None))
    rows = band_table(analyses, labels=[str(p) for p in args.runs])
    fig_band(analyses).savefig(out, dpi=DPI)
    with open(table, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["run", *BAND_METRICS])
        w.writeheader()
        w.writerows(rows)
    mean, sd = rows[-2], rows[-1]
    print(f"{'metric':<24}{'mean':>10}{'sd':>10}  over {len(analyses)} runs")
    for k in BAND_METRICS:
        fm = "-" if mean[k] is None else f"{mean[k]:.4g}"
        fs = "-" if sd[k] is None else f"{sd[k]:.3g}"
        print(f"{k:<24}{fm:>10}{fs:>10}")
    print(f"wrote {out} and {table}")
    return 0


def _cmd_compare(args) -> int:
    import csv

    from flowpost.plots import DPI, compare_table, fig_10

    out = pathlib.Path(args.output or ("band.png" if args.band else "fig10.png"))
    table = out.with_suffix(".csv")
    for path in (out, table):
        if path.exists() and not args.force:
            raise FileExistsError(f"{path} exists; pass --force to overwrite it")
    if args.band:
        return _band(args, out, table)
    rows = compare_table(args.runs, radius=args.evict_radius)
    fig_10(rows).savefig(out, dpi=DPI)
    keys = ["case", "slope_angle_deg", "runout", "length", "width", "height", "x_cm",
            "travel_angle_deg", "fahrboeschung_deg", "n_deposit", "path"]
    with open(table, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    print(f"{'case':<12}{'slope':>7}{'R (m)':>9}{'W (m)':>9}{'phi_CM':>9}{'phi_ap':>9}")
    for r in rows:
        print(f"{str(r['case']):<12}{r['slope_angle_deg']:>7.4g}{r['runout']:>9.3f}"
              f"{r['width']:>9.3f}{r['travel_angle_deg']:>9.2f}{r['fahrboeschung_deg']:>9.2f}")
    print(f"wrote {out} and {table}")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("compare", help="compare the deposits of several runs (Fig. 10)",
                       description="Deposit runout, width, travel angle and fahrboeschung of "
                                   "several runs, grouped by case (from each run's scenario) "
                                   "and slope angle; writes the figure and a CSV beside it. "
                                   "With --band: the spread of several runs of one case (e.g. "
                                   "the seeds of a sweep).")
    p.add_argument("runs", nargs="+", metavar="RUN.h5", help="run files (with --band also "
                                                             "analyses from flowpost analyse)")
    p.add_argument("-o", "--output", metavar="FILE", default=None,
                   help="figure (default fig10.png, band.png with --band; the table goes to FILE "
                        "with .csv)")
    p.add_argument("--band", action="store_true",
                   help="seed bands instead of Fig. 10: mean +- sd across the runs of V/V0(t), "
                        "the tail and front and the dissipation shares, and each headline "
                        "number's mean and sd (runs are analysed with the defaults)")
    p.add_argument("--workers", type=int, default=None,
                   help="processes of the analysis of each run (--band)")
    p.add_argument("--evict-radius", type=float, default=0.03,
                   help="link distance of the deposit's main mass, m (0.03)")
    p.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    p.set_defaults(handler=_cmd_compare)
