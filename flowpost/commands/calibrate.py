"""``flowpost calibrate TRAJECTORY.nc ... [--contact brick_substrate]``: identify the contact
parameters from single-brick trajectories (paper Sect. 3.2)."""

from __future__ import annotations

import pathlib


def _cmd_calibrate(args) -> int:
    import xarray as xr

    from engine.calibrate import calibrate

    trajectories = []
    for name in args.trajectories:
        path = pathlib.Path(name)
        if not path.exists():
            raise FileNotFoundError(f"trajectory file {path} does not exist")
        try:
            trajectories.append(xr.load_dataset(path))
        except (OSError, ValueError) as exc:
            raise ValueError(f"{path} is not a NetCDF trajectory ({exc})") from None
    initial = {}
    for item in args.initial:
        key, _, value = item.partition("=")
        try:
            initial[key.strip()] = float(value)
        except ValueError:
            raise ValueError(f"--initial {item!r}; expected NAME=NUMBER") from None
    fit = calibrate(trajectories, initial=initial or None, dt=args.dt)
    print(f"{args.contact}: {len(trajectories)} trajectories, {fit.n_residuals} residuals, "
          f"{'converged' if fit.success else 'not converged: ' + fit.message}")
    print(fit)
    print("as scenario overrides:")
    for k in ("kn", "en2", "kt", "mu"):
        print(f"  --set contact.{args.contact}.{k}={fit.params[k]:.5g}")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("calibrate", help="fit kn, en2, kt, mu to drop-test trajectories",
                       description="Least-squares identification of the contact law's four "
                                   "parameters from single-brick trajectories (NetCDF, as "
                                   "engine.drop_test writes them: time, position, orientation, "
                                   "velocity, angular_velocity), several impacts fitted together; "
                                   "each is replayed from its first sample on the plane y = 0.")
    p.add_argument("trajectories", nargs="+", metavar="TRAJECTORY.nc")
    p.add_argument("--contact", choices=("brick_substrate", "brick_brick"),
                   default="brick_substrate",
                   help="contact class the impacts measure (names the printed overrides)")
    p.add_argument("--initial", metavar="NAME=VALUE", action="append", default=[],
                   help="starting value of kn, en2, kt or mu (default Table 1 brick-substrate)")
    p.add_argument("--dt", type=float, default=None,
                   help="time step of the replays, s (default each file's dt attribute)")
    p.set_defaults(handler=_cmd_calibrate)
