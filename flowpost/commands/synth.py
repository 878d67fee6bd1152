"""``flowpost synth OUT.h5 [--frames 20] [--particles 200] [--seed 0]``: write a synthetic run
file (:func:`flowpost.data.make_run_file`), to try the other commands on."""

from __future__ import annotations


def _cmd_synth(args) -> int:
    from flowpost.data import make_run_file

    try:
        path = make_run_file(args.output, n_frames=args.frames, n_particles=args.particles,
                             seed=args.seed, overwrite=args.overwrite)
    except FileExistsError:
        # the library says "pass overwrite=True": here the flag is what to pass
        raise FileExistsError(f"{args.output} exists; pass --overwrite to replace it") from None
    print(f"wrote {path}")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("synth", help="write a synthetic run file",
                       description="Write a seeded synthetic flowpost run file: a block of "
                                   "bricks moving along +X and coming to rest, with exact "
                                   "energies (flowpost.data.make_run_file).")
    p.add_argument("output", metavar="OUT.h5", help="run file to write")
    p.add_argument("--frames", type=int, default=20, help="frames (default 20)")
    p.add_argument("--particles", type=int, default=200, help="bricks (default 200)")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--overwrite", action="store_true", help="replace OUT.h5 if it exists")
    p.set_defaults(handler=_cmd_synth)
