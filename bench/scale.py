"""Each stage of ``flowpost analyse`` at 10^4, 10^5 (and 10^6) particles: time, peak memory and
the exponent of their growth, with scipy's Qhull Delaunay, OVITO's alpha shape and freud's Voronoi
cells of the same clouds as the reference peers.

Usage::

    python bench/scale.py [--sizes 10000,100000] [--million] [--kinds bricks,spheres]
                          [--frames 3] [--stages eviction,envelope,...] [--json OUT.json]

For each kind and size a synthetic run is written in a temporary folder: bricks by
:func:`flowpost.data.make_run_file` (a 0.2 x 0.1 x 0.2 m block of randomly oriented bricks,
denser as N grows), spheres of 5 mm by :func:`flowpost.data.make_sphere_run` (1 % of them leave
the domain mid-run). Each stage then runs in a fresh Python process, first on a run of 300
particles (Numba's kernels load or compile there, untimed), then on the large run: wall time
(``time.perf_counter``) and the peak resident memory the stage adds (``VmHWM`` of
``/proc/self/status``, its high-water mark reset just before the stage, minus the resident memory
it starts from; what the run's arrays take before the stage is not counted). The exponent is the
least-squares slope of log time (and log memory) against log N over the sizes. ``analyse`` is
the whole ``flowpost.analyse(run, workers=1, field_times=[])`` (``--fields 0``), its ``peak``
the process's whole peak resident memory.

Stages, on the last frame unless said (``--stages`` picks some):

- ``read``: ``run.frame(-1)`` and ``run.corners(-1)``;
- ``eviction``: :func:`flowpost.evict_isolated` (A1);
- ``envelope``: :func:`flowpost.alpha_shape` of the kept particles' corners (A2);
- ``qhull``: ``scipy.spatial.Delaunay`` of the same corners, the peer;
- ``ovito_surface``: OVITO's ``ConstructSurfaceModifier`` (method ``AlphaShape``, probe
  ``radius`` = alpha, ``smoothing_level`` 0, regions identified) of the same corners, the
  envelope's peer: its time, and beside it the enclosed volume (the attribute
  ``ConstructSurfaceMesh.filled_volume``) and its relative difference from the ``envelope``'s
  volume. The cloud is handed to OVITO in millimetres (coordinates and radius x 1000, the volume
  back x 1e-9): OVITO misjudges the volumes of metre-scale clouds at small radii;
- ``deposit``: :func:`flowpost.deposit.run_deposit_metrics` (first and last frames);
- ``energies`` and ``slope_flow``: :func:`flowpost.energy.frame_energies`,
  :func:`flowpost.slope_flow.slope_flow`;
- ``fronts``: x-density, its 2-D LOWESS and the particle front over every frame (the kept masks
  made beforehand, untimed);
- ``layering``: :func:`flowpost.layering.layering_correlation`;
- ``fields``: the symmetry-plane maps of one frame
  (:func:`flowpost.analysis.frame_analysis.plane_fields`: the solid fraction of the particles
  the maps read, then the interpolation);
- ``fraction``: :func:`flowpost.solid_fraction` of every particle (50 neighbours);
- ``freud_voronoi``: ``freud.locality.Voronoi`` of the kept particles' centres, the solid
  fraction's peer: the approximate solid fraction ``particle_volume / cell volume``. freud tiles a
  periodic box whatever ``Box.periodic`` says (its cells always fill the box), so the box is
  periodic: the centres' bounding box and a margin of alpha on each side, the cloud's nearest
  image 2 alpha away, so that only the outer layer's cells reach the margin. Beside its time, the
  bias ``(voronoi - flowpost) / flowpost`` against :func:`flowpost.solid_fraction` (50
  neighbours), median and 90th percentile, on interior particles: those whose Voronoi cell has
  every vertex inside the ``envelope`` (the alpha shape of the kept corners), which leaves out
  the outer layer of the cloud, whose cells reach into the empty space about it and into the
  margin, and with it every cell that touches the box. flowpost's fraction is computed for at
  most 2,000 of them (drawn with a fixed seed), as the whole ``fraction`` stage takes minutes;
  like the volumes above, after the peer's time and memory are taken;
- ``analyse``: the whole analysis, one worker, no maps.

The two peers from other packages are skipped, with a note, when the package is not installed:
``pip install -e '.[bench]'`` (freud-analysis, ovito). Like flowpost's Numba kernels, they use
every core (OVITO's and freud's threads).

The machine's load changes the seconds: read the ratios within one run, and the ``uptime``
printed at its start and end.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import pathlib
import subprocess
import sys
import tempfile
import time

STAGES = ("read", "eviction", "envelope", "qhull", "ovito_surface", "deposit", "energies",
          "slope_flow", "fronts", "layering", "fields", "fraction", "freud_voronoi", "analyse")
#: the peers from other packages: stage -> (module imported, package to install)
PEERS = {"ovito_surface": ("ovito", "ovito"), "freud_voronoi": ("freud", "freud-analysis")}
SMALL = 300                        # particles of the warm-up run
SPHERE_RADIUS = 0.005              # m
ALPHA, EVICT, BIN, THRESHOLD = 0.05, 0.03, 0.01, 5.0
MM = 1000.0                        # mm per m: OVITO's length unit here
SAMPLE = 2000                      # at most, interior particles freud_voronoi compares


# -- the runs ----------------------------------------------------------------------------------


def make_run(kind: str, n: int, frames: int, folder: pathlib.Path) -> pathlib.Path:
    """The synthetic run of ``kind`` ("bricks" or "spheres") with ``n`` particles."""
    from flowpost.data import make_run_file, make_sphere_run

    path = folder / f"{kind}-{n}.h5"
    if not path.exists():
        if kind == "bricks":
            make_run_file(path, n_frames=frames, n_particles=n, seed=0)
        else:
            make_sphere_run(path, n_frames=frames, n_particles=n, radius=SPHERE_RADIUS,
                            n_removed=max(1, n // 100), seed=0)
    return path


def open_kind(path, kind: str):
    from flowpost.io import open_run

    return open_run(path, radius=SPHERE_RADIUS) if kind == "spheres" else open_run(path)


# -- the stages: prepare (untimed), then the timed call -----------------------------------------


class Peer:
    """A peer's timed call, and ``compare(result)``: the dict that sets its result beside
    flowpost's, made after the call and its memory are measured (untimed)."""

    def __init__(self, call, compare):
        self.call, self.compare = call, compare

    def __call__(self):
        return self.call()


def _last(run):
    import numpy as np

    fr = run.frame(-1)
    present = np.ones(run.n_particles, bool) if fr.present is None else fr.present
    return fr, present


def _kept(run, fr, present):
    import numpy as np

    from flowpost.fronts.eviction import evict_isolated

    kept = np.zeros(run.n_particles, bool)
    kept[present] = evict_isolated(fr.position[present], EVICT)
    return kept


def prepare(stage: str, run):
    """The timed call of ``stage`` on ``run``, everything it is handed made beforehand."""
    import numpy as np

    if stage == "read":
        return lambda: (run.frame(-1), run.corners(-1))
    if stage == "analyse":
        from flowpost.analysis.pipeline import analyse

        return lambda: analyse(run, alpha=ALPHA, evict_radius=EVICT, workers=1, field_times=[],
                               progress=False)
    if stage == "deposit":
        from flowpost.deposit import run_deposit_metrics

        return lambda: run_deposit_metrics(run, radius=EVICT)
    if stage == "layering":
        from flowpost.layering import layering_correlation

        return lambda: layering_correlation(run)
    if stage == "fronts":
        return _prepare_fronts(run)
    fr, present = _last(run)
    if stage == "eviction":
        from flowpost.fronts.eviction import evict_isolated

        centres = fr.position[present]
        return lambda: evict_isolated(centres, EVICT)
    if stage == "energies":
        from flowpost.energy import frame_energies

        spin = [None if a is None else a[present] for a in (fr.angular_velocity, fr.orientation)]
        args = (run.mass[present], run.inertia[present], fr.position[present],
                fr.velocity[present], *spin)
        return lambda: frame_energies(*args)
    kept = _kept(run, fr, present)
    if stage == "slope_flow":
        from flowpost.slope_flow import slope_flow

        omega = None if fr.angular_velocity is None else fr.angular_velocity[kept]
        scene = run.scene
        args = (fr.position[kept], fr.velocity[kept], omega,
                float(scene.get("slope_angle_deg", np.nan)), float(scene.get("transition_x", 0.0)))
        return lambda: slope_flow(*args)
    corners = run.corners(-1)
    cloud = np.ascontiguousarray(corners[kept].reshape(-1, 3))
    if stage == "envelope":
        from flowpost.geometry.alpha import alpha_shape

        return lambda: alpha_shape(cloud, ALPHA)
    if stage == "qhull":
        from scipy.spatial import Delaunay

        return lambda: Delaunay(cloud)
    if stage == "ovito_surface":
        return _prepare_ovito(cloud)
    if stage == "freud_voronoi":
        return _prepare_freud(cloud, corners[kept], fr.position[kept], run.particle_volume[kept])
    if stage == "fraction":
        from flowpost.geometry.fraction import solid_fraction

        c, centres, volume = corners[kept], fr.position[kept], run.particle_volume[kept]
        return lambda: solid_fraction(c, centres, volume, n_neighbors=50, alpha=ALPHA)
    if stage == "fields":
        from flowpost.analysis.frame_analysis import plane_fields

        xy = fr.position[kept, :2]
        lo = np.floor(xy.min(axis=0) / 0.01) * 0.01 - 0.01
        hi = np.ceil(xy.max(axis=0) / 0.01) * 0.01 + 0.01
        grid = tuple(np.round(np.arange(a, b + 0.005, 0.01), 12) for a, b in zip(lo, hi,
                                                                                strict=True))
        return lambda: plane_fields(run, fr, kept, corners, ALPHA, grid)
    raise ValueError(f"stage is {stage!r}; expected one of {', '.join(STAGES)}")


def _prepare_ovito(cloud):
    """OVITO's alpha shape of ``cloud`` (m), computed in mm, against flowpost's volume."""
    import numpy as np
    from ovito.data import DataCollection
    from ovito.modifiers import ConstructSurfaceModifier
    from ovito.pipeline import Pipeline, StaticSource

    from flowpost.geometry.alpha import alpha_shape

    # millimetres: in metres OVITO's volume is off at small radii (3.6 % on 20,000 random points
    # in a 0.2 m cube at radius 0.02 m; to 1e-12 in mm)
    points = cloud * MM
    lo, hi = points.min(axis=0) - ALPHA * MM, points.max(axis=0) + ALPHA * MM
    data = DataCollection()
    # an open (non-periodic) cell, a probe radius wider than the cloud on each side
    data.create_cell(np.column_stack([np.diag(hi - lo), lo]), pbc=(False, False, False))
    data.create_particles(count=len(points)).create_property("Position", data=points)
    pipeline = Pipeline(source=StaticSource(data=data))
    # no smoothing: it moves only the mesh drawn, not the volume, which is taken before it
    pipeline.modifiers.append(ConstructSurfaceModifier(
        method=ConstructSurfaceModifier.Method.AlphaShape, radius=ALPHA * MM,
        identify_regions=True, smoothing_level=0))

    def compare(out):
        volume = float(out.attributes["ConstructSurfaceMesh.filled_volume"]) / MM**3
        own = alpha_shape(cloud, ALPHA)
        return {"volume_m3": volume, "flowpost_m3": own.volume,
                "rel_diff": (volume - own.volume) / own.volume if own.volume > 0 else math.nan,
                "regions": int(out.attributes["ConstructSurfaceMesh.filled_region_count"]),
                "flowpost_regions": own.n_components}

    return Peer(pipeline.compute, compare)


def _prepare_freud(cloud, corners, centres, volume):
    """freud's Voronoi cells of ``centres`` (m), their solid fraction against flowpost's."""
    import freud
    import numpy as np

    from flowpost.geometry.alpha import alpha_shape
    from flowpost.geometry.fraction import solid_fraction

    lo, hi = centres.min(axis=0), centres.max(axis=0)
    # periodic, as freud's cells always are: the bounding box and a margin of ALPHA on each side
    box = freud.box.Box(*(hi - lo + 2 * ALPHA))
    # freud's boxes are centred on the origin (and its points float32: centre them first)
    shift = (lo + hi) / 2
    points = np.ascontiguousarray(centres - shift)

    def compare(voronoi):
        cells = np.asarray(voronoi.volumes, float)
        fraction = volume / cells
        polytopes = voronoi.polytopes
        owner = np.repeat(np.arange(len(polytopes)), [len(c) for c in polytopes])
        # interior: every vertex of the cell inside the flow's envelope. The outer layer's cells
        # reach out of it, and so does every cell reaching the box's margin: the envelope lies
        # within the corners, which lie far less than ALPHA beyond the centres
        outside = ~alpha_shape(cloud, ALPHA).contains(np.concatenate(polytopes) + shift)
        interior = np.flatnonzero(np.bincount(owner[outside], minlength=len(cells)) == 0)
        picked = interior
        if len(interior) > SAMPLE:
            picked = np.sort(np.random.default_rng(0).choice(interior, SAMPLE, replace=False))
        exact = solid_fraction(corners, centres, volume, n_neighbors=50, alpha=ALPHA,
                               particles=picked) if len(picked) else np.zeros(0)
        ok = np.isfinite(exact) & (exact > 0) & np.isfinite(fraction[picked])
        bias = (fraction[picked][ok] - exact[ok]) / exact[ok]
        stat = (lambda q: float(np.quantile(bias, q))) if len(bias) else (lambda q: math.nan)
        return {"interior": len(interior), "compared": int(ok.sum()),
                "bias_median": stat(0.5), "bias_p90": stat(0.9),
                "voronoi_median": float(np.median(fraction[picked][ok])) if ok.any() else math.nan,
                "flowpost_median": float(np.median(exact[ok])) if ok.any() else math.nan}

    return Peer(lambda: freud.locality.Voronoi().compute((box, points)), compare)


def _prepare_fronts(run):
    import numpy as np

    from flowpost.fronts.density import x_density
    from flowpost.fronts.eviction import evict_isolated
    from flowpost.fronts.front import particle_front
    from flowpost.fronts.lowess import default_bandwidth, lowess_2d

    xs, kept = [], []
    for i in range(run.n_frames):
        p = run.frame(i).position
        ok = np.all(np.isfinite(p), axis=1)
        k = np.zeros(len(p), bool)
        k[ok] = evict_isolated(p[ok], EVICT)
        xs.append(np.where(k, p[:, 0], 0.0))
        kept.append(k)
    x, kept, t = np.array(xs), np.array(kept), run.time

    def fronts():
        density = x_density(x, t, bin_width=BIN, kept=kept)
        dx, dt = default_bandwidth(density)
        lowess_2d(density, bandwidth=(dx, dt))
        return particle_front(x, t, threshold=THRESHOLD, width=BIN, kept=kept,
                              smooth_bandwidth=dt)

    return fronts


# -- one stage in this process (the child) ------------------------------------------------------


def _resident_mb() -> tuple[float, float]:
    """(current, peak) resident memory of this process, MiB (``/proc/self/status``)."""
    now = peak = math.nan
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                now = int(line.split()[1]) / 1024
            elif line.startswith("VmHWM:"):
                peak = int(line.split()[1]) / 1024
    return now, peak


def _reset_peak() -> None:
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")


def child(stage: str, small: str, large: str, kind: str) -> dict:
    import gc

    with open_kind(small, kind) as run:
        prepare(stage, run)()
    with open_kind(large, kind) as run:
        call = prepare(stage, run)
        gc.collect()
        start, _ = _resident_mb()
        _reset_peak()
        t0 = time.perf_counter()
        result = call()
        seconds = time.perf_counter() - t0
        _, peak = _resident_mb()
        extra = call.compare(result) if isinstance(call, Peer) else {}
    return {"stage": stage, "seconds": seconds, "start_mb": start, "peak_mb": peak,
            "added_mb": max(0.0, peak - start), **extra}


# -- the driver ---------------------------------------------------------------------------------


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return "uptime: not available"


def exponent(ns, values) -> float:
    """Least-squares slope of log(value) against log(n); NaN with fewer than 2 usable points."""
    import numpy as np

    pts = [(n, v) for n, v in zip(ns, values, strict=True) if v and v > 0 and math.isfinite(v)]
    if len(pts) < 2:
        return math.nan
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def run_stage(stage, small, large, kind) -> dict:
    cmd = [sys.executable, __file__, "--child", stage, str(small), str(large), kind]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        tail = (out.stderr.strip().splitlines() or ["no output"])[-1]
        return {"stage": stage, "seconds": math.nan, "added_mb": math.nan, "peak_mb": math.nan,
                "error": tail}
    return json.loads(out.stdout.strip().splitlines()[-1])


def table(results: dict, sizes) -> str:
    """Markdown table: per kind and stage, seconds and MiB at each size, and the exponents."""
    head = ("| kind | stage | " + " | ".join(f"N = {n:,} s" for n in sizes) + " | "
            + " | ".join(f"N = {n:,} MiB" for n in sizes) + " | time exp. | memory exp. |")
    lines = [head, "|" + " --- |" * (2 + 2 * len(sizes) + 2)]
    for kind, stages in results.items():
        for stage, rows in stages.items():
            secs = [r.get("seconds", math.nan) for r in rows]
            mems = [r.get("peak_mb" if stage == "analyse" else "added_mb", math.nan)
                    for r in rows]
            cells = [f"{s:.3g}" for s in secs] + [f"{m:.0f}" for m in mems]
            lines.append(f"| {kind} | {stage} | " + " | ".join(cells)
                         + f" | {exponent(sizes, secs):.2f} | {exponent(sizes, mems):.2f} |")
    return "\n".join(lines)


def peer_tables(results: dict) -> str:
    """Markdown tables of the peers' results beside flowpost's (its stage's seconds where it ran)."""

    def seconds(stages, stage, n):
        rows = [r for r in stages.get(stage, []) if r["n"] == n]
        return f"{rows[0]['seconds']:.3g}" if rows else "-"

    out = []
    ovito = [(k, r) for k, st in results.items() for r in st.get("ovito_surface", [])]
    if ovito:
        out += ["| kind | N | ovito_surface s | envelope s | OVITO volume m^3 | flowpost volume m^3 "
                "| relative difference | regions (OVITO / flowpost) |", "|" + " --- |" * 8]
        out += [f"| {k} | {r['n']:,} | {r['seconds']:.3g} | {seconds(results[k], 'envelope', r['n'])}"
                f" | {r.get('volume_m3', math.nan):.6g} | {r.get('flowpost_m3', math.nan):.6g} | "
                f"{r.get('rel_diff', math.nan):.2e} | {r.get('regions', '-')} / "
                f"{r.get('flowpost_regions', '-')} |" for k, r in ovito]
    freud = [(k, r) for k, st in results.items() for r in st.get("freud_voronoi", [])]
    if freud:
        out += [""] if out else []
        out += ["| kind | N | freud_voronoi s | fraction s | interior | compared | median fraction "
                "(Voronoi / flowpost) | bias median | bias p90 |", "|" + " --- |" * 9]
        out += [f"| {k} | {r['n']:,} | {r['seconds']:.3g} | {seconds(results[k], 'fraction', r['n'])}"
                f" | {r.get('interior', '-')} | {r.get('compared', '-')} | "
                f"{r.get('voronoi_median', math.nan):.3f} / {r.get('flowpost_median', math.nan):.3f}"
                f" | {r.get('bias_median', math.nan):+.3f} | {r.get('bias_p90', math.nan):+.3f} |"
                for k, r in freud]
    return "\n".join(out)


def _peer_line(r: dict) -> str:
    """The comparison of a peer's row, one line (empty for flowpost's own stages)."""
    if "rel_diff" in r:
        return (f"    volume {r['volume_m3']:.6g} m^3 against flowpost's {r['flowpost_m3']:.6g}: "
                f"{r['rel_diff']:+.2e} relative")
    if "bias_median" in r:
        return (f"    {r['compared']:,} of {r['interior']:,} interior particles: (voronoi - flowpost)"
                f" / flowpost median {r['bias_median']:+.3f}, p90 {r['bias_p90']:+.3f}")
    return ""


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="10000,100000", help="particle counts (10000,100000)")
    p.add_argument("--million", action="store_true", help="add 10^6 particles (hours, GBs)")
    p.add_argument("--kinds", default="bricks,spheres", help="bricks,spheres")
    p.add_argument("--frames", type=int, default=3, help="frames of each run (3)")
    p.add_argument("--stages", default=",".join(STAGES), help="the stages to run (all)")
    p.add_argument("--folder", help="keep the runs here (default a temporary folder)")
    p.add_argument("--json", help="write the results to this JSON file")
    p.add_argument("--child", nargs=4, metavar=("STAGE", "SMALL", "LARGE", "KIND"),
                   help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        print(json.dumps(child(*args.child)))
        return 0
    try:
        sizes = sorted({int(float(s)) for s in args.sizes.split(",") if s.strip()})
    except ValueError:
        p.error(f"--sizes is {args.sizes!r}; expected particle counts separated by commas")
    if args.million:
        sizes = sorted(set(sizes) | {1_000_000})
    kinds = [k.strip() for k in args.kinds.split(",") if k.strip()]
    stages = [s.strip() for s in args.stages.split(",") if s.strip()]
    bad = [k for k in kinds if k not in ("bricks", "spheres")] + [s for s in stages
                                                                    if s not in STAGES]
    if bad:
        p.error(f"unknown kind or stage {bad}; expected bricks, spheres and {', '.join(STAGES)}")
    print(_uptime(), flush=True)
    for stage, (module, package) in PEERS.items():
        if stage in stages and importlib.util.find_spec(module) is None:
            print(f"{stage}: skipped, {package} is not installed (pip install {package}, or "
                  "pip install -e '.[bench]')", flush=True)
            stages.remove(stage)
    results: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = pathlib.Path(args.folder or tmp)
        folder.mkdir(parents=True, exist_ok=True)
        for kind in kinds:
            small = make_run(kind, SMALL, args.frames, folder)
            results[kind] = {}
            for n in sizes:
                large = make_run(kind, n, args.frames, folder)
                for stage in stages:
                    r = run_stage(stage, small, large, kind)
                    r["n"] = n
                    results[kind].setdefault(stage, []).append(r)
                    print(f"{kind:8s} {n:>9,} {stage:13s} {r['seconds']:9.3f} s "
                          f"{r.get('added_mb', math.nan):8.0f} MiB added "
                          f"{r.get('peak_mb', math.nan):8.0f} MiB peak"
                          + (f"  ({r['error']})" if "error" in r else ""), flush=True)
                    if _peer_line(r):
                        print(_peer_line(r), flush=True)
    print(_uptime())
    print()
    print(table(results, sizes))
    peers = peer_tables(results)
    if peers:
        print()
        print(peers)
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps({"sizes": sizes, "results": results},
                                                      indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
