"""``flowpost plot RUN.h5 NAME [-o FILE]``: one of the paper's figures."""

from __future__ import annotations

import pathlib

from flowpost.commands._input import add_input_options, add_run_argument, open_input

NAMES = ("fig4", "fig5", "fig6", "fig7", "fig8", "fig9", "figA1", "figA2")


def _cmd_plot(args) -> int:
    from flowpost.plots import DPI, FIGURES, NEEDS_RUN

    run_path = pathlib.Path(args.run)
    out = pathlib.Path(args.output) if args.output else run_path.with_name(
        f"{run_path.stem}_{args.name}.png")
    if out.exists() and not args.force:
        raise FileExistsError(f"{out} exists; pass --force to overwrite it")
    if out.suffix.lower() not in (".png", ".pdf", ".svg", ".jpg"):
        raise ValueError(f"output is {out}; expected .png, .pdf, .svg or .jpg")
    from flowpost.analysis.pipeline import from_first_particles, load_or_analyse
    from flowpost.commands.analyse import default_output

    with open_input(args) as run:
        ds, _ = load_or_analyse(run, args.analysis, cache=default_output(run.path),
                                force=args.force, workers=args.workers, progress=None)
        ds = from_first_particles(ds)
        kwargs = {"run": run} if args.name in NEEDS_RUN else {}
        if args.name == "fig5" and args.measured:
            kwargs["measured"] = args.measured
        fig = FIGURES[args.name](ds, **kwargs)
    fig.savefig(out, dpi=DPI)
    print(f"wrote {out}")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("plot", help="draw one of the paper's figures",
                       description="Draw one figure of Mollon et al. (2012) from a run, using "
                                   "its analysis (--analysis, or <run>_analysis.nc when it "
                                   "exists, or a new one). An analysis of another run is "
                                   "refused; with --force a stale <run>_analysis.nc is "
                                   "analysed anew.")
    add_run_argument(p)
    p.add_argument("name", choices=NAMES, metavar="NAME", help="one of " + ", ".join(NAMES))
    p.add_argument("-o", "--output", metavar="FILE", help="image (default <run>_<NAME>.png)")
    p.add_argument("--analysis", metavar="FILE", help="analysis of this run (flowpost analyse)")
    p.add_argument("--measured", metavar="CSV", help="measured deposit contour for fig5 "
                   "(columns x, y, z in m)")
    p.add_argument("--workers", type=int, default=None, help="processes of the analysis")
    p.add_argument("--force", action="store_true",
                   help="overwrite FILE if it exists; analyse anew over a stale "
                        "<run>_analysis.nc")
    add_input_options(p)
    p.set_defaults(handler=_cmd_plot)
