"""``flowpost calibrate [BS.nc|BS.csv ...] [--bb BB.nc ...]``: identify the contact parameters
of Table 1 from single-brick impact trajectories (paper Sect. 3.2).

Least-squares identification of the contact law's four parameters (kn, en2, kt, mu) from
single-brick impacts: brick-substrate impacts on the plane y = 0 (the positional files) and
brick-brick impacts on a fixed brick (--bb). The initial state of every impact is fitted with
the parameters; the noise of the poses is estimated from the residuals unless --noise gives it.

Input: one file per impact, SI units, the lab frame of the paper (y up, the plane y = 0).
  CSV     a header row, then one row per frame:
            time,x,y,z,qw,qx,qy,qz
          time s; x, y, z the brick's centre of mass, m; qw, qx, qy, qz its orientation, a
          unit quaternion body -> lab (body axes: x along the 31 mm length, y the 8 mm height,
          z the 15 mm width). Lines starting with # are skipped.
  NetCDF  as engine.drop_test writes it: time (T) s; position (T, 3) m and orientation
          (T, 4) w,x,y,z; or markers (T, K, 3) m with marker_body (K, 3) m, K >= 3 markers
          (poses by Kabsch, frame by frame). Attributes: shape_outer_dimensions (m),
          shape_sweep_radius (m), shape_density (kg/m^3) for a brick other than the
          paper's; target_position, target_orientation for a brick-brick impact (or
          --target). velocity / angular_velocity, if present, only give a starting point.
Time stamps: increasing, on a frame grid (a missing frame is a missing row; uneven steps are
refused), with at least 2 frames (10 or more is far better) 1 mm or more from the obstacle
before the impact.

Output: per class the parameters with standard errors from the Jacobian at the optimum, 95 %
intervals, which parameters the data do not pin, the correlations of (log kn, en2, log kt, mu);
with --jackknife the leave-one-impact-out spread; then the Table 1 rows and --set overrides.
Progress (replays, evaluations, the current cost) goes to stderr: one updating line on a
terminal, a line per evaluation otherwise.

Ctrl-C (SIGINT) ends the fit after the replays under way and prints the best fit so far,
marked "not converged: interrupted" (exit status 130); a second Ctrl-C ends at once.
"""

from __future__ import annotations

import argparse
import pathlib

#: CSV columns of a trajectory (one row per frame; a missing frame is a missing row).
CSV_COLUMNS = ("time", "x", "y", "z", "qw", "qx", "qy", "qz")

#: exit status of a fit stopped by Ctrl-C, its best fit so far printed (128 + SIGINT)
EXIT_INTERRUPTED = 130


class _StopRequest:
    """SIGINT handler: the first Ctrl-C asks the fit to end with its best fit so far (after
    the replays under way); a second one, while it ends, interrupts at once as Ctrl-C
    normally does."""

    def __init__(self, stream):
        self.requested = False
        self.stream = stream

    def __call__(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        print("\nflowpost calibrate: stopping after the replays under way; the best fit so far "
              "follows (Ctrl-C again to abort)", file=self.stream, flush=True)

    def __bool__(self):
        return self.requested


class _Progress:
    """Progress of the fits on a stream: one updating line on a terminal, otherwise a line
    per new evaluation or Jacobian and per stage."""

    def __init__(self, stream):
        self.stream = stream
        self.tty = stream.isatty()
        self.last = None
        self.shown = 0.0
        self.width = 0

    def __call__(self, p):
        import math
        import time

        cost = f"cost {p.cost:.6g}" if math.isfinite(p.cost) else "cost -"
        best = f" (best {p.best:.6g})" if math.isfinite(p.best) else ""
        stage = {"start": "starting states", "search": "search over en2, mu",
                 "fit": f"least squares, round {p.round}", "done": "done"}[p.stage]
        batch = f", batch {p.batch[0]}/{p.batch[1]}" if p.batch[1] else ""
        text = (f"{p.contact_class}: {stage}: {p.evaluations} evaluations, {p.jacobians} "
                f"Jacobians, {p.replays} replays{batch}; {cost}{best}")
        if self.tty:
            now = time.monotonic()
            if p.stage != "done" and p.batch[1] and p.batch[0] < p.batch[1] \
                    and now - self.shown < 0.2:
                return
            self.shown = now
            pad = max(0, self.width - len(text))
            self.width = len(text)
            end = "\n" if p.stage == "done" else ""
            print("\r" + text + " " * pad, end=end, file=self.stream, flush=True)
            return
        key = (p.contact_class, p.stage, p.round, p.evaluations, p.jacobians)
        if key != self.last and (p.batch[0] == p.batch[1]):
            self.last = key
            print(text.replace(batch, ""), file=self.stream, flush=True)


def read_trajectory(path):
    """One trajectory from NetCDF (variables ``time``, ``position``, ``orientation``, or
    ``markers`` + ``marker_body``) or CSV (columns :data:`CSV_COLUMNS`: s, m, unit
    quaternion body -> lab)."""
    import numpy as np
    import xarray as xr

    path = pathlib.Path(path)
    if not path.exists():
        raise FileNotFoundError(f"trajectory file {path} does not exist")
    if path.suffix.lower() == ".csv":
        import pandas as pd

        try:
            df = pd.read_csv(path, comment="#")
        except (OSError, ValueError) as exc:
            raise ValueError(f"{path} is not a CSV trajectory ({exc})") from None
        missing = [c for c in CSV_COLUMNS if c not in df.columns]
        if missing:
            raise ValueError(f"{path} has no column(s) {', '.join(missing)}; expected "
                             f"{', '.join(CSV_COLUMNS)}")
        return xr.Dataset({
            "position": (("time", "component"), df[["x", "y", "z"]].to_numpy(np.float64)),
            "orientation": (("time", "quaternion_component"),
                            df[["qw", "qx", "qy", "qz"]].to_numpy(np.float64))},
            coords={"time": df["time"].to_numpy(np.float64)})
    try:
        return xr.load_dataset(path)
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path} is not a NetCDF trajectory ({exc})") from None


def _cmd_calibrate(args) -> int:
    import signal
    import sys

    from flowpost.engine.studies.calibrate import calibrate

    bs = [read_trajectory(p) for p in args.trajectories]
    bb = [read_trajectory(p) for p in args.bb]
    target = None
    if args.target:
        try:
            target = [float(v) for v in args.target.split(",")]
        except ValueError:
            raise ValueError(f"--target {args.target!r}; expected X,Y,Z[,QW,QX,QY,QZ]") \
                from None
        if len(target) not in (3, 7):
            raise ValueError(f"--target has {len(target)} numbers; expected X,Y,Z or "
                             "X,Y,Z,QW,QX,QY,QZ")
        for ds in bb:
            ds.attrs["target_position"] = target[:3]
            ds.attrs["target_orientation"] = target[3:] or [1.0, 0.0, 0.0, 0.0]
    initial = {}
    for item in args.initial:
        key, _, value = item.partition("=")
        try:
            initial[key.strip()] = float(value)
        except ValueError:
            raise ValueError(f"--initial {item!r}; expected NAME=NUMBER") from None
    noise = None
    if args.noise:
        try:
            p, o = (float(v) for v in args.noise.split(","))
        except ValueError:
            raise ValueError(f"--noise {args.noise!r}; expected POSITION_M,ORIENTATION_RAD") \
                from None
        noise = {"position": p, "orientation": o}
    if args.contact_dt is not None and not args.contact_dt > 0:
        raise ValueError(f"--contact-dt is {args.contact_dt}; expected a positive time step, s")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers is {args.workers}; expected a positive number of "
                         "processes")
    stop = _StopRequest(sys.stderr)
    progress = _Progress(sys.stderr) if args.progress else None
    options = {"dt": args.dt, "noise": noise, "search": not args.no_search,
               "workers": args.workers, "progress": progress, "stop": lambda: bool(stop)}
    if args.contact_dt is not None:
        options["contact_dt"] = args.contact_dt
    previous = signal.signal(signal.SIGINT, stop)
    try:
        fit = calibrate(bs, bb, initial=initial or None, **options)
        print(fit)
        if args.jackknife and not fit.interrupted:
            _jackknife(args, fit, bs, bb, options)
    finally:
        signal.signal(signal.SIGINT, previous)
    interrupted = fit.interrupted or bool(stop)
    if fit.interrupted:
        print("\nNOT CONVERGED: stopped by Ctrl-C; the values below are the best fit so far, "
              "not an optimum")
    print("\nTable 1 rows (95 % intervals):")
    print(fit.table())
    print("as scenario overrides:")
    for f in (fit.brick_substrate, fit.brick_brick):
        if f is not None:
            for k in ("kn", "en2", "kt", "mu"):
                print(f"  --set contact.{f.contact_class}.{k}={f.params[k]:.5g}")
    if interrupted:
        what = ("the fit did not converge (the best fit so far is printed)" if fit.interrupted
                else "the jackknife is incomplete")
        print(f"flowpost calibrate: interrupted: {what}", file=sys.stderr)
        return EXIT_INTERRUPTED
    return 0


def _jackknife(args, fit, bs, bb, options):
    from flowpost.engine.studies.calibrate import PARAMETERS, jackknife

    for f, trs in ((fit.brick_substrate, bs), (fit.brick_brick, bb)):
        if f is None:
            continue
        if len(trs) < 3:
            print(f"\n{f.contact_class}: jackknife skipped ({len(trs)} impacts; it "
                  "needs at least 3)")
            continue
        jk = jackknife(trs, f, dt=args.dt, contact_dt=args.contact_dt,
                       workers=options["workers"], progress=options["progress"],
                       stop=options["stop"])
        print(f"\n{f.contact_class}: leave-one-impact-out refits ({len(trs)})")
        for k in PARAMETERS:
            vals = " ".join(f"{v:.4g}" for v in jk[k])
            print(f"  {k:<4}{vals}   jackknife s.e. {jk['stderr'][k]:.2g} "
                  f"(Jacobian {f.stderr[k]:.2g})")
        if options["stop"]():
            print("  (stopped by Ctrl-C: the refits not made are nan)")
            return


def add_parser(sub) -> None:
    p = sub.add_parser(
        "calibrate", help="fit kn, en2, kt, mu to drop-test trajectories",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=__doc__.split("\n\n", 1)[1])
    p.add_argument("trajectories", nargs="*", metavar="BS_TRAJECTORY",
                   help="brick-substrate impacts (.nc or .csv)")
    p.add_argument("--bb", nargs="+", default=[], metavar="BB_TRAJECTORY",
                   help="brick-brick impacts (.nc or .csv); the target pose from each file's "
                        "target_position/target_orientation attributes or --target")
    p.add_argument("--target", metavar="X,Y,Z[,QW,QX,QY,QZ]",
                   help="pose of the fixed brick of the --bb impacts, m")
    p.add_argument("--initial", metavar="NAME=VALUE", action="append", default=[],
                   help="starting value of kn, en2, kt or mu (default each class's Table 1 row)")
    p.add_argument("--noise", metavar="POSITION_M,ORIENTATION_RAD",
                   help="measurement noise sigmas (default: estimated from the residuals)")
    p.add_argument("--no-search", action="store_true",
                   help="start at --initial instead of a 5 x 5 grid over (en2, mu)")
    p.add_argument("--dt", type=float, default=None,
                   help="time step of the replays in free flight, s (default each file's dt "
                        "attribute, else 1e-5)")
    p.add_argument("--contact-dt", type=float, default=None,
                   help="time step of the replays near the obstacle, s (default 2.5e-7: eq. 1 "
                        "switches at a whole step, which moves a rebound by ~0.3 mm at 1e-5)")
    p.add_argument("--jackknife", action="store_true",
                   help="also refit each class with each impact left out (3 or more impacts) "
                        "and print the spread beside the Jacobian's standard errors")
    p.add_argument("--workers", type=int, default=None,
                   help="processes that run the replays (default: every CPU this process may "
                        "use; 1: all in this one); the numbers do not depend on it")
    p.add_argument("--no-progress", dest="progress", action="store_false",
                   help="no progress on stderr")
    p.set_defaults(handler=_cmd_calibrate)
