"""Case A (Sect. 6) at full size beside the full-size reference: ``case-A.json`` beside this script
(``-o case-A-upright.json`` for the run from the upright box, ``examples/case-A-upright.toml``).

Case A is the reference with the brick-substrate mu* raised from 0.46 to 0.6 on the smooth slope
(``examples/case-A.toml``). The paper compares it with the reference qualitatively (Sect. 6): a
smaller run-out and a thicker deposit, "a large part of the granular mass does not reach the
horizontal plane and remains on the slope"; a dilation "slightly greater than that of the
reference case"; "most of the energy is dissipated by brick-substrate friction, similar to that
in the reference case"; the final deposits "reach the same bulk density". This script puts each
of those beside our two runs::

    flowpost simulate examples/case-A.toml -o case-A.h5 --threads 2
    flowpost analyse case-A.h5 -o case-A.nc --workers 2
    python examples/results/case_a.py case-A.nc case-A.h5 reference.nc reference.h5 \\
        --wall-time S --note TEXT

(``reference.nc`` / ``reference.h5``: the full-size reference run of ``examples/reference.toml``,
whose headline numbers are ``reference.json``; beside the upright case A, the upright reference's,
``reference-upright.json``.)
"""

from __future__ import annotations

import argparse
import json
import pathlib

import numpy as np
import xarray as xr
from reference_full import course

import flowpost
from flowpost.report import report_metrics

HERE = pathlib.Path(__file__).resolve().parent
COMMAND = ("flowpost simulate examples/case-A.toml -o case-A.h5 --threads 2 && "
           "flowpost analyse case-A.h5 -o case-A.nc --workers 2")


def summary(analysis: pathlib.Path, run_file: pathlib.Path) -> dict:
    """The report's metrics, the flow's course, the share of bricks left on the slope (X < 0)
    and the envelope's solid fraction at the last frame."""
    ds = xr.load_dataset(analysis)
    out = {name: value for name, value, _unit, _text in report_metrics(ds)}
    out.update(course(ds))
    out["solid_fraction_final"] = float(ds.solid_fraction.values[-1])
    with flowpost.open_run(run_file) as run:
        x = run.frame(run.n_frames - 1).position[:, 0]
        transition = float(run.scene.get("transition_x", 0.0))
    out["share_left_on_slope"] = float(np.mean(x < transition))
    return out


#: (key, label, scale, unit) of the comparison table
ROWS = (
    ("runout", "runout R", 1.0, "m"),
    ("height", "deposit height H", 1.0, "m"),
    ("share_left_on_slope", "bricks left on the slope (X < 0) at the end", 100.0, "%"),
    ("volume_ratio_max", "V/V0 peak", 1.0, ""),
    ("volume_ratio_final", "V/V0 at the end", 1.0, ""),
    ("solid_fraction_final", "envelope's solid fraction at the end", 1.0, ""),
    ("share_bs_tangential", "BS friction", 100.0, "%"),
    ("share_bb_tangential", "BB friction", 100.0, "%"),
    ("share_bb_normal", "BB collisions", 100.0, "%"),
    ("stop_time", "motion stops", 1.0, "s"),
)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("analysis", help="analysis of the case A run (.nc)")
    ap.add_argument("run", help="the case A run file (.h5)")
    ap.add_argument("reference_analysis", help="analysis of the full-size reference (.nc)")
    ap.add_argument("reference_run", help="the full-size reference run file (.h5)")
    ap.add_argument("--wall-time", type=float, default=None, help="simulation wall time, s")
    ap.add_argument("--note", default="", help="machine, threads and load of the wall time")
    ap.add_argument("--command", default=COMMAND, help="the commands that made the run")
    ap.add_argument("-o", "--output", default=str(HERE / "case-A.json"))
    args = ap.parse_args(argv)
    case = summary(pathlib.Path(args.analysis), pathlib.Path(args.run))
    ref = summary(pathlib.Path(args.reference_analysis), pathlib.Path(args.reference_run))
    case.update(wall_time_simulation_s=args.wall_time, wall_time_note=args.note,
                command=args.command, reference={k: ref.get(k) for k, *_ in ROWS})
    pathlib.Path(args.output).write_text(json.dumps(case, indent=1, default=float) + "\n")
    print("| quantity | reference (mu_BS = 0.46) | case A (mu_BS = 0.6) |")
    print("| --- | --- | --- |")
    for key, label, scale, unit in ROWS:
        def cell(d, key=key, scale=scale, unit=unit):
            v = d.get(key)
            return "-" if v is None else f"{scale * v:.3g} {unit}".rstrip()
        print(f"| {label} | {cell(ref)} | {cell(case)} |")
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
