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
"""

from __future__ import annotations

import argparse
import pathlib

#: CSV columns of a trajectory (one row per frame; a missing frame is a missing row).
CSV_COLUMNS = ("time", "x", "y", "z", "qw", "qx", "qy", "qz")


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
    from flowpost.engine.calibrate import calibrate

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
    options = {"dt": args.dt, "noise": noise, "search": not args.no_search}
    if args.contact_dt is not None:
        options["contact_dt"] = args.contact_dt
    fit = calibrate(bs, bb, initial=initial or None, **options)
    print(fit)
    if args.jackknife:
        from flowpost.engine.calibrate import PARAMETERS, jackknife

        for f, trs in ((fit.brick_substrate, bs), (fit.brick_brick, bb)):
            if f is None:
                continue
            if len(trs) < 3:
                print(f"\n{f.contact_class}: jackknife skipped ({len(trs)} impacts; it "
                      "needs at least 3)")
                continue
            jk = jackknife(trs, f, dt=args.dt,
                           **({"contact_dt": args.contact_dt} if args.contact_dt else {}))
            print(f"\n{f.contact_class}: leave-one-impact-out refits ({len(trs)})")
            for k in PARAMETERS:
                vals = " ".join(f"{v:.4g}" for v in jk[k])
                print(f"  {k:<4}{vals}   jackknife s.e. {jk['stderr'][k]:.2g} "
                      f"(Jacobian {f.stderr[k]:.2g})")
    print("\nTable 1 rows (95 % intervals):")
    print(fit.table())
    print("as scenario overrides:")
    for f in (fit.brick_substrate, fit.brick_brick):
        if f is not None:
            for k in ("kn", "en2", "kt", "mu"):
                print(f"  --set contact.{f.contact_class}.{k}={f.params[k]:.5g}")
    return 0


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
    p.set_defaults(handler=_cmd_calibrate)
