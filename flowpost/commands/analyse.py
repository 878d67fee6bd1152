"""``flowpost analyse RUN.h5 [-o OUT]``: the analysis of a run, saved as NetCDF or HDF5."""

from __future__ import annotations

import math
import pathlib

from flowpost.commands._input import add_input_options, add_run_argument, open_input


def default_output(run_path) -> pathlib.Path:
    """``<run name>_analysis.nc`` beside the run."""
    run_path = pathlib.Path(run_path)
    return run_path.with_name(run_path.stem + "_analysis.nc")


def parse_smooth(text: str | None) -> tuple[float, float] | None:
    """``"DX,DT"`` (m, s) -> ``(dx, dt)``; None stays None.

    Examples
    --------
    >>> parse_smooth("0.03,0.02")
    (0.03, 0.02)
    """
    if text is None:
        return None
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        dx, dt = (float(p) for p in parts)
    except ValueError:
        raise ValueError(f"--smooth is {text!r}; expected DX,DT in m and s, e.g. 0.03,0.03"
                         ) from None
    if not (dx > 0 and dt > 0 and math.isfinite(dx) and math.isfinite(dt)):
        raise ValueError(f"--smooth is {text!r}; expected DX,DT both > 0 (m, s)")
    return dx, dt


def parse_times(text: str) -> list[float]:
    """``--field-times T1,T2,...`` as a list of times, s.

    Examples
    --------
    >>> parse_times("0.4, 0.8,1.2")
    [0.4, 0.8, 1.2]
    """
    try:
        times = [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"--field-times is {text!r}; expected times in s separated by commas, "
                         "e.g. 0.4,0.8,1.2") from None
    if not all(math.isfinite(t) and t >= 0 for t in times):
        raise ValueError(f"--field-times is {text!r}; expected finite times >= 0 s")
    return times


def _cmd_analyse(args) -> int:
    from flowpost.analysis.pipeline import (
        analyse,
        default_field_frames,
        parse_frames,
        save_analysis,
        select_frames,
    )

    out = pathlib.Path(args.output) if args.output else default_output(args.run)
    if out.suffix not in (".nc", ".h5", ".hdf5"):
        raise ValueError(f"output is {out}; expected a .nc or .h5 file")
    if out.exists() and not args.force:
        raise FileExistsError(f"{out} exists; pass --force to overwrite it")
    smooth = parse_smooth(args.smooth)
    if args.fields < 0:
        raise ValueError(f"--fields is {args.fields}; expected 0 or more field times")
    field_times = parse_times(args.field_times) if args.field_times else None
    selection = parse_frames(args.frames) if args.frames else None
    with open_input(args) as run:
        if field_times is None:
            sel = select_frames(selection, run.n_frames)
            frames = sel[default_field_frames(len(sel), args.fields)] if args.fields else []
            field_times = run.time[frames] if len(frames) else []
        ds = analyse(run, alpha=args.alpha, evict_radius=args.evict_radius,
                     bin_width=args.bin_width, threshold=args.threshold, workers=args.workers,
                     scheduler=args.scheduler, progress=None, smooth=smooth,
                     field_times=field_times, frames=selection)
    save_analysis(ds, out, force=args.force)
    print(f"wrote {out}: {ds.sizes['time']} frames, runout {float(ds.runout):.3f} m, "
          f"V/V0 max {float(ds.volume_ratio.max()):.2f}")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser(
        "analyse", help="analyse a run (envelope volume, fronts, energies, fields, deposit)",
        description="Compute everything the figures and the report need (Mollon et al. 2012, "
                    "Appendix A) and save it as NetCDF (.nc) or HDF5 (.h5). Frames are processed "
                    "in a process pool, or on a Dask cluster with --scheduler.")
    add_run_argument(p)
    p.add_argument("-o", "--output", metavar="OUT", help="output .nc or .h5 "
                   "(default <run>_analysis.nc beside the run)")
    p.add_argument("--alpha", type=float, default=0.05, help="alpha-shape radius, m (0.05)")
    p.add_argument("--evict-radius", type=float, default=0.03,
                   help="isolation distance of the eviction, m (0.03)")
    p.add_argument("--threshold", type=float, default=5.0,
                   help="x-density threshold of the front, particles per segment (5)")
    p.add_argument("--bin-width", type=float, default=0.01, help="x-density segment, m (0.01)")
    p.add_argument("--smooth", metavar="DX,DT", default=None,
                   help="LOWESS half-widths of the x-density surface, m and s; DT also smooths "
                        "the front and tail over time (default: 3 segments, 3 frame intervals)")
    p.add_argument("--workers", type=int, default=None,
                   help="processes (default: one per CPU; 1: no pool); each runs its kernels "
                        "on its share of the CPUs (the CPUs over the workers, at least 1 "
                        "thread), so W workers never start more threads than there are cores")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="Dask scheduler address (e.g. tcp://host:8786); its workers must see "
                        "the run file at the same path")
    p.add_argument("--fields", type=int, default=6, metavar="N",
                   help="symmetry-plane maps at N evenly spaced frames (6; 0: none)")
    p.add_argument("--field-times", metavar="T1,T2,...", default=None,
                   help="symmetry-plane maps at the frames nearest these times, s (instead of "
                        "--fields; the same times for runs to compare, Fig. 15)")
    p.add_argument("--frames", metavar="START:STOP:STEP", default=None,
                   help="analyse these frames only (Python's and MDAnalysis' slice: STOP "
                        "excluded, negative from the end, e.g. 0:100:5; default all)")
    p.add_argument("--force", action="store_true", help="overwrite OUT if it exists")
    add_input_options(p)
    p.set_defaults(handler=_cmd_analyse)
