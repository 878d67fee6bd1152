"""Readings of the release at reduced scale (docs/scenarios.md, "Readings of the release").

Runs reference-small from its state placed four ways, analyses each run, and writes
``readings-small.json`` beside this script and the Markdown table to stdout::

    python examples/results/readings_small.py WORKDIR            # about 3 minutes a run here

The first reading is the examples' own placement. Every figure but "below the box" is
``flowpost validate --json``'s; "below the box" is the share of all dissipation in the 0.1 m
segments that overlap the bricks' X range at t = 0.
"""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

import xarray as xr

import flowpost

HERE = pathlib.Path(__file__).resolve().parent
SCENARIO = HERE.parent / "reference-small.toml"
#: name: (label, rotate_deg about Z, translate of the floor centre, m)
READINGS = {
    "floor-vertical": ("upright, floor 1 m above the slope vertically (the examples)", 0.0,
                       [-0.6, 1.6, 0.0]),
    "cm-vertical": ("upright, centre of mass 1 m above the slope vertically", 0.0,
                    [-0.6, 1.49659, 0.0]),
    "floor-normal": ("upright, floor 1 m from the slope along its normal", 0.0,
                     [-0.6, 2.01421, 0.0]),
    "tilted": ("floor parallel to the slope, 1 m from it along the normal", -45.0,
               [-0.29289, 1.70711, 0.0]),
}
KEYS = ("volume_ratio_max", "volume_ratio_max_time", "volume_ratio_final", "front_arrival_time",
        "stop_time", "share_bs_tangential", "share_bb_tangential", "share_bs_tangential_away")


def reading(work: pathlib.Path, name: str, deg: float, translate) -> dict:
    run, nc = work / f"{name}.h5", work / f"{name}.nc"
    if not run.exists():
        subprocess.run(["flowpost", "simulate", str(SCENARIO), "-o", str(run), "--threads", "1",
                        "--no-progress", "--set", "bricks.state.rotate_axis=[0.0, 0.0, 1.0]",
                        "--set", f"bricks.state.rotate_deg={deg}", "--set",
                        f"bricks.state.translate={translate}", "--set", f"name={name}"],
                       check=True)
    if not nc.exists():
        subprocess.run(["flowpost", "analyse", str(run), "-o", str(nc)], check=True)
    v = json.loads(subprocess.run(["flowpost", "validate", str(nc), "--json"], check=True,
                                  capture_output=True, text=True).stdout)
    out = {r["key"]: r["ours"] for r in v["rows"] if r["key"] in KEYS}
    ds = xr.open_dataset(nc)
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


def main(work):
    work = pathlib.Path(work)
    work.mkdir(parents=True, exist_ok=True)
    rows = [dict(reading=label, **reading(work, name, deg, tr))
            for name, (label, deg, tr) in READINGS.items()]
    (HERE / "readings-small.json").write_text(json.dumps(rows, indent=1) + "\n")

    def f(x, d=2):
        return "-" if x is None else f"{x:.{d}f}"

    def p(r, k):
        return "-" if r[k] is None else f"{100 * r[k]:.1f} %"

    print("| reading | V/V0 peak (time) | final V/V0 | front at X = 0 | stop | BS fric. | "
          "BS coll. | BB fric. | BB coll. | below the box | BS fric. away from the break |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    print("| paper | 1.9 (0.64 s) | 1.4 | 0.64 s | about 1.4 s | 66.2 % | small | 24.2 % | small "
          "| | about 90 % |")
    for r in rows:
        print(f"| {r['reading']} | {f(r['volume_ratio_max'])} ({f(r['volume_ratio_max_time'])} s)"
              f" | {f(r['volume_ratio_final'])} | {f(r['front_arrival_time'])} s | "
              f"{f(r['stop_time'])} s | {p(r, 'share_bs_tangential')} | {p(r, 'share_bs_normal')} | "
              f"{p(r, 'share_bb_tangential')} | {p(r, 'share_bb_normal')} | "
              f"{p(r, 'share_below_box')} | {p(r, 'share_bs_tangential_away')} |")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit("usage: python examples/results/readings_small.py WORKDIR")
    main(sys.argv[1])
