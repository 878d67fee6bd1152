"""The full-size reference's headline numbers: ``reference.json`` beside this script.

Reads an analysis of the full-size run (``flowpost analyse reference.h5 -o reference.nc``) and
writes the report's metrics (keyed as ``metrics.json`` keys them) with the record of Sect. 6's
claims (:func:`flowpost.validation.claims.comparison_record`: the share left on the slope, the final solid
fraction, the layering's correlation and the per-frame series), the deposit volume in L, the
flow's course (V/V0 and the brick-brick share of the dissipation so far at a few times, the
dissipation by zone, the front's velocity on the plane as figure 5b draws it:
``front_on_plane``), the paper's values beside ours (``flowpost validate``'s rows) and how the
run was made::

    flowpost simulate examples/reference.toml -o reference.h5 --threads 2
    flowpost analyse reference.h5 -o reference.nc --workers 2 --field-times 0.4,0.8,1.2
    python examples/results/reference_full.py reference.nc --wall-time S --note TEXT

(The other readings, ``examples/reference-upright.toml`` and ``reference-above-slope.toml``,
went to ``reference-upright.json`` and ``reference-above-slope.json`` with ``-o``,
``--command`` and ``--release``.)

``--wall-time`` is the simulation's wall time in seconds (the analysis does not carry it; a new
run file does, summed over resumed stretches: its ``wall_s`` attribute,
``flowpost.engine.run.simulate.run_wall_time``),
``--note`` says on what machine and load it was measured. ``--impact RUN STATE H`` adds the
column's "normal impact" share (``fall_height.normal_impact_share``; H the floor centre's height
above the slope: 0.25 m on the slope, 1 m above it).
"""

from __future__ import annotations

import argparse
import json
import pathlib

import xarray as xr

from flowpost.validation.claims import comparison_record
from flowpost.validation.validate import validate

HERE = pathlib.Path(__file__).resolve().parent
COMMAND = ("flowpost simulate examples/reference.toml -o reference.h5 --threads 2 && "
           "flowpost analyse reference.h5 -o reference.nc --workers 2 "
           "--field-times 0.4,0.8,1.2")
RELEASE = ("state packings/state-6300-shallow-seed0.npz (the box 0.4 m along X, 0.6 m across, "
           "0.2 m high), the box lying on the slope (turned by -45 degrees about Z), its floor "
           "parallel to the slope and 5 mm from it, its centre 1 m above the horizontal plane, "
           "all five walls removed at t = 0; envelope on the bricks' outer corners")


#: times (s) at which the envelope's V/V0 and the brick-brick share of the dissipation so far
#: are reported: the flow's course, not only its peak and end
TIMES = (0.1, 0.3, 0.45, 0.5, 0.64, 1.0)
#: zones of the 0.1 m segments by their centre X (m): the slope, around the break, the plane
ZONES = {"slope": (-9.0, -0.2), "break": (-0.2, 0.2), "horizontal": (0.2, 9.0)}


def course(ds: xr.Dataset) -> dict:
    """V/V0 and the brick-brick share of the energy dissipated so far at each of :data:`TIMES`,
    the kinetic energy's peak (J), and each zone's share of all dissipation with the four
    mechanisms' shares within it (from ``segment_dissipation``)."""
    t = ds.time.values
    bb = (ds.dissipated_bb_normal + ds.dissipated_bb_tangential).values
    out = {"volume_ratio_at": {}, "share_bb_so_far_at": {}}
    for when in TIMES:
        i = int(abs(t - when).argmin())
        out["volume_ratio_at"][f"{t[i]:.2f}"] = float(ds.volume_ratio.values[i])
        done = float(ds.dissipated.values[i])
        out["share_bb_so_far_at"][f"{t[i]:.2f}"] = float(bb[i] / done) if done > 0 else None
    out["kinetic_peak_j"] = float(ds.kinetic.max())
    seg = ds.segment_dissipation
    centre = seg.segment.values
    total = float(seg.sum())
    zones = {}
    for name, (lo, hi) in ZONES.items():
        part = seg[(centre > lo) & (centre <= hi)].sum("segment")
        zones[name] = {"share_of_all": float(part.sum()) / total,
                       **{str(k): float(v) / float(part.sum())
                          for k, v in zip(part.mechanism.values, part.values, strict=True)}}
    out["dissipation_by_zone"] = zones
    return out


def front_curve(ds: xr.Dataset, stop: float | None) -> dict:
    """The curves figure 5b draws (:func:`flowpost.fronts.front.front_on_plane` of the per-frame front
    ``x_max_raw``) from the front's arrival at the break to the stop: time (s); ``x`` and
    ``velocity``, the decelerating fit (its main curve: X non-decreasing, velocity
    non-increasing and >= 0); ``x_monotone`` and ``velocity_local``, the non-decreasing fit and
    its local slope over +-``bandwidth_s`` (the thin curve); ``x_raw``, the per-frame front."""
    from flowpost.fronts.front import front_on_plane

    curve = front_on_plane(ds.time.values, ds.x_max_raw.values,
                           float(ds.attrs.get("transition_x", 0.0)), stop_time=stop)

    def listed(name):
        return [round(float(v), 6) for v in curve[name].values]

    return {"time": listed("time"), "x": listed("x_decelerating"),
            "velocity": listed("velocity_decelerating"), "x_monotone": listed("x"),
            "velocity_local": listed("velocity"), "x_raw": listed("x_raw"),
            "bandwidth_s": float(curve.attrs["bandwidth"]),
            "units": {"time": "s", "x": "m from the break in slope", "velocity": "m/s"}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("analysis", help="analysis of the full-size run (.nc)")
    ap.add_argument("--wall-time", type=float, default=None, help="simulation wall time, s")
    ap.add_argument("--note", default="", help="machine, threads and load of the wall time")
    ap.add_argument("-o", "--output", default=str(HERE / "reference.json"))
    ap.add_argument("--command", default=COMMAND, help="the commands that made the run")
    ap.add_argument("--release", default=RELEASE, help="how the bricks were released")
    ap.add_argument("--impact", nargs=3, metavar=("RUN.h5", "STATE.npz", "H"), default=None,
                    help="also write the column's normal impact (fall_height.py): the run file, "
                         "its state file and the floor centre's height above the slope, m")
    args = ap.parse_args(argv)
    ds = xr.load_dataset(args.analysis)
    # The report's metrics plus what Sect. 6's claims read (the share left on the slope, the
    # final solid fraction, the layering's correlation and the per-frame series), as cases.py
    # writes them for cases A and B.
    out = comparison_record(ds)
    series = out.pop("series")
    if out.get("volume_final") is not None:
        out["deposit_volume_l"] = 1000.0 * out["volume_final"]
    out["engine_version"] = ds.attrs.get("flowpost_version")
    out["wall_time_simulation_s"] = args.wall_time
    out["wall_time_note"] = args.note
    out["command"] = args.command
    out["release"] = args.release
    out.update(course(ds))
    out["front_on_plane"] = front_curve(ds, out.get("stop_time"))
    if args.impact:
        from fall_height import normal_impact_share

        import flowpost

        run_file, state, h = args.impact
        with flowpost.open_run(run_file) as run:
            out["normal_impact_share"] = normal_impact_share(pathlib.Path(state), float(h), run,
                                                             pathlib.Path(args.analysis))
    out["paper"] = [r.as_dict() for r in validate(ds)]
    out["series"] = series
    pathlib.Path(args.output).write_text(json.dumps(out, indent=1, default=float) + "\n")
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
