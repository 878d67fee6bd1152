"""Benchmarks of the Appendix A algorithms (issues 3, 16); prints one ``name: seconds`` line each.

Input: ``flowpost.data.make_brick_cloud(6300, seed=0)`` (6,300 randomly oriented 31 x 15 x 8 mm
bricks in a 0.4 x 0.2 x 0.6 m region; 50,400 corners), a 350 x 200 (x, t) surface and 300,000
query points. Every timed call is made once beforehand so Numba compile time is excluded.
Each figure is the best of ``--repeat`` runs (default 3). Run from the repository root:

    python bench/appendix_a.py [--repeat 3] [--quick]

``--envelope`` times only the alpha volume (issue 16) at alpha = 0.05 m: ``alpha_shape`` with
the exact kernel (the default), with ``kernel="qhull"``, and, where installed, VTK's Delaunay3D
through pyvista and TetGen (the ``tetgen`` wheel, AGPL: for comparison only; its tetrahedra are
measured with flowpost's circumradius kernel). The codes take turns (exact, Qhull, VTK, TetGen,
exact, ...) so all see the same load, on two clouds at 12,600 / 50,400 / 201,600 corners
(``--sizes``; 806,400 with ``--sizes ...,806400``): randomly oriented bricks at the paper's
density (the region scaled with the count), and a lattice of axis-aligned bricks 2 mm apart
(cospherical corners everywhere). It prints the median and the spread of ``--repeat`` turns' wall
times, the ratio to the exact kernel, the median CPU time (``time.process_time``, all threads),
the relative difference of each volume from Qhull's, and the peak memory of one call, measured in
a fresh process (the peak resident size during the call, VmHWM reset before it, less the
resident size before it):

    python bench/appendix_a.py --envelope [--repeat 3] [--sizes 12600,50400,201600]
                               [--codes exact,qhull,vtk,tetgen] [--kinds random,lattice]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np
import xarray as xr
from scipy.spatial import Delaunay

import flowpost as fp
from flowpost.data import make_brick_cloud, make_packing
from flowpost.geometry.alpha import QHULL_OPTIONS

#: lattice of bricks for each corner count: 8 corners a brick, counts along x, y, z
LATTICES = {12600: (9, 25, 7), 50400: (15, 28, 15), 201600: (30, 28, 30), 806400: (60, 28, 60)}


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def report(name: str, seconds: float) -> None:
    print(f"{name}: {seconds:.3f}", flush=True)


def envelope_cloud(kind: str, n: int) -> np.ndarray:
    """The corners of ``n / 8`` bricks: random orientations at the paper's density, or a lattice."""
    if kind == "lattice":
        return make_packing(LATTICES[n], gap=(0.002, 0.002, 0.002)).corners.reshape(-1, 3)
    scale = (n / 50400) ** (1 / 3)
    region = ((0.0, 0.4 * scale), (0.0, 0.2 * scale), (0.0, 0.6 * scale))
    return make_brick_cloud(n // 8, region=region, seed=0).corners.reshape(-1, 3)


def _status_kb(field: str) -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise RuntimeError(f"no {field} in /proc/self/status")


def _alpha_volume_vtk(pts: np.ndarray) -> float:
    import pyvista as pv

    return float(pv.PolyData(pts).delaunay_3d(alpha=0.05).volume)


def _alpha_volume_tetgen(pts: np.ndarray) -> float:
    import tetgen  # AGPL: a comparison only, never a dependency of flowpost

    from flowpost.geometry import _alpha_kernels as _k

    # the wrapper wants a surface; "F" writes no faces, so the one triangle is never used
    node, elem, *_ = tetgen.TetGen(pts, np.array([[0, 1, 2]], np.int32)).tetrahedralize(
        switches="QF")
    six_v, radius, flat = _k.tetra_geometry(np.ascontiguousarray(node),
                                            np.ascontiguousarray(elem, dtype=np.int64))
    keep = (radius < 0.05) & ~flat
    return float(np.abs(six_v[keep]).sum() / 6.0)


#: the alpha volume (alpha = 0.05 m) of a cloud by each code the envelope bench compares
ENVELOPE_CODES = {
    "exact": lambda pts: fp.alpha_shape(pts, 0.05).volume,
    "qhull": lambda pts: fp.alpha_shape(pts, 0.05, kernel="qhull").volume,
    "vtk": _alpha_volume_vtk,
    "tetgen": _alpha_volume_tetgen,
}


def available_codes(names: list[str]) -> list[str]:
    """The codes among ``names`` whose package imports here (VTK through pyvista, tetgen)."""
    import importlib.util

    need = {"vtk": "pyvista", "tetgen": "tetgen"}
    return [k for k in names if k not in need or importlib.util.find_spec(need[k]) is not None]


def _memory_child(kind: str, n: int, code: str) -> None:
    pts = envelope_cloud(kind, n)
    ENVELOPE_CODES[code](pts[:2000])  # compile / load outside the measure
    # Linux: writing 5 to clear_refs resets the peak resident size (VmHWM) to the current one,
    # so the peak read after the call is the call's, not the cloud generation's
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")
    before = _status_kb("VmRSS")
    ENVELOPE_CODES[code](pts)
    print(json.dumps({"peak_mb": (_status_kb("VmHWM") - before) / 1024}))


def peak_memory_mb(kind: str, n: int, code: str) -> float:
    out = subprocess.run([sys.executable, __file__, "--memory-child", kind, str(n), code],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])["peak_mb"]


def envelope(sizes: list[int], repeat: int, codes: list[str], kinds: list[str]) -> None:
    print(f"# load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores",
          flush=True)
    for code in codes:
        ENVELOPE_CODES[code](envelope_cloud("random", 12600)[:2000])  # compiled, imported
    print("| cloud | corners | code | s (median, range) | / exact | CPU s | volume rel. diff "
          "from qhull | peak MB |")
    print("|---|---|---|---|---|---|---|---|")
    for n in sizes:
        for kind in kinds:
            pts = envelope_cloud(kind, n)
            times = {k: [] for k in codes}
            cpu = {k: [] for k in codes}
            vol = {}
            for _ in range(repeat):  # in turns, so that every code sees the same load
                for code in codes:
                    c0, t0 = time.process_time(), time.perf_counter()
                    vol[code] = ENVELOPE_CODES[code](pts)
                    times[code].append(time.perf_counter() - t0)
                    cpu[code].append(time.process_time() - c0)
            med = {k: float(np.median(v)) for k, v in times.items()}
            for code in codes:
                ratio = f"{med[code] / med['exact']:.2f}" if "exact" in med else ""
                diff = (f"{abs(vol[code] - vol['qhull']) / vol['qhull']:.1e}" if "qhull" in vol
                        else "")
                print(f"| {kind} | {len(pts)} | {code} | {med[code]:.3f} ({min(times[code]):.3f}-"
                      f"{max(times[code]):.3f}) | {ratio} | {np.median(cpu[code]):.3f} | {diff} "
                      f"| {peak_memory_mb(kind, n, code):.0f} |", flush=True)
    print(f"# load average at end: {os.getloadavg()[0]:.2f}", flush=True)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="skip the slow Qhull reference loop")
    parser.add_argument("--envelope", action="store_true",
                        help="only the alpha shape, exact kernel against Qhull (issue 16)")
    parser.add_argument("--sizes", default="12600,50400,201600",
                        help="corner counts for --envelope (from 12600, 50400, 201600, 806400)")
    parser.add_argument("--codes", default="exact,qhull,vtk,tetgen",
                        help="codes for --envelope, those of them installed (vtk: pyvista; "
                             "tetgen: the AGPL tetgen wheel, never a flowpost dependency)")
    parser.add_argument("--kinds", default="random,lattice", help="clouds for --envelope")
    parser.add_argument("--memory-child", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    r = args.repeat
    if args.memory_child:
        kind, n, kernel = args.memory_child
        _memory_child(kind, int(n), kernel)
        return
    if args.envelope:
        envelope([int(x) for x in args.sizes.split(",")], r,
                 available_codes(args.codes.split(",")), args.kinds.split(","))
        return
    print(f"# load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)

    cloud = make_brick_cloud(6300, seed=0)
    corners = cloud.corners.reshape(-1, 3)

    # A1: eviction and x-density (200 frames of 6,300 particles)
    fp.evict_isolated(cloud.centres[:10])
    report("evict_isolated_6300", best(lambda: fp.evict_isolated(cloud.centres), r))
    rng = np.random.default_rng(0)
    xs = rng.uniform(-1.0, 2.5, size=(200, 6300))
    report("x_density_200x6300", best(lambda: fp.x_density(xs, np.arange(200) * 0.01), r))

    # A1: 2-D LOWESS on a 350 x 200 (x, t) grid
    t = np.linspace(0.0, 2.0, 200)
    x = np.linspace(-1.0, 2.5, 350)
    y = 50 * np.exp(-(((x[None, :] - 0.5 * t[:, None]) / 0.3) ** 2)) + rng.normal(0, 3, (200, 350))
    surf = xr.DataArray(y, dims=("time", "x"), coords={"time": t, "x": x})
    for frac, it in ((0.01, 0), (0.05, 0), (0.01, 2)):
        fp.lowess_2d(surf.isel(x=slice(0, 60), time=slice(0, 40)), frac=0.2, iterations=it)
        report(f"lowess_2d_350x200_frac{frac}_it{it}",
               best(lambda f=frac, i=it: fp.lowess_2d(surf, frac=f, iterations=i), r))

    # A2: alpha shape of 50,400 corners against scipy's Delaunay alone, measured in turns so that
    # both see the same load; CPU times too (both are essentially single-threaded)
    fp.alpha_shape(corners[:2000], 0.05)
    wall = {"scipy_delaunay_50400": [], "alpha_shape_50400": [], "alpha_shape_qhull_50400": []}
    cpu = {k: [] for k in wall}
    jobs = {"scipy_delaunay_50400": lambda: Delaunay(corners, qhull_options=QHULL_OPTIONS),
            "alpha_shape_50400": lambda: fp.alpha_shape(corners, 0.05),
            "alpha_shape_qhull_50400": lambda: fp.alpha_shape(corners, 0.05, kernel="qhull")}
    for _ in range(r):
        for name, job in jobs.items():
            c0, w0 = time.process_time(), time.perf_counter()
            job()
            wall[name].append(time.perf_counter() - w0)
            cpu[name].append(time.process_time() - c0)
    for name in jobs:
        report(name, min(wall[name]))
        report(name + "_cpu", min(cpu[name]))
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"# peak resident memory so far: {rss:.0f} MB", flush=True)
    alphas = np.array([0.01, 0.02, 0.03, 0.05, 0.1, np.inf])
    report("alpha_volume_curve_50400_6alphas", best(lambda: fp.alpha_volume_curve(corners, alphas),
                                                    r))

    # A3: solid fraction of every particle (n = 50, alpha = 0.05 m)
    fp.solid_fraction(cloud.corners[:200], cloud.centres[:200], cloud.volume[:200])
    report("solid_fraction_6300",
           best(lambda: fp.solid_fraction(cloud.corners, cloud.centres, cloud.volume), r))
    # CPU time summed over threads: on a shared machine, wall time / (CPU time / cores) shows
    # how much of the machine the run actually had
    cpu0 = time.process_time()
    fp.solid_fraction(cloud.corners, cloud.centres, cloud.volume)
    report("solid_fraction_6300_cpu_seconds_all_threads", time.process_time() - cpu0)
    if not args.quick:
        sub = slice(0, 300)
        per = best(lambda: fp.solid_fraction(cloud.corners[sub], cloud.centres[sub],
                                             cloud.volume[sub], method="qhull"), 1)
        # the Qhull loop is serial: 300 particles timed, scaled to 6,300
        report("solid_fraction_qhull_loop_6300_extrapolated", per * 6300 / 300)

    # A4: interpolation of a value at 300,000 points, on the alpha shape of the 6,300 centres
    values = np.linalg.norm(cloud.centres, axis=1)
    query = rng.uniform((0.0, 0.0, 0.0), (0.4, 0.2, 0.6), size=(300_000, 3))
    shape = fp.alpha_shape(cloud.centres, 0.05)
    fp.interpolate(cloud.centres, values, query[:100], 0.05, shape=shape)
    report("alpha_shape_6300_centres", best(lambda: fp.alpha_shape(cloud.centres, 0.05), r))
    report("interpolate_300000_random_prebuilt_shape",
           best(lambda: fp.interpolate(cloud.centres, values, query, 0.05, shape=shape), r))
    report("interpolate_300000_random_with_shape",
           best(lambda: fp.interpolate(cloud.centres, values, query, 0.05), r))
    report("plane_field_z0.3_600x300_grid",
           best(lambda: fp.plane_field(cloud.centres, values, plane="z", offset=0.3,
                                       spacing=0.4 / 599, alpha=0.05,
                                       extent=((0.0, 0.4), (0.0, 0.2))), r))


if __name__ == "__main__":
    main()
