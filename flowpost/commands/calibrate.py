"""``flowpost calibrate [BS.nc|BS.csv ...] [--bb BB.nc ...]``: identify the contact parameters
of Table 1 from single-brick impact trajectories (paper Sect. 3.2)."""

from __future__ import annotations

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
    from engine.calibrate import calibrate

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
    fit = calibrate(bs, bb, initial=initial or None, dt=args.dt, noise=noise,
                    search=not args.no_search)
    print(fit)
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
        description="Least-squares identification of the contact law's four parameters from "
                    "single-brick impacts (paper Sect. 3.2): brick-substrate impacts on the "
                    "plane y = 0 (positional files) and brick-brick impacts on a fixed brick "
                    "(--bb). A trajectory is NetCDF (time, position (time, 3) m, orientation "
                    "(time, 4) w,x,y,z; or markers (time, K, 3) + marker_body (K, 3)) or CSV "
                    "with columns time,x,y,z,qw,qx,qy,qz (s, m, unit quaternion body -> lab). "
                    "Time stamps lie on a frame grid; at least 2 frames precede the impact. "
                    "The initial state of each impact is fitted with the parameters.")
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
                   help="time step of the replays, s (default each file's dt attribute)")
    p.set_defaults(handler=_cmd_calibrate)
