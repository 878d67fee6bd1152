"""The fall height as a controlled variable (docs/validation.md, "What the 1 m fall costs").

Runs reference-small from its upright box with the floor's centre h metres vertically above the
slope at X = -0.6 m, for each h and each packing asked for; nothing else changes (the same
state, Table 1, the same slope). h = 1 m is the earlier examples' release, so its runs are the
"floor-vertical" runs of ``readings_small.py`` and are reused from the same WORKDIR. Writes
``fall-height-small.json`` beside this script and the Markdown table (mean +- sd over the
packings) to stdout::

    python examples/results/fall_height.py WORKDIR --seeds 0 1 2 --heights 0.1 0.25 0.5 1.0

``--floor-y Y`` moves the box along X so that its floor's centre is Y above the horizontal
plane as well as h above the slope (the fifth reading of docs/scenarios.md: ``--heights 0.15
--floor-y 1.0``); ``--open-box`` removes the box's side walls at t = 0 with its floor; ``--json``
names the file written.

The reduced box is 0.183 m long along X, so at h = 0.1 m the floor's downslope edge is 9 mm
above the slope: the lowest release the upright box allows. "Normal impact" is the kinetic
energy normal to the slope that the bricks, each falling freely from its place in the packing
onto a still slope, would bring: the sum of m g d cos^2(theta), d = h + y + x tan(theta) the
vertical fall to the slope of a brick whose centre is x along X and y above the floor's centre
at t = 0, as a share of the energy the run released by its end. It is what the landing must
destroy or turn before any flow down the slope.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib

import numpy as np
import xarray as xr
from readings_small import HERE, KEYS, _stats, packing, reading

import flowpost
from flowpost.engine.dem.saved_state import read_state

SLOPE = math.radians(45.0)
X_FLOOR = -0.6  # the floor centre's X, m; the slope's surface there is at y = 0.6 m
WALLS = ("box_floor", "box_back", "box_front", "box_left", "box_right")


def remove_at_start(walls) -> list[str]:
    """``flowpost simulate`` arguments that remove the state's ``walls`` at t = 0."""
    return ["--set", "bricks.state.remove_at={" + ", ".join(f"{w} = 0.0" for w in walls) + "}"]


def normal_impact_share(state: pathlib.Path, h: float, run, nc: pathlib.Path) -> float:
    """m g (fall to the slope) cos^2(theta), summed over bricks, over the energy released
    (``run`` open, ``nc`` its analysis)."""
    p = read_state(state).position  # floor centre at the origin
    # vertical distance from each brick's centre to the slope below it
    fall = h + p[:, 1] + p[:, 0] * math.tan(SLOPE)
    with xr.open_dataset(nc) as ds:
        released = float(ds.potential[0] - ds.potential[-1])  # J, by the run's end
    mass = np.asarray(run.mass, float)  # kg, per brick
    impact = float(np.sum(mass * 9.81 * np.clip(fall, 0.0, None))) * math.cos(SLOPE) ** 2
    return impact / released


def left_upslope(run, x_floor: float) -> float:
    """Share of the bricks whose centre is less than 0.2 m downslope of the floor's centre (in X)
    in the last frame.

    The box spans the floor's X +- 0.09 m; a brick there at the end is held in the box (its
    walls stay, and a low box is a hopper over the slope) or on the slope under it, not flowed.
    """
    x = run.frame(run.n_frames - 1).position[:, 0]
    return float(np.mean(x < x_floor + 0.2))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("work", help="folder for the runs (the readings' folder, to reuse h = 1)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0], help="packing seeds")
    ap.add_argument("--heights", type=float, nargs="+", default=[0.1, 0.25, 0.5, 1.0],
                    help="floor centre's height above the slope, m")
    ap.add_argument("--floor-y", type=float, default=None,
                    help="place the floor centre this high above the horizontal plane (m), "
                         "moving the box along X, instead of keeping it at X = -0.6 m")
    ap.add_argument("--open-box", action="store_true",
                    help="remove the box's side walls at t = 0 with its floor (the walls' part)")
    ap.add_argument("--json", default="fall-height-small.json",
                    help="file written beside this script")
    args = ap.parse_args(argv)
    work = pathlib.Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    rows = []
    for h in args.heights:
        for seed in args.seeds:
            scenario, state = packing(work, seed)
            if args.floor_y is None:
                x_floor, y_floor = X_FLOOR, 0.6 + h
                name = "floor-vertical" if h == 1.0 else f"fall-{h:g}"
            else:
                # the slope's surface is y = -x tan(theta): the floor centre h above it at y
                x_floor, y_floor = -(args.floor_y - h) / math.tan(SLOPE), args.floor_y
                name = f"floor-{args.floor_y:g}-fall-{h:g}"
            extra = []
            if args.open_box:
                name += "-open"
                extra = remove_at_start(WALLS)
            name = f"{name}-seed{seed}" if seed else name
            row = reading(work, name, 0.0, [round(x_floor, 5), round(y_floor, 5), 0.0],
                          scenario, state, extra)
            with flowpost.open_run(work / f"{name}.h5") as run:
                row["normal_impact_share"] = normal_impact_share(state, h, run,
                                                                 work / f"{name}.nc")
                row["share_left_upslope"] = left_upslope(run, x_floor)
            rows.append(dict(height=h, seed=seed, **row))
            print(f"h = {h} m, packing {seed}: " + ", ".join(
                f"{k} {v:.3g}" for k, v in row.items() if v is not None), flush=True)
    (HERE / args.json).write_text(json.dumps(rows, indent=1) + "\n")
    keys = ("volume_ratio_max", "volume_ratio_max_time", "volume_ratio_final",
            "front_arrival_time", "share_bs_tangential", "share_bs_normal",
            "share_bb_tangential", "share_bb_normal", "share_below_box",
            "share_bs_tangential_away", "normal_impact_share", "share_left_upslope")

    def cell(h, k):
        mean, sd = _stats([r[k] for r in rows if r["height"] == h])
        if mean is None:
            return "-"
        scale, unit, d = (100, " %", 1) if k.startswith(("share", "normal")) else (1, "", 2)
        return f"{scale * mean:.{d}f}" + (f" +- {scale * sd:.{d}f}" if sd else "") + unit

    where = ("floor centre above the slope" if args.floor_y is None else
             f"floor centre above the slope, {args.floor_y:g} m above the horizontal plane")
    print(f"\n| {where} | V/V0 peak | its time, s | final V/V0 | front at "
          "X = 0, s | BS fric. | BS coll. | BB fric. | BB coll. | below the box | BS fric. "
          "away from the break | normal impact | left upslope |")
    print("| --- |" + " --- |" * len(keys))
    print("| paper | 1.9 | 0.64 | 1.4 | 0.64 | 66.2 % | small | 24.2 % | small | | "
          "about 90 % | | |")
    for h in args.heights:
        print(f"| {h:g} m | " + " | ".join(cell(h, k) for k in keys) + " |")
    assert set(KEYS) <= set(rows[0]), "validate's keys changed"


if __name__ == "__main__":
    main()
