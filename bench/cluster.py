"""``flowpost analyse --scheduler`` on a Dask cluster of W single-thread worker processes against
``--workers 1`` on the same run (issue 42 item 5): the two files' variables compared, and the
wall time of each.

Usage::

    python bench/cluster.py [--bricks 100800] [--frames 3] [--workers-cluster 4]
                            [--fields 0] [--numba-threads T] [--warm] [--folder DIR]
                            [--json OUT.json]

A synthetic run of ``--bricks`` bricks and ``--frames`` frames is written in a temporary folder
(:func:`flowpost.data.make_run_file`, seed 0: the run of ``flowpost synth --particles N
--frames F``, the bricks of ``bench/scale.py``; 100,800 bricks is its 10^5 run). The real command
line then runs it twice, each a child process of its own, one after the other:

1. ``flowpost analyse RUN --workers 1 -o serial.nc --fields F``, this machine otherwise as it
   was (no cluster started yet);
2. ``flowpost analyse RUN --scheduler tcp://... -o cluster.nc --fields F`` on a
   ``distributed.LocalCluster(n_workers=W, threads_per_worker=1, processes=True)`` started
   beforehand (its start is not timed: a cluster is there before the analysis). Its workers are
   fresh processes that import flowpost and load the kernels at their first frame, as the serial
   run's process does;
3. with ``--warm``, the same ``--scheduler`` command once more, after every worker has analysed
   the 300-brick run (``client.run``): its imports and kernels loaded, a cluster already in use
   (a worker that had no frame in step 2 would otherwise still be cold); its file is compared
   too.

Before them, ``flowpost analyse --workers 1 --fields F`` of a 300-brick run, untimed, fills
Numba's cache, so that neither run compiles. Each worker's Numba threads are set by
``NUMBA_NUM_THREADS`` in the workers' environment: ``--numba-threads T``, default the CPUs over
the workers, at least one (the share flowpost's own pool gives each of its processes);
``--numba-threads 0`` leaves Numba's default, a thread per CPU in every worker, which is what a
worker started without it gets (Dask's ``--nthreads 1`` and its ``OMP_NUM_THREADS=1`` do not
limit them). The threads each worker really runs are printed.

What is measured: the wall time of each child (``time.perf_counter`` around it: start-up,
imports, the analysis and the writing of its file), their ratio, the CPU seconds of each child
(``RUSAGE_CHILDREN``) and of the cluster's workers meanwhile (each worker's ``RUSAGE_SELF``
before and after; that includes every worker's own Dask activity, heartbeats and monitoring,
with a frame or without), which the machine's load changes much less, and the ``uptime`` at the start
and end; then every data variable and coordinate of the two netCDF files (``xarray``): equal to
the last bit (``NaN`` where the other has ``NaN``), else the largest absolute and relative
difference and, along ``time`` or ``field_time``, the frames where they differ; the attributes
that differ are listed apart. ``--fields F`` (default 0: no maps) is passed to both; ``--fields
6`` is ``flowpost analyse``'s default, six maps. The exit status is 0 when every variable is
equal, 1 otherwise.

The package's sources are checked for changes during the benchmark (their modification times
before and after the warm-up, after the serial run and at the end): a change of a kernel's source
makes the next process compile it anew (``flowpost.core.kernel_cache``), so a run after it may be
timed with its compilation, and the two runs may not have run the same code. The files changed
are printed and recorded as ``sources_changed``.

Memory: each busy worker needs about :func:`flowpost.analysis.pipeline.frame_memory` of the run
(printed); at 100,800 bricks that is about 1.7 GiB a worker (806,400 points), as many at once
as there are frames, up to W; a warning is printed when they would not fit in the memory
available. The machine's
load changes the seconds: read the ratio within one run, and the ``uptime``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

SMALL = 300                         # bricks of the warm-up run
SEED = 0
TIME_DIMS = ("time", "field_time")  # dimensions whose indices are frames


# -- the runs and the commands --------------------------------------------------------------------


def make_run(n: int, frames: int, folder: pathlib.Path) -> pathlib.Path:
    """The synthetic run of ``n`` bricks and ``frames`` frames (``flowpost synth``'s)."""
    from flowpost.data import make_run_file

    path = folder / f"bricks-{n}-{frames}.h5"
    if not path.exists():
        make_run_file(path, n_frames=frames, n_particles=n, seed=SEED)
    return path


def flowpost_command() -> list[str]:
    """The ``flowpost`` console script of this environment (``python -c`` its entry point when
    there is none)."""
    exe = pathlib.Path(sys.executable).with_name("flowpost")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("flowpost")
    if found:
        return [found]
    return [sys.executable, "-c", "import sys; from flowpost.cli import main; sys.exit(main())"]


def analyse(run: pathlib.Path, out: pathlib.Path, how: list[str], fields: int) -> dict:
    """``flowpost analyse RUN -o OUT --fields F`` with ``how`` (``--workers 1`` or
    ``--scheduler ADDRESS``) in a child process: its wall and CPU seconds, exit status and last
    line of output."""
    import resource

    cmd = flowpost_command() + ["analyse", str(run), "-o", str(out), "--fields", str(fields),
                                "--force", *how]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    lines = (proc.stdout + proc.stderr).strip().splitlines()
    return {"command": " ".join(["flowpost", *cmd[len(flowpost_command()):]]),
            "seconds": seconds, "cpu_s": (after.ru_utime + after.ru_stime
                                          - before.ru_utime - before.ru_stime),
            "status": proc.returncode, "last_line": lines[-1] if lines else ""}


def _checked(result: dict, what: str) -> dict:
    if result["status"] != 0:
        raise SystemExit(f"cluster.py: {what} failed with status {result['status']}: "
                         f"{result['last_line']}")
    return result


# -- the comparison ---------------------------------------------------------------------------


def _bits_equal(a, b) -> bool:
    """Equal to the last bit (NaN where the other has NaN; -0.0 is not 0.0)."""
    import numpy as np

    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if a.dtype.kind == "f":
        # equal values of the same sign are the same bits (a NaN's payload aside)
        return bool(np.array_equal(a, b, equal_nan=True)
                    and np.array_equal(np.signbit(a), np.signbit(b)))
    return bool(np.array_equal(a, b))


def compare_variable(name: str, a, b) -> dict:
    """One variable (an ``xarray.DataArray`` of each file): equal, or how and where it differs."""
    import numpy as np

    row = {"name": name, "dims": list(a.dims), "shape": list(a.shape), "dtype": str(a.dtype)}
    va, vb = np.asarray(a.values), np.asarray(b.values)
    if a.dims != b.dims or va.shape != vb.shape:
        row.update(equal=False, note=f"dims {a.dims} {va.shape} against {b.dims} {vb.shape}")
        return row
    row["equal"] = _bits_equal(va, vb)
    if row["equal"]:
        row.update(max_abs=0.0, max_rel=0.0)
        return row
    if va.dtype.kind in "fiub" and vb.dtype.kind in "fiub":
        fa, fb = va.astype(np.float64), vb.astype(np.float64)
        nan_a, nan_b = np.isnan(fa), np.isnan(fb)
        both = ~nan_a & ~nan_b
        diff = np.zeros(fa.shape)
        diff[both] = np.abs(fa[both] - fb[both])
        scale = np.maximum(np.abs(fa), np.abs(fb))
        rel = np.zeros(fa.shape)
        nz = both & (scale > 0)
        rel[nz] = diff[nz] / scale[nz]
        # a value differs by its size, its NaN, or its sign alone (-0.0 against 0.0)
        differs = (diff > 0) | (nan_a != nan_b) | (both & (np.signbit(fa) != np.signbit(fb)))
        row.update(max_abs=float(diff.max()) if diff.size else 0.0,
                   max_rel=float(rel.max()) if rel.size else 0.0,
                   n_differ=int(differs.sum()), n_nan_mismatch=int((nan_a != nan_b).sum()),
                   size=int(fa.size))
    else:
        differs = va != vb
        row.update(max_abs=math.nan, max_rel=math.nan, n_differ=int(np.sum(differs)),
                   size=int(va.size))
    for axis, dim in enumerate(a.dims):
        if dim in TIME_DIMS:
            other = tuple(k for k in range(differs.ndim) if k != axis)
            where = np.flatnonzero(differs.any(axis=other) if other else differs)
            row[f"differ_at_{dim}"] = where.tolist()
            if dim in a.coords:
                row[f"differ_at_{dim}_s"] = np.asarray(a[dim].values)[where].tolist()
    return row


def compare(path_a: pathlib.Path, path_b: pathlib.Path) -> dict:
    """Every data variable and coordinate of two analysis files, and their attributes."""
    import numpy as np
    import xarray as xr

    a, b = xr.load_dataset(path_a), xr.load_dataset(path_b)
    rows, missing = [], []
    for kind, names_a, names_b in (("data", a.data_vars, b.data_vars),
                                   ("coord", a.coords, b.coords)):
        for name in sorted(set(names_a) | set(names_b)):
            if name not in names_a or name not in names_b:
                missing.append(f"{kind} {name} only in "
                               f"{path_a.name if name in names_a else path_b.name}")
                continue
            row = compare_variable(name, a[name], b[name])
            row["kind"] = kind
            rows.append(row)
    attrs = []
    for key in sorted(set(a.attrs) | set(b.attrs)):
        va, vb = a.attrs.get(key), b.attrs.get(key)
        if not np.array_equal(np.asarray(va, dtype=object), np.asarray(vb, dtype=object)):
            attrs.append({"attr": key, path_a.name: repr(va), path_b.name: repr(vb)})
    return {"variables": rows, "missing": missing, "attrs_differ": attrs,
            "all_equal": not missing and all(r["equal"] for r in rows)}


# -- the cluster ------------------------------------------------------------------------------


def _worker_threads() -> dict:
    """On a worker: Numba's thread count and the threading environment it was started with."""
    import numba

    return {"numba_threads": int(numba.get_num_threads()),
            "NUMBA_NUM_THREADS": os.environ.get("NUMBA_NUM_THREADS"),
            "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS")}


def _cpu_seconds() -> float:
    """On a worker: the CPU seconds this process has used (user and system)."""
    import resource

    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _timed_on_cluster(client, run, out, address, fields) -> dict:
    """``analyse`` with ``--scheduler``, and the CPU seconds its workers spent meanwhile."""
    before = client.run(_cpu_seconds)
    result = analyse(run, out, ["--scheduler", address], fields)
    after = client.run(_cpu_seconds)
    result["workers_cpu_s"] = sum(after[w] - before[w] for w in after if w in before)
    return result


def _warm_worker(small: str, fields: int) -> float:
    """On a worker: the analysis of the small run in this process (its kernels loaded); seconds."""
    from flowpost.analysis.pipeline import analyse as analyse_run

    t0 = time.perf_counter()
    analyse_run(small, workers=1, field_times=None if fields else [], progress=False)
    return time.perf_counter() - t0


def _sources() -> dict:
    """Modification time (ns) of every Python source of the flowpost package."""
    import flowpost

    root = pathlib.Path(flowpost.__file__).resolve().parent
    return {str(f.relative_to(root.parent)): f.stat().st_mtime_ns for f in root.rglob("*.py")}


def _changed(before: dict, after: dict) -> list[str]:
    return sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return "uptime: not available"


def _cpus() -> int:
    from flowpost.core.cpus import available_cpus

    return available_cpus()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--bricks", type=int, default=100_800, help="bricks of the run (100800)")
    p.add_argument("--frames", type=int, default=3, help="frames of the run (3)")
    p.add_argument("--workers-cluster", type=int, default=4, metavar="W",
                   help="single-thread worker processes of the LocalCluster (4)")
    p.add_argument("--fields", type=int, default=0, metavar="N",
                   help="maps, passed to both analyses (0; flowpost analyse's default is 6)")
    p.add_argument("--numba-threads", type=int, default=None, metavar="T",
                   help="NUMBA_NUM_THREADS of each cluster worker (default the CPUs over the "
                        "workers, at least 1; 0: not set, Numba's one thread per CPU)")
    p.add_argument("--warm", action="store_true",
                   help="time a second --scheduler run, every worker warmed first")
    p.add_argument("--folder", help="keep the runs and the analyses here (default a temporary "
                                    "folder)")
    p.add_argument("--json", metavar="OUT.json", help="write the report to this JSON file")
    args = p.parse_args(argv)
    for name in ("bricks", "frames", "workers_cluster"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} is {getattr(args, name)}; expected at least 1")
    if args.fields < 0:
        p.error(f"--fields is {args.fields}; expected 0 or more maps")
    if args.numba_threads is not None and args.numba_threads < 0:
        p.error(f"--numba-threads is {args.numba_threads}; expected 0 (not set) or more threads")
    cpus = _cpus()
    threads = (max(1, cpus // args.workers_cluster) if args.numba_threads is None
               else args.numba_threads)

    from distributed import Client, LocalCluster

    from flowpost.analysis.pipeline import available_memory, frame_memory
    from flowpost.io import open_run

    report = {"bricks": args.bricks, "frames": args.frames, "cluster_workers": args.workers_cluster,
              "fields": args.fields, "cpus": cpus, "uptime_start": _uptime()}
    print(report["uptime_start"], flush=True)
    with tempfile.TemporaryDirectory(prefix="cluster-bench-") as tmp:
        folder = pathlib.Path(args.folder or tmp)
        folder.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        run = make_run(args.bricks, args.frames, folder)
        report["make_run_s"] = time.perf_counter() - t0
        with open_run(run) as opened:
            per, points = frame_memory(opened)
        report.update(worker_estimate_gib=per / 2**30, points=points,
                      available_gib=available_memory() / 2**30)
        busy = min(args.workers_cluster, args.frames)
        print(f"run: {args.bricks:,} bricks, {args.frames} frames ({report['make_run_s']:.1f} s "
              f"to write); a worker needs about {per / 2**30:.2f} GiB ({points:,} points), "
              f"{busy} busy at once {busy * per / 2**30:.1f} GiB; "
              f"{report['available_gib']:.1f} GiB available", flush=True)
        if busy * per > available_memory():
            print(f"WARNING: {busy} busy workers need about {busy * per / 2**30:.1f} GiB, more "
                  "than is available: the cluster's nannies may restart them (fewer "
                  "--workers-cluster, or a machine with more memory)", flush=True)

        small = make_run(SMALL, 2, folder)
        sources = [_sources()]
        _checked(analyse(small, folder / "warmup.nc", ["--workers", "1"], args.fields),
                 "the warm-up")
        sources.append(_sources())

        serial = _checked(analyse(run, folder / "serial.nc", ["--workers", "1"], args.fields),
                          "--workers 1")
        print(f"--workers 1: {serial['seconds']:.1f} s, {serial['cpu_s']:.1f} CPU s  "
              f"({serial['last_line']})", flush=True)
        sources.append(_sources())

        env = {"NUMBA_NUM_THREADS": str(threads)} if threads else {}
        with LocalCluster(n_workers=args.workers_cluster, threads_per_worker=1, processes=True,
                          dashboard_address=":0", env=env) as cluster, Client(cluster) as client:
            address = cluster.scheduler_address
            client.wait_for_workers(args.workers_cluster)
            seen = client.run(_worker_threads)
            report["worker_threads"] = sorted({v["numba_threads"] for v in seen.values()})
            print(f"cluster: {address}, {len(seen)} workers of 1 Dask thread, Numba threads "
                  f"per worker {report['worker_threads']} (NUMBA_NUM_THREADS "
                  f"{env.get('NUMBA_NUM_THREADS', 'not set')}; OMP_NUM_THREADS "
                  f"{sorted({str(v['OMP_NUM_THREADS']) for v in seen.values()})})", flush=True)
            on_cluster = _checked(_timed_on_cluster(client, run, folder / "cluster.nc", address,
                                                    args.fields), "--scheduler")
            if args.warm:
                loads = client.run(_warm_worker, str(small), args.fields)
                print(f"warmed every worker: {min(loads.values()):.1f}-"
                      f"{max(loads.values()):.1f} s each", flush=True)
                warm = _checked(_timed_on_cluster(client, run, folder / "cluster-warm.nc",
                                                  address, args.fields), "--scheduler (warm)")
                report["cluster_warm"] = warm
        print(f"--scheduler ({args.workers_cluster} workers): {on_cluster['seconds']:.1f} s, "
              f"{on_cluster['cpu_s']:.1f} CPU s in its own process and "
              f"{on_cluster['workers_cpu_s']:.1f} in the workers  ({on_cluster['last_line']})",
              flush=True)
        report.update(serial=serial, cluster=on_cluster,
                      speedup=serial["seconds"] / on_cluster["seconds"])
        sources.append(_sources())
        report["sources_changed"] = {
            when: _changed(a, b) for when, a, b in zip(
                ("during the warm-up", "during the serial run",
                 "after the serial run (before or during the cluster's)"),
                sources[:-1], sources[1:], strict=True)}
        result = compare(folder / "cluster.nc", folder / "serial.nc")
        if args.warm:
            again = compare(folder / "cluster-warm.nc", folder / "serial.nc")
            report["warm_all_equal"] = again["all_equal"]
            report["warm_differ"] = [r["name"] for r in again["variables"] if not r["equal"]]
            result["all_equal"] = result["all_equal"] and again["all_equal"]
    report.update(result)
    report["uptime_end"] = _uptime()
    print(report["uptime_end"])
    print()
    print("| variable | dims | equal | values that differ | largest abs. difference "
          "| largest rel. difference | frames that differ |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for r in result["variables"]:
        where = "; ".join(f"{k[10:]} {r[k]}" for k in r if k.startswith("differ_at_")
                          and not k.endswith("_s"))
        count = f"{r.get('n_differ', 0)} of {r.get('size', math.prod(r['shape']))}"
        if r.get("n_nan_mismatch"):
            count += f" ({r['n_nan_mismatch']} NaN where the other is not)"
        cells = [r["name"] + (" (coord)" if r["kind"] == "coord" else ""),
                 ", ".join(r["dims"]) or "-", "yes" if r["equal"] else "NO",
                 r.get("note", count), f"{r.get('max_abs', math.nan):.3g}",
                 f"{r.get('max_rel', math.nan):.3g}", where or "-"]
        print("| " + " | ".join(cells) + " |")
    for line in result["missing"]:
        print(f"missing: {line}")
    for a in result["attrs_differ"]:
        print(f"attribute {a['attr']} differs: {a}")
    for when, files in report["sources_changed"].items():
        if files:
            print(f"WARNING: sources changed {when} ({', '.join(files)}): a process started "
                  "after the change compiles that file's kernels anew (a timed run may include "
                  "the compiling) and may run other code than one started before it; rerun on "
                  "a tree that does not change")
    n_eq = sum(r["equal"] for r in result["variables"])
    print()
    print(f"wall time: --workers 1 {serial['seconds']:.1f} s, --scheduler with "
          f"{args.workers_cluster} workers {on_cluster['seconds']:.1f} s "
          f"({report['speedup']:.2f} x); CPU s: {serial['cpu_s']:.1f} against "
          f"{on_cluster['cpu_s'] + on_cluster['workers_cpu_s']:.1f} "
          f"({on_cluster['cpu_s']:.1f} + {on_cluster['workers_cpu_s']:.1f} in the workers)")
    if args.warm:
        warm = report["cluster_warm"]
        print(f"wall time, the same workers again (warm): {warm['seconds']:.1f} s "
              f"({serial['seconds'] / warm['seconds']:.2f} x), CPU s {warm['cpu_s']:.1f} + "
              f"{warm['workers_cpu_s']:.1f} in the workers; equal to --workers 1: "
              f"{report['warm_all_equal']}" + (f" (differ: {', '.join(report['warm_differ'])})"
                                               if report["warm_differ"] else ""))
    print(f"{n_eq} of {len(result['variables'])} variables equal to the last bit; all equal: "
          f"{result['all_equal']}")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(report, indent=1, default=str) + "\n")
    return 0 if result["all_equal"] else 1


if __name__ == "__main__":
    sys.exit(main())
