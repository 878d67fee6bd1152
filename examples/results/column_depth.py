"""The column's depth as a controlled variable at full size (docs/validation.md).

Writes, into WORKDIR, the full-size reference's settled packing cut to its lower part (the
bricks whose centres are lowest in the box, ``--fraction`` of them, with the contact history
among them: ``flowpost.engine.State.subset``) and a copy of ``examples/reference-upright.toml``
that releases it.
Nothing else changes: the same box on the slope, the same place, Table 1, the stop rule. The
cut packing relaxes elastically at the first steps, as under a removed load, while the floor
opens. Then run, analyse and collect as for the full run::

    python examples/results/column_depth.py WORKDIR --fraction 0.5
    flowpost simulate WORKDIR/reference-depth-0.5.toml -o WORKDIR/depth-0.5.h5 --threads 2
    flowpost analyse WORKDIR/depth-0.5.h5 -o WORKDIR/depth-0.5.nc --workers 2
    python examples/results/reference_full.py WORKDIR/depth-0.5.nc -o depth-0.5.json \\
        --impact WORKDIR/depth-0.5.h5 WORKDIR/state-6300-seed0-depth-0.5.npz 0.25 ...

(``H = 0.25`` m: the floor centre's height above the slope, as in the full run.)
"""

from __future__ import annotations

import argparse
import pathlib
from dataclasses import replace

import numpy as np

from flowpost.engine.dem.saved_state import read_state, write_state

HERE = pathlib.Path(__file__).resolve().parent
EXAMPLES = HERE.parent
STATE = "packings/state-6300-seed0.npz"


def lower_part(state, fraction: float):
    """The ``fraction`` of the bricks lowest in the box (by centre height), as a state."""
    if not 0.0 < fraction <= 1.0:
        raise SystemExit(f"--fraction is {fraction}; expected a share in (0, 1]")
    n = int(round(fraction * state.n_bricks))
    order = np.argsort(state.position[:, 1], kind="stable")
    return state.subset(order[:n])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("workdir", type=pathlib.Path)
    ap.add_argument("--fraction", type=float, default=0.5,
                    help="share of the bricks kept, the lowest first (default 0.5)")
    args = ap.parse_args(argv)
    tag = f"depth-{args.fraction:g}"
    full = read_state(EXAMPLES / STATE)
    part = lower_part(full, args.fraction)
    # the fill's top falls by as much as its highest brick centre; the bulk solid fraction
    # (which gives the nominal volume) is kept: the lower part of one packing
    cut = float(full.position[:, 1].max() - part.position[:, 1].max())
    meta = {**part.meta, "count": part.n_bricks, "cut_from": STATE,
            "cut_fraction": args.fraction,
            "fill_height": float(part.meta.get("fill_height", np.nan)) - cut}
    name = f"state-6300-seed0-{tag}.npz"
    args.workdir.mkdir(parents=True, exist_ok=True)
    write_state(replace(part, meta=meta), args.workdir / name)
    toml = (EXAMPLES / "reference-upright.toml").read_text()
    if f'file = "{STATE}"' not in toml or 'name = "reference-upright"' not in toml:
        raise SystemExit("examples/reference-upright.toml no longer names its state and itself as "
                         "this script expects")
    toml = toml.replace(f'file = "{STATE}"', f'file = "{name}"')
    toml = toml.replace('name = "reference-upright"', f'name = "reference-{tag}"')
    header = (f"# The full-size reference with only the lowest {args.fraction:g} of its bricks "
              f"({part.n_bricks}), written by examples/results/column_depth.py.\n")
    (args.workdir / f"reference-{tag}.toml").write_text(header + toml)
    top = float(part.position[:, 1].max() - full.position[:, 1].min())
    print(f"{part.n_bricks} bricks, {len(part.pairs)} touching pairs, top centre {top:.3f} m "
          f"above the lowest; wrote {args.workdir / name} and reference-{tag}.toml")


if __name__ == "__main__":
    main()
