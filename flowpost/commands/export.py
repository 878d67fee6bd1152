"""``flowpost export``: a run as a ParaView time series, or an analysis as CSV."""

from __future__ import annotations

from flowpost.commands._input import add_input_options, add_run_argument, open_input


def _cmd_export(args) -> int:
    if bool(args.vtk) == bool(args.csv):
        raise ValueError("give exactly one of --vtk DIR (a run file) or --csv DIR (an analysis file)")
    if args.vtk:
        from flowpost.export import export_vtk

        with open_input(args) as run:
            frames = None
            if args.every > 1:
                frames = list(range(0, run.n_frames, args.every))
            pvd = export_vtk(run, args.vtk, alpha=args.alpha, frames=frames,
                             solid_fraction=args.solid_fraction, force=args.force,
                             evict_radius=args.evict_radius)
        print(f"wrote {pvd} (open it in ParaView), {pvd.with_name('envelope.pvd')}"
              + (f" and {pvd.with_name('substrate.vtp')}"
                 if pvd.with_name("substrate.vtp").exists() else ""))
    else:
        from flowpost.export import export_csv

        files = export_csv(args.run, args.csv, force=args.force)
        print("wrote " + ", ".join(str(f) for f in files))
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("export", help="export a run to ParaView or an analysis to CSV",
                       description="--vtk: the run's particles (oriented bodies with velocity, "
                                   "angular velocity, speed, kept by the eviction or not, and "
                                   "optionally solid fraction) and alpha envelope per frame as a "
                                   "ParaView time series (.pvd), plus the substrate. The envelope "
                                   "is the one `flowpost analyse` and the report measure: isolated "
                                   "particles evicted first (--evict-radius), then the alpha "
                                   "shape (--alpha), both with analyse's defaults, so its volume "
                                   "(field data 'volume', m^3, beside 'alpha', 'evict_radius' and "
                                   "'n_kept') is the analysis' at the same frame. --csv: an "
                                   "analysis file's time series and metrics as CSV.")
    add_run_argument(p, metavar="FILE", help="the run (--vtk): a run file, the files of a "
                     "series, their folder or a quoted glob pattern; or an analysis file (--csv)")
    p.add_argument("--vtk", metavar="DIR", help="write a ParaView time series to DIR")
    p.add_argument("--csv", metavar="DIR", help="write CSV tables to DIR")
    p.add_argument("--alpha", type=float, default=0.05,
                   help="alpha of the envelope, m (circumradius threshold; default 0.05, as "
                        "analyse)")
    p.add_argument("--evict-radius", type=float, default=0.03, metavar="R",
                   help="isolation distance of the eviction before the envelope, m (default "
                        "0.03, as analyse; 0: no eviction, the envelope of every particle)")
    p.add_argument("--every", type=int, default=1, metavar="K", help="export every K-th frame")
    p.add_argument("--solid-fraction", action="store_true",
                   help="add each particle's solid fraction (Appendix A3; slow)")
    p.add_argument("--force", action="store_true", help="replace existing output")
    add_input_options(p)
    p.set_defaults(handler=_cmd_export)
