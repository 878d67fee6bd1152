"""Readings of the release at reduced scale (docs/scenarios.md, "Readings of the release").

Runs reference-small-upright from its state placed four ways, for each packing asked for, analyses
each run, and writes ``readings-small.json`` beside this script and the Markdown table (the
mean and, with several packings, the standard deviation over them) to stdout::

    python examples/results/readings_small.py WORKDIR                 # packing seed 0 only
    python examples/results/readings_small.py WORKDIR --seeds 0 1 2   # three packings

Packing 0 is the examples' (``packings/state-600-seed0.npz``); another seed's packing is made
in WORKDIR with ``flowpost prepare`` and the settings of ``examples/make_scenarios.sh`` (a few
minutes each). A run takes about 2-3 minutes here. The first reading is the earlier examples'
placement (``reference-small-above-slope.toml``); "centre of mass 1 m above" uses each packing's
own centre-of-mass height. Every
figure but "below the box" is ``flowpost validate --json``'s; "below the box" is the share of
all dissipation in the 0.1 m segments that overlap the bricks' X range at t = 0.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess

import numpy as np
import xarray as xr

import flowpost
from flowpost.engine.dem.saved_state import read_state
from flowpost.run_metrics import report_metrics

HERE = pathlib.Path(__file__).resolve().parent
SCENARIO = HERE.parent / "reference-small-upright.toml"
#: name: (label, rotate_deg about Z, translate of the floor centre, m; None: from the packing)
READINGS = {
    "floor-vertical": ("upright, floor 1 m above the slope vertically (the earlier examples)", 0.0,
                       [-0.6, 1.6, 0.0]),
    "cm-vertical": ("upright, centre of mass 1 m above the slope vertically", 0.0, None),
    "floor-normal": ("upright, floor 1 m from the slope along its normal", 0.0,
                     [-0.6, 2.01421, 0.0]),
    "tilted": ("floor parallel to the slope, 1 m from it along the normal", -45.0,
               [-0.29289, 1.70711, 0.0]),
}
SMALL = ["--count", "600", "--dt", "2e-5", "--t-max", "1.5", "--stop-after", "1.0",
         "--slope", "45", "--placement", "upright"]
BUDGET = ("n_particles", "dissipated_final", "travel_angle_deg", "x_cm", "share_box_normal",
          "share_box_tangential")
KEYS = ("volume_ratio_max", "volume_ratio_max_time", "volume_ratio_final", "front_arrival_time",
        "stop_time", "share_bs_tangential", "share_bb_tangential", "share_bs_tangential_away")


def packing(work: pathlib.Path, seed: int) -> tuple[pathlib.Path, pathlib.Path]:
    """The scenario and state file of packing ``seed`` (0: the examples'; others made here)."""
    if seed == 0:
        return SCENARIO, HERE.parent / "packings" / "state-600-seed0.npz"
    scenario = work / f"reference-small-seed{seed}.toml"
    state = work / "packings" / f"state-600-seed{seed}.npz"
    if not scenario.exists():
        subprocess.run(["flowpost", "prepare", str(scenario), *SMALL, "--seed", str(seed),
                        "--cache", str(work / "packings"), "--state", str(state),
                        "--no-progress"], check=True)
    return scenario, state


def reading(work: pathlib.Path, name: str, deg: float, translate, scenario, state,
            extra=()) -> dict:
    run, nc = work / f"{name}.h5", work / f"{name}.nc"
    if translate is None:
        # The centre of mass 1 m above the slope at X = -0.6 m (the slope's y there is 0.6 m);
        # the state's frame has the box floor's centre at its origin.
        translate = [-0.6, round(1.6 - float(read_state(state).position[:, 1].mean()), 5), 0.0]
    done = run.with_name(run.name + ".done")  # written once the run has reached its end
    if not done.exists():
        # An interrupted run continues from its checkpoint; one without a checkpoint restarts.
        again = (["--resume"] if (run.exists() and run.with_name(run.name + ".checkpoint.npz")
                                  .exists()) else ["--force"])
        subprocess.run(["flowpost", "simulate", str(scenario), "-o", str(run), "--threads", "1",
                        "--no-progress", "--set", "bricks.state.rotate_axis=[0.0, 0.0, 1.0]",
                        "--set", f"bricks.state.rotate_deg={deg}", "--set",
                        f"bricks.state.translate={translate}", "--set", f"name={name}", *extra,
                        *again],
                       check=True)
        done.write_text("complete\n")
        nc.unlink(missing_ok=True)
    if not nc.exists():
        subprocess.run(["flowpost", "analyse", str(run), "-o", str(nc)], check=True)
    v = json.loads(subprocess.run(["flowpost", "validate", str(nc), "--json"], check=True,
                                  capture_output=True, text=True).stdout)
    out = {r["key"]: r["ours"] for r in v["rows"] if r["key"] in KEYS}
    ds = xr.open_dataset(nc)
    # the energy budget's inputs (energy_per_brick.py): the total dissipated, the count and
    # the deposit's travel angle
    metrics = {key: value for key, value, *_ in report_metrics(ds)}
    out.update({k: metrics.get(k) for k in BUDGET})
    for k in ("share_bs_normal", "share_bb_normal"):
        out[k] = float(ds[k])
    seg = ds.segment_dissipation
    c = seg.segment.values
    w = c[1] - c[0]
    with flowpost.open_run(run) as r:
        x0 = r.frame(0).position[:, 0]
    below = (c + w / 2 > x0.min()) & (c - w / 2 < x0.max())
    out["share_below_box"] = float(seg[below].sum() / seg.sum())
    return out


def _stats(values):
    v = [x for x in values if x is not None]
    if not v:
        return None, None
    return float(np.mean(v)), (float(np.std(v, ddof=1)) if len(v) > 1 else None)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("work", help="folder for the runs and analyses (reused when present)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0], help="packing seeds")
    args = ap.parse_args(argv)
    work = pathlib.Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    rows = []
    for seed in args.seeds:
        scenario, state = packing(work, seed)
        for name, (label, deg, tr) in READINGS.items():
            rows.append(dict(reading=label, seed=seed,
                             **reading(work, f"{name}-seed{seed}" if seed else name, deg, tr,
                                       scenario, state)))
    (HERE / "readings-small.json").write_text(json.dumps(rows, indent=1) + "\n")
    keys = ("volume_ratio_max", "volume_ratio_max_time", "volume_ratio_final",
            "front_arrival_time", "stop_time", "share_bs_tangential", "share_bs_normal",
            "share_bb_tangential", "share_bb_normal", "share_below_box",
            "share_bs_tangential_away")
    percent = {k for k in keys if k.startswith("share")}

    def cell(label, k):
        mean, sd = _stats([r[k] for r in rows if r["reading"] == label])
        if mean is None:
            return "-"
        scale, unit, d = (100, " %", 1) if k in percent else (1, "", 2)
        text = f"{scale * mean:.{d}f}"
        if sd is not None:
            text += f" +- {scale * sd:.{d}f}"
        return text + unit

    n = len(args.seeds)
    print(f"Mean over {n} packing{'s' if n > 1 else ''} (seeds {', '.join(map(str, args.seeds))})"
          + (", +- one standard deviation" if n > 1 else "") + "; a stop time is the mean of "
          "the runs that stopped.\n")
    print("| reading | V/V0 peak | its time, s | final V/V0 | front at X = 0, s | stop, s | "
          "BS fric. | BS coll. | BB fric. | BB coll. | below the box | BS fric. away from the "
          "break |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    print("| paper | 1.9 | 0.64 | 1.4 | 0.64 | about 1.4 | 66.2 % | small | 24.2 % | small | | "
          "about 90 % |")
    for label, *_ in READINGS.values():
        stopped = sum(r["stop_time"] is not None for r in rows if r["reading"] == label)
        print(f"| {label} | " + " | ".join(
            cell(label, k) + (f" ({stopped} of {n})" if k == "stop_time" and n > 1 else "")
            for k in keys) + " |")


if __name__ == "__main__":
    main()
