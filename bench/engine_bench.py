"""Engine benchmark: a dense block of bricks sliding and collapsing on the 45 degree slope.

A block of ``--bricks`` bricks (a lattice in the slope's frame, 2 % gaps, small random tilts,
body length along the slope) is placed on the Table 1 slope and released; after ``--warmup``
steps (contacts formed, the block in motion) ``--steps`` steps are timed. The time split between
the kernels is then measured by calling each kernel alone on the same state.

    python bench/engine_bench.py [--bricks 2000] [--warmup 2000] [--steps 2000]

With ``--scenario FILE --from T0 --until T1`` it times a stretch of a real scenario instead: the
scenario is run to ``T0`` once and its state saved (``flowpost.engine.dem.saved_state``, with
the contact history)
beside the scenario as ``<name>-at-<T0>.state.npz`` (reused later), then ``T0 -> T1`` is timed
from that state, e.g. the reference's flowing phase (0.45-0.8 s) or its piling deposit
(1.0-1.4 s).

With ``--scenario FILE --run RUN.h5 --at T --order {file,morton,shuffled}`` it restarts the
scenario's run RUN.h5 from its
frame nearest ``T`` (positions, orientations, velocities; no contact history, so the first steps
re-form the contacts: ``--warmup`` steps are run before the ``--steps`` timed ones), with the
bricks numbered as in the file, along a Morton curve of their positions, or at random: what the
bodies' numbering (memory locality) is worth on a real flowing or piled state.

``--rest RUN.h5`` only prints the share of bricks at rest in a run file (the bound of the
"bricks at rest" lever).

Beside other work: ``--load K [--quiet-first] [--rounds R]`` (any of the block's options
beside) starts K busy processes (one pure-Python loop each, stopped by their PIDs at the end)
and times ``--threads 1`` and the engine's default (adaptive: ``flowpost.engine.dem.threads``) in
turns, R rounds, each in its own process; ``--quiet-first`` times both once before the load
starts, so that the CPU time per brick-step under load is set against the quiet machine's in
the same run. Last line: ``ratio: <float>``, the default's wall time over one thread's.

    python bench/engine_bench.py --load 2 --quiet-first --bricks 2000 --steps 4000

With ``--baseline REV`` (any of the modes above but ``--rest``) it compares the current tree with
the commit REV, side by side:

    python bench/engine_bench.py --baseline 6686ee1 [--rounds 2] [the bench's other options]

A git worktree of REV is made in the temporary folder (``flowpost-bench-<commit>``; reused
when it is there), then the same command without ``--baseline`` and ``--rounds`` runs as a
separate process in that worktree and in the current tree in turns (baseline, current,
baseline, current, ...), each tree's own ``bench/engine_bench.py`` with ``PYTHONPATH`` set to
that tree, so each imports its own engine (and compiles into its own Numba cache). It prints
each run's ms/step and brick-steps/s, each round's ratio, and last their median.

Last line: ``brick_steps_per_s: <float>``; with ``--baseline``, ``ratio: <float>`` (current over
baseline brick-steps/s, the median of the rounds).
"""

from __future__ import annotations

import argparse
import math
import os
import pathlib
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import numba
import numpy as np
from numba import njit, prange

from flowpost.core import quaternion as quat
from flowpost.engine.dem import _system_kernels as sk
from flowpost.engine.dem._config import JIT_PARALLEL, Bodies, Books, Lists, Track, Work
from flowpost.engine.dem._contact_kernels import (
    CB_COLS,
    CHUNK,
    SCRATCH_ROWS,
    K,
    _pair_chunk,
    _wall_chunk,
    box_box,
    thread_scratch,
)
from flowpost.engine.dem._integrate_kernels import (
    accumulate_dissipation,
    accumulate_wall_dissipation,
    kick,
    kick_drift,
    reduce_forces,
)
from flowpost.engine.dem._neighbour_kernels import (
    _obb_separated,
    body_pair_index,
    build_pairs,
    build_wall_pairs,
)
from flowpost.engine.dem.shapes import brick
from flowpost.engine.dem.system import TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE, System
from flowpost.engine.dem.walls import slope_and_plane


def sliding_block(n_bricks: int, seed: int = 0, gap: float = 0.02, tilt_deg: float = 2.0):
    """Positions and orientations of a lattice block resting on the 45 degree slope."""
    shape = brick()
    outer = shape.outer_dimensions  # length (x), height (y), width (z)
    cell = outer * (1 + gap)
    ns, nz = 10, 10
    nn = math.ceil(n_bricks / (ns * nz))
    theta = math.radians(45.0)
    down = np.array([math.cos(theta), -math.sin(theta), 0.0])  # downslope
    normal = np.array([math.sin(theta), math.cos(theta), 0.0])
    origin = np.array([-0.6, 0.6, 0.0])  # a point of the slope surface
    q_slope = quat.from_axis_angle([0, 0, 1], -theta)
    rng = np.random.default_rng(seed)
    pos, ori = [], []
    for k in range(nn):
        for i in range(ns):
            for j in range(nz):
                if len(pos) == n_bricks:
                    break
                p = (origin + down * (i + 0.5) * cell[0] + normal * ((k + 0.5) * cell[1] + 1e-4)
                     + np.array([0, 0, (j - nz / 2 + 0.5) * cell[2]]))
                axis = rng.normal(size=3)
                tilt = quat.from_axis_angle(axis / np.linalg.norm(axis),
                                            math.radians(tilt_deg) * rng.random())
                pos.append(p)
                ori.append(quat.multiply(q_slope, tilt))
    return shape, np.array(pos), quat.normalise(np.array(ori))


@njit(parallel=True, cache=True)
def _narrow_only(pairs, pos, rot, species, half, rad, counts):
    P = pairs.shape[0]
    nch = (P + 63) // 64
    for ci in prange(nch):
        sc = np.empty((SCRATCH_ROWS, 7))
        cf = np.empty(K, dtype=np.int64)
        cb = np.empty((K, CB_COLS))
        for p in range(ci * 64, min(P, (ci + 1) * 64)):
            i = pairs[p, 0]
            j = pairs[p, 1]
            counts[p] = box_box(i, j, pos, rot, species[i], species[j], half, rad, sc, cf, cb)


@njit(parallel=True, cache=True)
def _sat_only(pairs, pos, rot, species, half, rad, counts):
    """The 15-axis separating-axis test alone (the broad phase's, on the boxes grown by their
    sweep radii): the floor of any narrow phase that picks its features from that test."""
    P = pairs.shape[0]
    nch = (P + 63) // 64
    for ci in prange(nch):
        ea = np.empty(3)
        eb = np.empty(3)
        R = np.empty((3, 3))
        AR = np.empty((3, 3))
        t = np.empty(3)
        for p in range(ci * 64, min(P, (ci + 1) * 64)):
            i = pairs[p, 0]
            j = pairs[p, 1]
            for k in range(3):
                ea[k] = half[species[i], k] + rad[species[i]]
                eb[k] = half[species[j], k] + rad[species[j]]
            counts[p] = 0 if _obb_separated(pos[i], rot[i], ea, pos[j], rot[j], eb, R, AR,
                                            t) else 1


# The time split's force loops: the step's all_forces in two, body pairs and body-wall pairs
# apart, over the engine's own chunks. Not cached: flowpost's guard of Numba's cache
# (flowpost.core.kernel_cache) covers its own packages only, and a cached entry here would carry
# the chunks' code of the day it was compiled.
_SPLIT_JIT = {**JIT_PARALLEL, "cache": False}


@njit(**_SPLIT_JIT)
def pair_forces(params, bodies, props, lists, work):
    """Contact forces of every body pair of ``lists`` (prange over chunks of pairs; each chunk
    makes its own scratch, where the step's ``all_forces`` takes the step loop's; no pair
    skipped: ``work.gap`` is empty)."""
    P = lists.pairs.shape[0]
    nch = (P + CHUNK - 1) // CHUNK
    none = np.empty(0)
    for ci in prange(nch):
        _pair_chunk(ci * CHUNK, min(P, (ci + 1) * CHUNK), 0, params, bodies, props, lists, work,
                    none, thread_scratch(1))


@njit(**_SPLIT_JIT)
def wall_forces(params, bodies, props, walls, lists, work):
    """Contact forces of every body-wall pair of ``lists`` (prange over chunks; scratch as in
    :func:`pair_forces`)."""
    P = lists.wpairs.shape[0]
    nch = (P + CHUNK - 1) // CHUNK
    for ci in prange(nch):
        _wall_chunk(ci * CHUNK, min(P, (ci + 1) * CHUNK), 0, params, bodies, props, walls, lists,
                    work, thread_scratch(1))


def skipped_share(s):
    """Share of the listed body pairs that the separation bound lets the step skip now."""
    from flowpost.engine.dem._config import EDGE_MARGIN
    from flowpost.engine.dem._gap_kernels import pair_gaps

    gap = np.empty(len(s.pairs))
    pair_gaps(s.pairs, s.xref, s.rref, s.species, s.half, s.rad, gap)
    moved = np.sqrt(s.disp2)
    skip = (s.cnt == 0) & (moved[s.pairs[:, 0]] + moved[s.pairs[:, 1]] < gap - EDGE_MARGIN)
    return float(skip.mean()) if len(skip) else 0.0


def _best(f, repeat=5):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return min(ts)


def _timed_advance(s, steps):
    """Advance ``s`` by ``steps``: (result, wall s, CPU s, load average before)."""
    load = os.getloadavg()[0]
    t = time.perf_counter()
    c = time.process_time()
    res = s.advance(steps)
    wall = time.perf_counter() - t
    cpu = time.process_time() - c
    if res.unstable:
        raise SystemExit("the timed stretch became unstable")
    return res, wall, cpu, load


def scenario_stretch(path, t0, t1, split=False):
    """Time ``t0 -> t1`` s of a scenario, from its state at ``t0`` (made once and kept)."""
    import pathlib

    from flowpost import engine
    from flowpost.engine.dem.saved_state import read_state, save_state, system_from_state
    from flowpost.engine.run.simulate import build_system

    sc = engine.load_scenario(path)
    cache = pathlib.Path(path).with_name(f"{sc.name}-at-{t0:g}.state.npz")
    if cache.exists():
        st = read_state(cache)
        s = system_from_state(st, list(sc.shapes), list(sc.walls), sc.brick_brick,
                              sc.brick_substrate, sc.time.dt, skin=sc.output.skin,
                              segment_edges=sc.output.segment_edges,
                              wall_contacts=sc.wall_contacts)
        # Walls removed at t = 0 (the examples' box floor) are gone again; a wall removed
        # between 0 and t0 would come back: not a case of the examples.
    else:
        s = build_system(sc)
        t = time.perf_counter()
        s.advance(int(round(t0 / sc.time.dt)))
        print(f"ran to {t0} s in {time.perf_counter() - t:.0f} s; state kept in {cache}")
        save_state(s, cache, meta={"scenario": str(path), "time": t0})
    steps = int(round((t1 - t0) / sc.time.dt))
    res, wall, cpu, load = _timed_advance(s, steps)
    n = len(s.pos)
    print(f"{sc.name} {t0}-{t1} s: {n} bricks, threads {numba.get_num_threads()}, {steps} steps, "
          f"{wall:.1f} s wall, {cpu:.1f} s CPU; load average {load:.1f}; pairs {len(s.pairs)}, "
          f"sub-contacts {s.n_contacts()}, rebuilds {res.rebuilds}")
    if split:
        time_split(s, wall / steps, steps / max(res.rebuilds, 1))
    print(f"brick_steps_per_s: {n * steps / wall:.4g}")


def time_split(s, per_step, rebuild_every):
    """Each kernel alone on the current state of ``s``, best of 5 (history buffers are scratch
    copies); ``per_step`` the measured s/step, ``rebuild_every`` steps between list builds."""
    n = len(s.pos)
    wa = s.wall_arrays
    P = len(s.pairs)
    pf = np.zeros((P, 9))
    pe = np.zeros((P, 4))
    ovf = np.zeros(P, dtype=np.bool_)
    W = len(s.wpairs)
    wpf = np.zeros((W, 9))
    wpe = np.zeros((W, 4))
    wovf = np.zeros(W, dtype=np.bool_)
    f2, s2, c2 = sk.new_slots(P)
    wf2, ws2, wc2 = sk.new_slots(W)
    counts = np.zeros(P, dtype=np.int64)
    pos_c, vel_c, L_c, q_c, R_c = (s.pos.copy(), s.vel.copy(), s.angmom.copy(), s.quat.copy(),
                                   s.rot.copy())
    w_c, F_c, T_c = s.omg.copy(), s.force.copy(), s.torque.copy()
    disp2 = np.zeros(n)
    # the system's own shapes: a wall class of its own (the release box) books columns 4 and 5
    diss = np.zeros_like(s.diss)
    seg = np.zeros_like(s.seg)
    # The touching pairs alone, with their history in arrays of their own: what the narrow
    # phase and the contact law cost where the contacts are, and how much of the law's time is
    # the reach into the full list's history arrays (one block of K slots per listed pair).
    touch = s.cnt > 0
    tp = np.ascontiguousarray(s.pairs[touch])
    tfeat, tslot, tcnt = (np.ascontiguousarray(a[touch]) for a in (s.feat, s.slot, s.cnt))
    tf2, ts2, tc2 = sk.new_slots(len(tp))
    tcounts = np.zeros(len(tp), dtype=np.int64)
    tpf, tpe, tovf = np.zeros((len(tp), 9)), np.zeros((len(tp), 4)), np.zeros(len(tp), bool)
    # The kernels' argument groups: the system's own, the history to write and the forces in
    # the scratch arrays above.
    params, props, walls = s._params(), s._props(), s._walls()
    bodies = s._bodies()
    copies = Bodies(pos=pos_c, vel=vel_c, angmom=L_c, quat=q_c, rot=R_c, omg=w_c, force=F_c,
                    torque=T_c)
    track = Track(xref=s.xref, rref=s.rref, disp2=disp2, moved=np.zeros(n))
    books = Books(diss=diss, seg=seg, seg_x0=s.seg_x0, seg_w=s.seg_w)
    none = np.empty(0)
    lists = Lists(pairs=s.pairs, boff=s.boff, bent=s.bent, feat=s.feat, slot=s.slot,
                  cnt=s.cnt, feat2=f2, slot2=s2, cnt2=c2, wpairs=s.wpairs, woff=s.woff,
                  wfeat=s.wfeat, wslot=s.wslot, wcnt=s.wcnt, wfeat2=wf2, wslot2=ws2, wcnt2=wc2)
    work = Work(pf=pf, pe=pe, ovf=ovf, gap=none, wpf=wpf, wpe=wpe, wovf=wovf)
    touching = lists._replace(pairs=tp, feat=tfeat, slot=tslot, cnt=tcnt, feat2=tf2,
                              slot2=ts2, cnt2=tc2)
    tw = work._replace(pf=tpf, pe=tpe, ovf=tovf)
    parts = {
        "broad phase (pair list + wall list + CSR), per rebuild": lambda: (
            build_pairs(s.pos, s.brad, s.skin, s.rot, s.bext), body_pair_index(s.pairs, n),
            build_wall_pairs(s.pos, s.brad, s.skin, wa.wtype, wa.wdata, s.wactive, wa.lo,
                             wa.hi)),
        f"broad phase: the wall list alone ({len(wa.wtype)} wall elements), per rebuild": lambda: (
            build_wall_pairs(s.pos, s.brad, s.skin, wa.wtype, wa.wdata, s.wactive, wa.lo,
                             wa.hi)),
        "broad phase: the wall list, every body against every element, per rebuild": lambda: (
            build_wall_pairs(s.pos, s.brad, s.skin, wa.wtype, wa.wdata, s.wactive, wa.lo,
                             wa.hi, 10**9)),
        "narrow phase alone (brick-brick detection)": lambda: _narrow_only(
            s.pairs, s.pos, s.rot, s.species, s.half, s.rad, counts),
        "brick-brick detection + contact law": lambda: pair_forces(
            params, bodies, props, lists, work),
        "brick-substrate detection + contact law": lambda: wall_forces(
            params, bodies, props, walls, lists, work),
        f"narrow phase alone, the {int(np.count_nonzero(s.cnt))} touching pairs only": lambda: (
            _narrow_only(tp, s.pos, s.rot, s.species, s.half, s.rad, tcounts)),
        "separating-axis test alone, the touching pairs only": lambda: (
            _sat_only(tp, s.pos, s.rot, s.species, s.half, s.rad, tcounts)),
        "detection + contact law, the touching pairs only, their history compact": lambda: (
            pair_forces(params, bodies, props, touching, tw)),
        "reduction per body + gravity": lambda: reduce_forces(
            copies, props, lists, work, s.gravity),
        "integration (kick-drift + kick)": lambda: (
            kick_drift(copies, props, track, 0.0), kick(copies, props, 0.0)),
        "energy accumulation": lambda: (
            accumulate_dissipation(pe, 2, books),
            accumulate_wall_dissipation(wpe, s.wpairs, s.wclass, books)),
    }
    print(f"time split (best of 5, ms; share of the measured {per_step * 1e3:.3f} ms/step):")
    for name, f in parts.items():
        f()
        ms = _best(f) * 1e3
        if name.startswith("broad phase"):
            print(f"  {name}: {ms:.3f} ms, every {rebuild_every:.0f} steps -> "
                  f"{ms / rebuild_every:.3f} ms/step ({ms / rebuild_every / per_step / 10:.1f} %)")
        else:
            print(f"  {name}: {ms:.3f} ms ({ms / per_step / 10:.1f} %)")


def frame_restart(path, run_file, at, order, warmup, steps, split=False, seed=0):
    """Time ``steps`` steps from the frame of ``run_file`` nearest ``at`` s, the bricks numbered
    by ``order`` (see the module docstring)."""
    import h5py

    from flowpost import engine
    from flowpost.geometry._alpha_kernels import morton_codes

    with h5py.File(run_file, "r") as f:
        g = f["particles/bricks"]
        times = g["position/time"][:]
        k = int(np.abs(times - at).argmin())
        pos = g["position/value"][k]
        ori = g["orientation/value"][k]
        vel = g["velocity/value"][k]
        omg = g["angular_velocity/value"][k]
        species = g["species"][:].astype(np.int64)
    sc = engine.load_scenario(path)
    if len(sc.bricks.position) != len(pos):
        raise SystemExit(f"{run_file} has {len(pos)} bricks; {path} makes another number")
    if order == "morton":
        perm = np.argsort(morton_codes(pos), kind="stable")
    elif order == "shuffled":
        perm = np.random.default_rng(seed).permutation(len(pos))
    else:
        perm = np.arange(len(pos))
    # the walls the run had removed by then are removed again at the first step
    s = System(list(sc.shapes), species[perm], pos[perm], ori[perm], vel[perm], omg[perm],
               list(sc.walls), sc.brick_brick, sc.brick_substrate, sc.time.dt,
               skin=sc.output.skin, segment_edges=sc.output.segment_edges,
               wall_contacts=sc.wall_contacts)
    s.advance(warmup)
    res, wall, cpu, load = _timed_advance(s, steps)
    n = len(pos)
    gap = np.abs(np.diff(s.pairs, axis=1)).ravel()
    print(f"{run_file} at {times[k]:.2f} s, order {order}: {n} bricks, threads "
          f"{numba.get_num_threads()}, {steps} steps after {warmup}, {wall:.1f} s wall, "
          f"{cpu:.1f} s CPU; load average {load:.1f}; pairs {len(s.pairs)} (median index gap "
          f"{np.median(gap):.0f}), touching {int(np.count_nonzero(s.cnt))}, rebuilds "
          f"{res.rebuilds}")
    if split:
        print(f"pairs the separation bound skips at this step: {skipped_share(s):.1%} of the "
              "list")
        time_split(s, wall / steps, steps / max(res.rebuilds, 1))
    print(f"brick_steps_per_s: {n * steps / wall:.4g}")


def rest_share(run_file, half_diagonal=0.0179):
    """Share of (brick, frame) of a run file whose every point moves slower than 1 mm/s and
    1 cm/s (``|v| + |omega| half_diagonal``, m: 17.9 mm for the paper's brick)."""
    import h5py

    with h5py.File(run_file, "r") as f:
        g = f["particles/bricks"]
        t = g["velocity/time"][:]
        v = np.linalg.norm(g["velocity/value"][:], axis=2)
        w = np.linalg.norm(g["angular_velocity/value"][:], axis=2)
    u = v + w * half_diagonal
    for thr in (1e-3, 1e-2):
        rest = (u < thr).mean(axis=1)
        at = " ".join(f"{tt:.1f} s: {r:.2f}" for tt, r in zip(t[::20], rest[::20], strict=True))
        print(f"below {thr * 1e3:g} mm/s: {rest.mean():.3f} of (brick, frame) over {len(t)} "
              f"frames, {rest[t >= 1.0].mean():.3f} after 1.0 s; by time: {at}")


#: The options of the comparison itself, left out of the command the two trees run.
_BASELINE_OPTIONS = ("--baseline", "--rounds")


def without_options(argv, names=_BASELINE_OPTIONS):
    """``argv`` less the options ``names`` and their values (``--name V`` or ``--name=V``).

    Examples
    --------
    >>> without_options(["--bricks", "500", "--baseline", "abc", "--rounds=3"])
    ['--bricks', '500']
    """
    out = []
    skip = False
    for a in argv:
        if skip:
            skip = False
        elif a in names:
            skip = True
        elif not a.startswith(tuple(n + "=" for n in names)):
            out.append(a)
    return out


def _busy_processes(k):
    """Start ``k`` processes that keep a core busy (a pure-Python loop each); their PIDs."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            for _ in range(k)]


def _timed_child(argv, threads):
    """Run the bench in a child on ``threads`` ('1' or 'default'): (wall ms/step, CPU ms/step
    of all its threads, bricks, the adaptive governor's line or '')."""
    env = dict(os.environ, ENGINE_BENCH_CHILD="1")
    out = subprocess.run([sys.executable, __file__, *argv, "--threads", threads],
                         capture_output=True, text=True, env=env)
    if out.returncode != 0:
        raise SystemExit(f"the bench child failed ({threads} threads):\n{out.stderr[-2000:]}")
    line = next(ln for ln in out.stdout.splitlines() if ln.startswith("result:"))
    vals = dict(kv.split("=") for kv in line.split()[1:])
    gov = next((ln for ln in out.stdout.splitlines() if ln.startswith("adaptive")), "")
    return float(vals["wall_ms"]), float(vals["cpu_ms"]), int(vals["bricks"]), gov


def beside_load(k, argv, rounds, quiet_first):
    """Time ``--threads 1`` and the default in turns, each in a child process, beside ``k``
    busy processes (started here and stopped by their PIDs at the end, also on an error or
    Ctrl-C); with ``quiet_first``, both once before the busy processes start. Prints each run
    and the medians: the default's wall time over one thread's, and its CPU time per
    brick-step over the quiet one's."""
    rows = []

    def one(label, threads):
        wall, cpu, n, gov = _timed_child(argv, threads)
        rows.append((label, threads, wall, cpu, n))
        print(f"{label:>6} {threads:>7} threads: {wall:8.3f} ms/step wall, {cpu:8.3f} ms/step "
              f"CPU, {cpu * 1e3 / n:6.3f} core-us per brick-step; load average "
              f"{os.getloadavg()[0]:.1f}{'; ' + gov if gov else ''}", flush=True)

    if quiet_first:
        for threads in ("1", "default"):
            one("quiet", threads)
    procs = _busy_processes(k)
    print(f"{k} busy processes started: PIDs {' '.join(str(p.pid) for p in procs)}", flush=True)
    try:
        time.sleep(2.0 if k else 0.0)
        for _ in range(rounds):
            for threads in ("1", "default"):
                one("load", threads)
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait()
        print(f"busy processes stopped: {' '.join(str(p.pid) for p in procs)}")

    def med(label, threads, col):
        v = [r[col] for r in rows if r[0] == label and r[1] == threads]
        return statistics.median(v) if v else math.nan

    ratio = med("load", "default", 2) / med("load", "1", 2)
    print(f"under load {k}: default / one thread wall time: {ratio:.3f} (median of {rounds})")
    if quiet_first:
        q1, qd = med("quiet", "1", 2), med("quiet", "default", 2)
        cpu_ratio = med("load", "default", 3) / med("quiet", "default", 3)
        print(f"quiet: one thread / default wall time (the default's speed-up): {q1 / qd:.3f}")
        print(f"default's CPU per brick-step under load over quiet: {cpu_ratio:.3f}")
    print(f"ratio: {ratio:.4g}")


def parse_run(text):
    """``(ms_per_step, brick_steps_per_s)`` of a bench run's output; ms/step is None where the
    mode does not print it (the scenario stretch: its brick-steps/s says the same)."""
    last = [ln for ln in text.splitlines() if ln.startswith("brick_steps_per_s:")]
    if not last:
        raise ValueError("no 'brick_steps_per_s:' line in the output")
    rate = float(last[-1].split(":", 1)[1])
    ms = re.search(r"([0-9.]+) ms/step wall", text)
    return (float(ms.group(1)) if ms else None), rate


def baseline_worktree(rev, repo):
    """A worktree of ``rev`` (a commit of the repository ``repo``) in the temporary folder:
    ``(path, commit)``; one already there at that commit is reused."""
    def git(*a, cwd=repo):
        return subprocess.run(["git", *a], cwd=cwd, check=True, capture_output=True,
                              text=True).stdout.strip()

    try:
        commit = git("rev-parse", "--verify", f"{rev}^{{commit}}")
    except subprocess.CalledProcessError as e:
        raise SystemExit(f"--baseline {rev}: not a commit of {repo} ({e.stderr.strip()})") from e
    path = pathlib.Path(tempfile.gettempdir()) / f"flowpost-bench-{commit[:12]}"
    if path.exists():
        try:
            if git("rev-parse", "HEAD", cwd=path) == commit:
                return path, commit
        except subprocess.CalledProcessError:
            pass
        raise SystemExit(f"--baseline {rev}: {path} exists and is not a worktree of {commit[:12]}; "
                         "remove it (git worktree remove) and run again")
    git("worktree", "add", "--detach", str(path), commit)
    return path, commit


def compare(rev, argv, rounds):
    """Run the bench ``argv`` in a worktree of ``rev`` and in this tree in turns; print each
    run, each round's ratio (current over baseline brick-steps/s) and their median."""
    here = pathlib.Path(__file__).resolve().parents[1]
    base, commit = baseline_worktree(rev, here)
    trees = (("baseline", base), ("current", here))
    print(f"baseline {rev} = {commit[:12]} in {base}; current {here}; command: "
          f"python bench/engine_bench.py {' '.join(argv)}; threads "
          f"{os.environ.get('NUMBA_NUM_THREADS', 'numba default')}", flush=True)
    rates = {"baseline": [], "current": []}
    for r in range(1, rounds + 1):
        for name, tree in trees:
            env = dict(os.environ, PYTHONPATH=str(tree))
            load = os.getloadavg()[0]
            done = subprocess.run([sys.executable, str(tree / "bench" / "engine_bench.py"), *argv],
                                  cwd=tree, env=env, capture_output=True, text=True)
            if done.returncode != 0:
                tail = "\n".join((done.stdout + done.stderr).splitlines()[-20:])
                raise SystemExit(f"the {name} run failed (exit {done.returncode}):\n{tail}")
            ms, rate = parse_run(done.stdout)
            rates[name].append(rate)
            step = f"{ms:.3f} ms/step, " if ms is not None else ""
            print(f"round {r} {name}: {step}brick_steps_per_s {rate:.4g} (load average "
                  f"{load:.1f} at its start)", flush=True)
        print(f"round {r} ratio current/baseline: {rates['current'][-1] / rates['baseline'][-1]:.3f}",
              flush=True)
    ratios = [c / b for c, b in zip(rates["current"], rates["baseline"], strict=True)]
    print(f"median brick_steps_per_s: baseline {statistics.median(rates['baseline']):.4g}, "
          f"current {statistics.median(rates['current']):.4g}")
    print(f"ratio: {statistics.median(ratios):.4g}")


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bricks", type=int, default=2000)
    ap.add_argument("--warmup", type=int, default=2000)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--chunksize", type=int, default=0,
                    help="numba.set_parallel_chunksize for the parallel loops (0: static halves)")
    ap.add_argument("--scenario", default=None, help="time a stretch of this scenario instead")
    ap.add_argument("--from", dest="t0", type=float, default=0.0, help="start of the stretch, s")
    ap.add_argument("--until", dest="t1", type=float, default=0.01, help="end of the stretch, s")
    ap.add_argument("--run", default=None, help="restart from a frame of this run file instead")
    ap.add_argument("--at", type=float, default=1.0, help="the frame's time, s (with --run)")
    ap.add_argument("--order", choices=("file", "morton", "shuffled"), default="file",
                    help="the bricks' numbering (with --run)")
    ap.add_argument("--split", action="store_true",
                    help="with --run or --scenario: also the kernels' time split on the last state")
    ap.add_argument("--rest", default=None, metavar="RUN.h5",
                    help="only print the share of bricks at rest in a run file")
    ap.add_argument("--baseline", default=None, metavar="REV",
                    help="compare with the commit REV: the same command in a worktree of it and "
                         "in this tree, in turns (see the module docstring)")
    ap.add_argument("--threads", default=None, metavar="N|default",
                    help="engine threads: a number (fixed), or 'default' (the adaptive default "
                         "of flowpost simulate); unset: Numba's count, fixed")
    ap.add_argument("--load", type=int, default=None, metavar="K",
                    help="run K busy processes beside the bench and time --threads 1 and the "
                         "default in turns (see 'Beside other work' in the module docstring)")
    ap.add_argument("--quiet-first", action="store_true",
                    help="with --load: time both once before the busy processes start")
    ap.add_argument("--rounds", type=int, default=2,
                    help="with --baseline: runs of each tree (default 2)")
    args = ap.parse_args(argv)
    if args.baseline is not None:
        if args.rest is not None:
            ap.error("--baseline compares timed runs; --rest times nothing")
        if args.rounds < 1:
            ap.error(f"--rounds {args.rounds}: expected at least 1")
        compare(args.baseline, without_options(argv), args.rounds)
        return
    if args.load is not None:
        if args.load < 0 or args.rounds < 1:
            ap.error(f"--load {args.load} --rounds {args.rounds}: expected K >= 0, rounds >= 1")
        beside_load(args.load, without_options([a for a in argv if a != "--quiet-first"],
                                               ("--load", "--rounds", "--threads")),
                    args.rounds, args.quiet_first)
        return
    if args.rest is not None:
        rest_share(args.rest)
        return
    if args.threads is not None:
        from flowpost.engine.dem.threads import set_threads

        set_threads(None if args.threads == "default" else int(args.threads))
    numba.set_parallel_chunksize(args.chunksize)
    if args.run is not None:
        if args.scenario is None:
            ap.error("--run needs --scenario, the scenario file that made the run")
        frame_restart(args.scenario, args.run, args.at, args.order, args.warmup, args.steps,
                      split=args.split)
        return
    if args.scenario is not None:
        if not args.t1 > args.t0 >= 0:
            ap.error(f"--from {args.t0} --until {args.t1}: expected 0 <= from < until")
        scenario_stretch(args.scenario, args.t0, args.t1, split=args.split)
        return
    shape, pos, ori = sliding_block(args.bricks)
    n = len(pos)
    zeros = np.zeros((n, 3))
    s = System([shape], np.zeros(n, dtype=np.int64), pos, ori, zeros, zeros,
               list(slope_and_plane(45.0)), TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE, 5e-6)
    t = time.perf_counter()
    s.advance(args.warmup)
    print(f"warm-up: {args.warmup} steps in {time.perf_counter() - t:.1f} s (compile included)")
    r0 = s.rebuilds
    load = os.getloadavg()[0]
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    t = time.perf_counter()
    c = time.process_time()
    res = s.advance(args.steps)
    wall = time.perf_counter() - t
    cpu = time.process_time() - c
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults
    if res.unstable:
        raise SystemExit("benchmark run unstable")
    vmean = np.linalg.norm(s.vel, axis=1).mean()
    bb, bs = s.n_contacts()
    active = int(np.count_nonzero(s.cnt))
    print(f"bricks {n}, threads {numba.get_num_threads()}, steps {args.steps}, "
          f"{wall / args.steps * 1e3:.3f} ms/step wall, {cpu / args.steps * 1e3:.3f} ms/step CPU "
          f"(all threads); load average {load:.1f} on {os.cpu_count()} cores")
    print(f"CPU-time rate: {n * args.steps / cpu:.4g} brick-steps per CPU second "
          "(what one uncontended core would do; spin-waiting threads count as busy)")
    print(f"mean speed {vmean:.3f} m/s; body pairs in the Verlet list {len(s.pairs)}, "
          f"touching {active}; sub-contacts brick-brick {bb}, brick-substrate {bs}; "
          f"rebuilds {s.rebuilds - r0} in {args.steps} steps; overflow {s.overflow}")
    print(f"minor page faults in the timed steps: {faults} (memory the step loop maps afresh)")
    print(f"pairs the separation bound skips at this step: {skipped_share(s):.1%} of the list")
    from flowpost.engine.dem.threads import governor

    gov = governor()
    if gov is not None:
        print(f"adaptive threads: {gov.chunks} chunks, {gov.switches} switches, on "
              f"{gov.current} thread(s) at the end")
    if args.load is None and os.environ.get("ENGINE_BENCH_CHILD"):
        print(f"result: wall_ms={wall / args.steps * 1e3:.6g} cpu_ms={cpu / args.steps * 1e3:.6g} "
              f"bricks={n}")
        return
    time_split(s, wall / args.steps, args.steps / max(s.rebuilds - r0, 1))
    print(f"brick_steps_per_s: {n * args.steps / wall:.4g}")


if __name__ == "__main__":
    main()
