"""``flowpost compare RUN.h5 ... [-o FILE]``: Figure 10 across runs."""

from __future__ import annotations

import pathlib


def _cmd_compare(args) -> int:
    import csv

    from flowpost.plots import DPI, compare_table, fig_10

    out = pathlib.Path(args.output)
    table = out.with_suffix(".csv")
    for path in (out, table):
        if path.exists() and not args.force:
            raise FileExistsError(f"{path} exists; pass --force to overwrite it")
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
                                   "and slope angle; writes the figure and a CSV beside it.")
    p.add_argument("runs", nargs="+", metavar="RUN.h5", help="run files")
    p.add_argument("-o", "--output", metavar="FILE", default="fig10.png",
                   help="figure (default fig10.png; the table goes to FILE with .csv)")
    p.add_argument("--evict-radius", type=float, default=0.03,
                   help="link distance of the deposit's main mass, m (0.03)")
    p.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    p.set_defaults(handler=_cmd_compare)
