"""A million spheres (issue 42 item 4): ``flowpost analyse`` of a 10^6-sphere LAMMPS dump of 2
frames on 2 cores, its wall time and the peak memory of its whole process tree, against one
Qhull Delaunay of the same centres, in one run.

Usage::

    python bench/million_spheres.py [--particles 1000000] [--workers 2] [--cpus 2]
                                    [--keep DIR] [--json OUT.json]
    python bench/million_spheres.py --particles 20000        # the small check (2-3 minutes)

The bounds (``--max-gb``, ``--max-ratio``): the analysis peaks at 4 GB (10^9 bytes) or less,
summed over its processes, and takes at most about 6x the Delaunay's time. The exit status is 0
when both hold, 1 when one does not, 2 when a child failed.

The input, written in a temporary folder (or ``--keep DIR``, where an existing dump of the same
size and seed is reused), is a real LAMMPS ``dump custom`` text file (``ITEM: UNITS si``,
``ITEM: TIME``, as ``dump_modify units yes time yes`` writes them; floats as ``%.9g``), with the
columns ``id type x y z vx vy vz omegax omegay omegaz radius mass``, the atoms of each frame in
a random order (as a parallel LAMMPS writes them) and streamed out in chunks of
:data:`CHUNK` rows. The spheres (5 mm radius, 1700 kg/m^3, y up, as
:func:`flowpost.data.make_sphere_run`) are a random block on the plane y = 0: a randomly
rotated cubic lattice of spacing 2.2 r, each centre jittered by up to +-0.1 r along each lattice
axis (so that no two spheres overlap and no contact lies along a coordinate axis), 2 % of the
sites left empty; the block is 2 : 1 : 1.5 (x : y : z), 1.55 x 0.78 x 1.16 m for 10^6 spheres,
centred on the symmetry plane z = 0, where the analysis draws its maps.
Its solid fraction, 0.37, is looser than a settled packing's (0.55-0.6): a lattice that dense
is nearly degenerate and slows Qhull down (1.7x for a jittered face-centred one of 20,000),
which would flatter the ratio; this one's Qhull time is a uniform random cloud's.

Frame 0 (t = 0) is the release, at rest. Frame 1 (t = 0.5 s) has the block flowing along +x:
slid by a quarter of its length, sheared (its top a tenth of its height further than its base)
and dilated by 5 % in x and y (which keeps every pair apart under the shear), with the
velocities of that motion plus agitation (0.05 m/s) and the spins of the shear plus noise; the
1 % foremost spheres have passed the outlet (deleted: absent from the frame), and 0.1 % are
scattered above the block (isolated: the eviction removes them).

In one run, each in a fresh child process:

1. warm-up: the same ``flowpost analyse`` command on a dump of :data:`WARMUP` spheres, so that
   Numba's cache holds the kernels (untimed for the verdict; its wall time, printed, is roughly
   the command's fixed cost: interpreter, imports, worker pool);
2. ``flowpost analyse DUMP --workers 2 -o OUT.nc --force`` (the installed command, as a user
   runs it; every default, the 6 default symmetry-plane maps included, which on 2 frames are
   maps at both): its wall time from the start of the process to its end, and the peak of the
   summed resident memory (RSS) of its process tree (the command and its pool's workers),
   sampled with psutil every :data:`POLL_S` s (shared pages counted once per process: an upper
   bound); beside it, when ``/usr/bin/time`` is present, the largest single process's peak
   (``time -v``'s maximum resident set size, exact); and the CPU seconds of the whole tree
   (``getrusage(RUSAGE_CHILDREN)``, user + system, before and after). The dump's index cache
   (``<dump>.fpindex.npz``) is deleted first, so that the analysis indexes the dump as a user's
   first analysis does;
3. ``scipy.spatial.Delaunay`` of the centres of frame 0 (read with :func:`flowpost.open_run`
   first, untimed): its wall time alone (and its CPU time), and the child's peak memory
   (``VmHWM``). The child also prints the analysis' own estimate of a worker's peak
   (:func:`flowpost.analysis.pipeline.frame_memory`).

With ``--cpus C`` (default 2) the children run on C of the CPUs this process may use (their
affinity; :func:`flowpost.core.cpus.available_cpus` then gives the workers their share), so a
bigger machine measures the same 2 cores; a machine with fewer runs on what it has. The
machine's load changes the seconds: read the ratio within one run, and the ``uptime`` printed at
its start and end. At small sizes the ratio is dominated by the command's fixed cost (the
warm-up line says how much), not by the analysis: only the 10^6 run decides the bound.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

RADIUS = 0.005                     # m
DENSITY = 1700.0                   # kg/m^3, flowpost.data.DENSITY
GAP = 0.1                          # lattice spacing 2 r (1 + GAP), jitter +-GAP r per axis
VACANT = 0.02                      # lattice sites left empty
PROPORTIONS = (2.0, 1.0, 1.5)      # the block's x : y : z
T1 = 0.5                           # s, time of frame 1
SLIDE, SHEAR, DILATION = 0.25, 0.1, 0.05   # frame 1: the block's length, strain, in x and y
STEP_DT = 1e-5                     # s, the simulation's time step (TIMESTEP = t / STEP_DT)
LEFT, EJECTED = 0.01, 0.001        # shares of spheres past the outlet / scattered, frame 1
CHUNK = 100_000                    # atom rows formatted at a time
WARMUP = 500                       # spheres of the warm-up dump
POLL_S = 0.2                       # s between two samples of the process tree's memory
GB = 1e9
COLUMNS = ("id", "type", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay", "omegaz",
           "radius", "mass")
ROW_FORMAT = " ".join(["%d", "%d"] + ["%.9g"] * (len(COLUMNS) - 2))


# -- the dump ------------------------------------------------------------------------------------


def _rotation(rng: np.random.Generator) -> np.ndarray:
    """A random proper rotation matrix (QR of a Gaussian matrix, signs fixed)."""
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def _lattice(size: np.ndarray, rotation: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(M, 3) jittered sites of the rotated lattice whose spheres lie inside the box
    [0, size], m; built a lattice plane at a time, so that only the kept sites are held."""
    a = 2 * RADIUS * (1 + GAP)
    reach = int(math.ceil(0.5 * float(np.linalg.norm(size)) / a)) + 1
    k = np.arange(-reach, reach + 1, dtype=np.float64)
    jj, ll = (g.ravel() for g in np.meshgrid(k, k, indexing="ij"))
    centre, kept = size / 2, []
    for i in k:
        sites = np.column_stack([np.full(len(jj), i), jj, ll]) * a
        sites += rng.uniform(-GAP * RADIUS, GAP * RADIUS, sites.shape)
        p = sites @ rotation.T + centre
        inside = np.all((p >= RADIUS) & (p <= size - RADIUS), axis=1)
        kept.append(p[inside])
    return np.concatenate(kept)


def sphere_block(n: int, seed: int = 0) -> np.ndarray:
    """(n, 3) centres of the random block (module docstring), m: x from 0, y up from the plane
    y = 0, z across, centred on the symmetry plane z = 0 (where the analysis draws its maps)."""
    rng = np.random.default_rng(seed)
    rotation = _rotation(rng)
    a = 2 * RADIUS * (1 + GAP)
    shape = np.array(PROPORTIONS)
    # the block's unit length u: its inner volume (where the centres may lie) holds the sites
    # wanted, n / (1 - VACANT), one a^3 each
    want = n / (1 - VACANT) * a**3
    lo, hi = 0.0, 2 * (want / np.prod(shape)) ** (1 / 3) + 4 * RADIUS
    for _ in range(60):
        u = 0.5 * (lo + hi)
        lo, hi = (u, hi) if np.prod(np.maximum(shape * u - 2 * RADIUS, 0)) < want else (lo, u)
    u = hi
    while True:
        sites = _lattice(shape * u, rotation, rng)
        if len(sites) >= n:
            break
        u *= 1.01 * (n / len(sites)) ** (1 / 3)          # edge effects: a little larger
    keep = np.sort(rng.choice(len(sites), n, replace=False))
    sites = sites[keep]
    sites[:, 2] -= 0.5 * shape[2] * u
    return sites


def sphere_frames(n: int, seed: int = 0) -> list[dict]:
    """The two frames of the run: per frame ``time`` (s), ``id`` (1-based, the atoms present,
    in the order the dump lists them), ``position``, ``velocity`` (m/s) and ``omega`` (rad/s),
    rows in ``id``'s order."""
    rng = np.random.default_rng([seed, 1])
    p0 = sphere_block(n, seed)
    ids = np.arange(1, n + 1)
    length = float(p0[:, 0].max())
    # frame 1: slid, sheared and dilated (the dilation keeps every pair of spheres apart under
    # the shear); velocities of that motion plus agitation
    y0 = p0[:, 1]
    p1 = p0.copy()
    p1[:, 0] = p0[:, 0] * (1 + DILATION) + SLIDE * length + SHEAR * y0
    p1[:, 1] = RADIUS + (y0 - RADIUS) * (1 + DILATION)
    v1 = (p1 - p0) / T1 + rng.normal(0.0, 0.05, p0.shape)
    w1 = rng.normal(0.0, 10.0, p0.shape)
    w1[:, 2] -= 0.5 * SHEAR / T1                            # half the shear rate, about -z
    order = np.argsort(p1[:, 0])
    left = order[len(order) - max(1, int(LEFT * n)):]        # the foremost: past the outlet
    rest = np.setdiff1d(np.arange(n), left)
    ejected = rng.choice(rest, max(1, int(EJECTED * n)), replace=False)
    lo, hi = p1[rest].min(axis=0), p1[rest].max(axis=0)
    p1[ejected] = np.column_stack([rng.uniform(lo[0], hi[0], len(ejected)),
                                   rng.uniform(1.2 * hi[1], 2.0 * hi[1], len(ejected)),
                                   rng.uniform(lo[2], hi[2], len(ejected))])
    v1[ejected] = rng.normal(0.0, 1.0, (len(ejected), 3))
    zero = np.zeros_like(p0)
    return [dict(time=0.0, id=ids[rng.permutation(n)], position=p0, velocity=zero, omega=zero),
            dict(time=T1, id=ids[rng.permutation(rest)], position=p1, velocity=v1, omega=w1)]


def write_dump(path, frames: list[dict]) -> pathlib.Path:
    """Write ``frames`` (:func:`sphere_frames`) as a LAMMPS ``dump custom`` text file, the atom
    rows formatted :data:`CHUNK` at a time."""
    path = pathlib.Path(path)
    present = [f["position"][f["id"] - 1] for f in frames]
    lo = np.min([p.min(axis=0) for p in present], axis=0) - 2 * RADIUS
    hi = np.max([p.max(axis=0) for p in present], axis=0) + 2 * RADIUS
    mass = DENSITY * 4.0 / 3.0 * math.pi * RADIUS**3
    tmp = path.with_name(path.name + ".part")
    with open(tmp, "w") as fh:
        for f in frames:
            n = len(f["id"])
            fh.write(f"ITEM: UNITS\nsi\nITEM: TIME\n{f['time']:.16g}\n"
                     f"ITEM: TIMESTEP\n{round(f['time'] / STEP_DT)}\n"
                     f"ITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS ff ff ff\n")
            for a, b in zip(lo, hi, strict=True):
                fh.write(f"{a:.16e} {b:.16e}\n")
            fh.write("ITEM: ATOMS " + " ".join(COLUMNS) + "\n")
            for start in range(0, n, CHUNK):
                ids = f["id"][start:start + CHUNK]
                rows = ids - 1
                block = np.column_stack([ids, np.ones(len(ids)), f["position"][rows],
                                         f["velocity"][rows], f["omega"][rows],
                                         np.full(len(ids), RADIUS), np.full(len(ids), mass)])
                np.savetxt(fh, block, fmt=ROW_FORMAT)
    tmp.replace(path)
    return path


def make_dump(folder: pathlib.Path, n: int, seed: int) -> tuple[pathlib.Path, float]:
    """The dump of ``n`` spheres in ``folder`` (reused if there) and the seconds writing took."""
    path = folder / f"spheres-{n}-seed{seed}.dump"
    if path.exists():
        return path, 0.0
    t0 = time.perf_counter()
    write_dump(path, sphere_frames(n, seed))
    return path, time.perf_counter() - t0


# -- the children ---------------------------------------------------------------------------------


def _peak_mb() -> float:
    """This process's peak resident memory (``VmHWM``), MiB."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return math.nan


def child_delaunay(dump: str) -> dict:
    """Read frame 0's centres (untimed), then time ``scipy.spatial.Delaunay`` of them."""
    import gc

    from scipy.spatial import Delaunay

    from flowpost.analysis.pipeline import frame_memory
    from flowpost.io import open_run

    t0 = time.perf_counter()
    with open_run(dump) as run:
        centres = run.frame(0).position
        estimate, points = frame_memory(run)
    centres = np.ascontiguousarray(centres[np.all(np.isfinite(centres), axis=1)])
    read_s = time.perf_counter() - t0
    gc.collect()
    c0, t0 = time.process_time(), time.perf_counter()
    tri = Delaunay(centres)
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"points": len(centres), "read_s": read_s, "seconds": seconds, "cpu_s": cpu,
            "simplices": int(len(tri.simplices)), "peak_gb": _peak_mb() * 2**20 / GB,
            "worker_estimate_gb": estimate / GB, "envelope_points": int(points)}


# -- the driver ---------------------------------------------------------------------------------


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return "uptime: not available"


def _cpu_set(count: int) -> list[int] | None:
    """``count`` of the CPUs this process may use (None: leave the affinity alone)."""
    if not hasattr(os, "sched_getaffinity"):
        return None
    allowed = sorted(os.sched_getaffinity(0))
    return allowed[:count] if count < len(allowed) else None


def _flowpost() -> list[str]:
    """The installed ``flowpost`` command of this environment."""
    beside = pathlib.Path(sys.executable).with_name("flowpost")
    exe = str(beside) if beside.exists() else shutil.which("flowpost")
    return [exe] if exe else [sys.executable, "-c",
                              "import sys; from flowpost.cli import main; sys.exit(main())"]


def _tree_rss(proc) -> tuple[int, int, int]:
    """(summed RSS, largest RSS, processes) of ``proc`` and its descendants, bytes."""
    import psutil

    try:
        procs = [proc, *proc.children(recursive=True)]
    except psutil.Error:
        return 0, 0, 0
    total = largest = count = 0
    for p in procs:
        try:
            rss = p.memory_info().rss
        except psutil.Error:
            continue
        total, largest, count = total + rss, max(largest, rss), count + 1
    return total, largest, count


def measure(cmd: list[str], log: pathlib.Path, cpus) -> dict:
    """Run ``cmd`` (stdout and stderr to ``log``): its wall time, the peak of its process tree's
    summed RSS (psutil, every :data:`POLL_S` s) and, under ``/usr/bin/time -v``, the largest
    single process's peak."""
    import psutil

    timer = pathlib.Path("/usr/bin/time")
    rusage = log.with_suffix(".time")
    full = ([str(timer), "-v", "-o", str(rusage)] + cmd) if timer.exists() else cmd
    env = dict(os.environ, MPLBACKEND="Agg")
    peak = largest = most = samples = 0
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with open(log, "w") as out:
        t0 = time.perf_counter()
        proc = subprocess.Popen(full, stdin=subprocess.DEVNULL, stdout=out,
                                stderr=subprocess.STDOUT, env=env,
                                preexec_fn=(lambda: os.sched_setaffinity(0, cpus)) if cpus
                                else None)
        ps = None
        try:
            ps = psutil.Process(proc.pid)
            while True:
                total, big, count = _tree_rss(ps)
                peak, largest, most = max(peak, total), max(largest, big), max(most, count)
                samples += 1
                try:
                    proc.wait(timeout=POLL_S)
                    break
                except subprocess.TimeoutExpired:
                    pass
            wall = time.perf_counter() - t0
        finally:
            if proc.poll() is None:          # interrupted: stop the command and its workers
                for p in ps.children(recursive=True) if ps is not None else ():
                    try:
                        p.terminate()
                    except psutil.Error:
                        pass
                proc.terminate()
                proc.wait()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    r = {"command": " ".join(cmd), "exit_status": proc.returncode, "wall_s": wall, "cpu_s": cpu,
         "peak_tree_gb": peak / GB, "peak_process_polled_gb": largest / GB,
         "processes": most, "samples": samples}
    if rusage.exists():
        m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", rusage.read_text())
        if m:
            r["peak_process_gb"] = int(m.group(1)) * 1024 / GB
    if proc.returncode != 0:
        r["error"] = (log.read_text(errors="replace").strip().splitlines() or ["no output"])[-1]
    return r


def run_delaunay(dump: pathlib.Path, cpus) -> dict:
    cmd = [sys.executable, __file__, "--child-delaunay", str(dump)]
    out = subprocess.run(cmd, capture_output=True, text=True,
                         preexec_fn=(lambda: os.sched_setaffinity(0, cpus)) if cpus else None)
    if out.returncode != 0:
        tail = (out.stderr.strip().splitlines() or ["no output"])[-1]
        return {"seconds": math.nan, "error": tail}
    return json.loads(out.stdout.strip().splitlines()[-1])


def analyse_cmd(dump: pathlib.Path, out: pathlib.Path, workers: int) -> list[str]:
    return _flowpost() + ["analyse", str(dump), "--workers", str(workers), "-o", str(out),
                          "--force"]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--particles", type=int, default=1_000_000, metavar="N",
                   help="spheres of the dump (1000000)")
    p.add_argument("--workers", type=int, default=2, help="flowpost analyse --workers (2)")
    p.add_argument("--cpus", type=int, default=2,
                   help="CPUs the children may run on (2; more than this process may use: all)")
    p.add_argument("--seed", type=int, default=0, help="seed of the block (0)")
    p.add_argument("--max-gb", type=float, default=4.0,
                   help="bound on the analysis' summed peak memory, GB of 10^9 bytes (4)")
    p.add_argument("--max-ratio", type=float, default=6.0,
                   help="bound on the analysis' time over the Delaunay's (6)")
    p.add_argument("--keep", metavar="DIR", help="write (and reuse) the dumps here")
    p.add_argument("--json", metavar="OUT.json", help="write the report here as well")
    p.add_argument("--child-delaunay", metavar="DUMP", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child_delaunay:
        print(json.dumps(child_delaunay(args.child_delaunay)))
        return 0
    for name in ("particles", "workers", "cpus"):
        if getattr(args, name) < 1:
            p.error(f"--{name} is {getattr(args, name)}; expected 1 or more")
    if args.particles < 100:
        p.error(f"--particles is {args.particles}; expected at least 100 spheres")
    cpus = _cpu_set(args.cpus)
    report = {"particles": args.particles, "frames": 2, "workers": args.workers,
              "cpus": len(cpus) if cpus else (len(os.sched_getaffinity(0))
                                              if hasattr(os, "sched_getaffinity")
                                              else os.cpu_count()),
              "uptime_start": _uptime()}
    print(report["uptime_start"], flush=True)
    tmp = None if args.keep else tempfile.TemporaryDirectory(prefix="million-spheres-")
    folder = pathlib.Path(args.keep or tmp.name)
    folder.mkdir(parents=True, exist_ok=True)
    try:
        small, _ = make_dump(folder, WARMUP, args.seed)
        dump, write_s = make_dump(folder, args.particles, args.seed)
        report.update(dump_bytes=dump.stat().st_size, write_s=write_s)
        print(f"dump: {args.particles:,} spheres x 2 frames, {dump.stat().st_size / 1e6:.0f} MB"
              + (f", written in {write_s:.1f} s" if write_s else ", reused"), flush=True)
        warm = measure(analyse_cmd(small, folder / "warmup.nc", args.workers),
                       folder / "warmup.log", cpus)
        report["warmup"] = warm
        print(f"warm-up: {WARMUP} spheres analysed in {warm['wall_s']:.1f} s "
              f"({warm['cpu_s']:.1f} CPU s: the command's fixed cost, roughly)"
              + (f"  FAILED: {warm['error']}" if "error" in warm else ""),
              flush=True)
        # the index a kept dump's earlier analysis cached: a user's first analysis makes it
        dump.with_name(dump.name + ".fpindex.npz").unlink(missing_ok=True)
        cmd = analyse_cmd(dump, folder / "analysis.nc", args.workers)
        print(f"running: {' '.join(cmd)}", flush=True)
        a = report["analyse"] = measure(cmd, folder / "analyse.log", cpus)
        largest = (f", largest process {a['peak_process_gb']:.2f} GB"
                   if "peak_process_gb" in a else "")
        failure = f"  FAILED (status {a['exit_status']}): {a['error']}" if "error" in a else ""
        print(f"analyse: {a['wall_s']:.1f} s ({a['cpu_s']:.1f} CPU s), peak "
              f"{a['peak_tree_gb']:.2f} GB summed over {a['processes']} processes{largest}"
              f"{failure}", flush=True)
        d = report["delaunay"] = run_delaunay(dump, cpus)
        if "error" in d:
            print(f"delaunay: FAILED: {d['error']}", flush=True)
        else:
            print(f"delaunay: {d['points']:,} centres in {d['seconds']:.2f} s ({d['cpu_s']:.2f} "
                  f"CPU s; read {d['read_s']:.1f} s, untimed), peak {d['peak_gb']:.2f} GB; the "
                  f"analysis estimates a worker at {d['worker_estimate_gb']:.2f} GB "
                  f"({d['envelope_points']:,} envelope points)", flush=True)
    finally:
        if tmp is not None:
            tmp.cleanup()
    report["uptime_end"] = _uptime()
    failed = "error" in a or "error" in d
    ratio = a["wall_s"] / d["seconds"] if not failed and d["seconds"] > 0 else math.nan
    cpu_ratio = a["cpu_s"] / d["cpu_s"] if not failed and d["cpu_s"] > 0 else math.nan
    memory_ok = a["peak_tree_gb"] <= args.max_gb and "error" not in a
    time_ok = bool(ratio <= args.max_ratio)
    report.update(ratio=ratio, cpu_ratio=cpu_ratio,
                  bounds={"peak_gb": args.max_gb, "ratio": args.max_ratio},
                  memory="PASS" if memory_ok else "FAIL", time="PASS" if time_ok else "FAIL",
                  verdict="PASS" if memory_ok and time_ok else "FAIL")
    print(report["uptime_end"])
    print()
    print("| N | frames | analyse s | analyse peak GB (tree sum) | Delaunay s | ratio | "
          "memory | time |")
    print("|---:|---:|---:|---:|---:|---:|---|---|")
    print(f"| {args.particles:,} | 2 | {a['wall_s']:.1f} | {a['peak_tree_gb']:.2f} | "
          f"{d['seconds']:.2f} | {ratio:.1f} | {report['memory']} (<= {args.max_gb:g}) | "
          f"{report['time']} (<= {args.max_ratio:g}x) |")
    print(f"\nCPU seconds: analyse {a['cpu_s']:.1f} (all its processes), Delaunay "
          f"{d.get('cpu_s', math.nan):.2f}: {cpu_ratio:.1f}x (less changed by the load than the "
          "wall times)")
    print(f"verdict: {report['verdict']}")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return 2 if failed else 0 if report["verdict"] == "PASS" else 1


if __name__ == "__main__":
    sys.exit(main())
