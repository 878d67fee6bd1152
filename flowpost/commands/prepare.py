"""``flowpost prepare OUT.toml (--state STATE.npz | --lattice) [...]``: prepare (or reuse) a
settled packing of bricks in the release box and write the release scenario
(:func:`flowpost.engine.setup.preparation.prepare_scenario`)."""

from __future__ import annotations


def _cmd_prepare(args) -> int:
    import shlex
    import sys

    from flowpost.engine.setup.preparation import prepare_scenario

    if args.lattice == (args.state is not None):
        raise ValueError("give exactly one of --state STATE.npz and --lattice")
    given = list(args.argv)
    given = given[given.index("prepare") + 1:] if "prepare" in given else given
    command = "flowpost prepare " + " ".join(shlex.quote(a) for a in given)
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    out = prepare_scenario(
        args.output, count=args.count, seed=args.seed, slope_deg=args.slope, name=args.name,
        dt=args.dt, t_max=args.t_max, stop_after=args.stop_after,
        stop_fraction=args.stop_fraction, stop_hold=args.stop_hold, state=args.state,
        lattice=args.lattice, rough=args.rough, overrides=args.set, cache_dir=args.cache,
        header=args.header.replace("\\n", "\n"), progress=progress, command=command,
        placement=args.placement, clearance=args.clearance, release=args.release, box=args.box)
    print(f"wrote {out}")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("prepare", help="settle a packing in the release box, write a scenario",
                       description="Drop and settle bricks in the release box, keep the settled "
                                   "state (with its contact history) in a state file, and write "
                                   "the release scenario TOML (docs/scenarios.md).")
    p.add_argument("output", metavar="OUT.toml", help="scenario file to write")
    p.add_argument("--count", type=int, default=600, help="bricks (default 600)")
    p.add_argument("--seed", type=int, default=0, help="random seed of the packing")
    p.add_argument("--slope", type=float, default=45.0, help="slope angle, degrees")
    # flowpost.engine.setup.release_box.PLACEMENTS and RELEASES, written out: importing the engine would slow
    # every command (tests/flowpost/test_cli_entry_points.py checks that they agree)
    p.add_argument("--placement", choices=("lying", "upright", "above-slope"), default="lying",
                   help="where the box is, its floor's centre 1 m above the horizontal plane: "
                        "lying on the slope, its floor parallel to it (default); upright, "
                        "standing on the slope; or upright with its floor's centre 1 m above "
                        "the slope (a 1 m free fall) (docs/scenarios.md)")
    p.add_argument("--release", choices=("all", "gate", "floor"), default=None,
                   help="the walls removed at t = 0: all five, the floor and the downslope face "
                        "(a gate), or only the floor (default: all lying, the floor upright)")
    p.add_argument("--clearance", type=float, default=None,
                   help="lying: the floor's distance from the slope (its crests) along the "
                        "normal, m (default 0.005); upright: the gap under the floor's upslope "
                        "edge, m (default 0.05)")
    p.add_argument("--box", nargs=3, type=float, default=(0.4, 0.2, 0.6),
                   metavar=("LENGTH", "WIDTH", "HEIGHT"),
                   help="the release box at the paper's 6,300 bricks, m: length along the flow "
                        "(X), width across it (Z), height; scaled to --count (default 0.4 0.2 "
                        "0.6, the 0.6 m side vertical)")
    p.add_argument("--name", default=None, help="scenario name (default: OUT's stem)")
    p.add_argument("--dt", type=float, default=5e-6, help="time step, s")
    p.add_argument("--t-max", type=float, default=3.0, help="end time, s")
    p.add_argument("--stop-after", type=float, default=1.0, help="earliest stop, s")
    p.add_argument("--stop-fraction", type=float, default=1e-3,
                   help="stop when the kinetic energy stays below this fraction of its peak ...")
    p.add_argument("--stop-hold", type=float, default=0.05, help="... for this long, s")
    p.add_argument("--state", default=None, metavar="STATE.npz",
                   help="the packing's state file: made (random drop, settling, rest) unless "
                        "it exists; the scenario names it relative to its own folder")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a key of the written scenario")
    p.add_argument("--lattice", action="store_true",
                   help="use the engine's lattice fill instead of a settled packing")
    p.add_argument("--rough", nargs=2, type=float, metavar=("AMPLITUDE", "WAVELENGTH"),
                   help="replace the smooth slope by an undulating mesh (m)")
    p.add_argument("--cache", default=None, help="cache folder of the low-friction packings")
    p.add_argument("--header", default="", help="comment text for the top of the file")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--progress", dest="progress", action="store_true", default=None,
                   help="show progress bars while a state is made (default: on a terminal)")
    g.add_argument("--no-progress", dest="progress", action="store_false")
    p.set_defaults(handler=_cmd_prepare)
