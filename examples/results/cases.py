"""The headline numbers of a full-size run of Sect. 6 (case A, case B): ``case-A.json`` or
``case-B.json`` beside this script, keyed as ``reference.json`` is, with the record that
``flowpost validate --section 6`` reads (:func:`flowpost.validation.claims.comparison_record`: the share
left on the slope, the final solid fraction, the layering's rank correlation and the per-frame
series of V/V0, the solid fraction, the energies, the shares so far, the angular speeds and the
vertical velocity gradient)::

    flowpost simulate examples/case-A.toml -o case-A.h5 --threads 2
    flowpost analyse case-A.h5 -o case-A.nc --workers 2 --field-times 0.4,0.8,1.2,1.6
    python examples/results/cases.py case-A.nc --wall-time S --note TEXT

and the same with ``case-B``. ``--wall-time`` is the simulation's wall time in seconds (the
analysis does not carry it; a new run file's ``wall_s`` attribute does, summed over resumed
stretches), ``--note`` says on what machine and load it was measured. The table
of the section's claims is then rebuilt from the committed files alone::

    flowpost validate --section 6 examples/results/reference.json \\
        examples/results/case-A.json examples/results/case-B.json
"""

from __future__ import annotations

import argparse
import json
import pathlib

import xarray as xr
from reference_full import course, front_curve

from flowpost.validation.claims import comparison_record

HERE = pathlib.Path(__file__).resolve().parent


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("analysis", help="analysis of the full-size run (.nc)")
    ap.add_argument("--name", default=None,
                    help="the case (default: the scenario's name, e.g. case-A)")
    ap.add_argument("--wall-time", type=float, default=None, help="simulation wall time, s")
    ap.add_argument("--note", default="", help="machine, threads and load of the wall time")
    ap.add_argument("--command", default=None, help="the commands that made the run")
    ap.add_argument("-o", "--output", default=None, help="default: <name>.json beside this")
    args = ap.parse_args(argv)
    ds = xr.load_dataset(args.analysis)
    import tomllib

    scenario = tomllib.loads(ds.attrs.get("scenario", "") or "")
    name = args.name or scenario.get("name") or pathlib.Path(args.analysis).stem
    out = comparison_record(ds)
    series = out.pop("series")
    if out.get("volume_final") is not None:
        out["deposit_volume_l"] = 1000.0 * out["volume_final"]
    out["engine_version"] = ds.attrs.get("flowpost_version")
    out["wall_time_simulation_s"] = args.wall_time
    out["wall_time_note"] = args.note
    out["command"] = args.command or (
        f"flowpost simulate examples/{name}.toml -o {name}.h5 --threads 2 && "
        f"flowpost analyse {name}.h5 -o {name}.nc --workers 2 --field-times 0.4,0.8,1.2,1.6")
    out["release"] = scenario.get("bricks", {}).get("state", {}).get("file")
    out.update(course(ds))
    out["front_on_plane"] = front_curve(ds, out.get("stop_time"))
    out["series"] = series
    output = pathlib.Path(args.output or HERE / f"{name}.json")
    output.write_text(json.dumps(out, indent=1, default=float) + "\n")
    print(f"wrote {output}")


if __name__ == "__main__":
    main()
