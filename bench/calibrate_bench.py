"""Calibration benchmark: where the time of ``flowpost.engine.calibrate`` goes (issue 48).

The case: four synthetic brick-substrate impacts with a known answer (kn 1e5 N/m, en2 0.4,
kt 3.5e4 N/m, mu 0.55), each a brick of random orientation dropped from 20 mm above the plane
at 1.5 m/s, 0.5 m/s sideways (a random direction), 3 rad/s of spin (a random axis), filmed at
1,000 frames/s for 30 ms, 0.2 mm and 2 mrad of Gaussian noise on the poses; made with
dt = 1e-7 s, finer than any replay, and stripped of velocities and initial-state attributes
as a lab's data would be. The fit starts from Table 1's row (en2 0.53, mu 0.46), as
``calibrate(trajectories)`` does.

    python bench/calibrate_bench.py [--workers N] [--anatomy-only] [--seed 48]

It prints

* the anatomy of the problem: unknowns (4 contact parameters, 12 initial-state ones per impact,
  of which 2 per impact have an analytic Jacobian column), replays per evaluation, per Jacobian
  and in the starting search; the CPU time of one replay of each impact at the start, with its
  steps in free flight and near the plane, at the default replay steps (1e-5 s, 2.5e-7 s near the
  plane) and at the data's own ``dt`` attribute (1e-7 s, what the fit used by default before
  issue 48);
* unless ``--anatomy-only``, the fit itself with the defaults (``workers`` every CPU unless
  given): stages, rounds, evaluations and Jacobians per round, replays, CPU time of this process
  and of its workers, wall time, and the estimates against the truth in reported standard
  errors and in per cent.

Last line: ``cpu_minutes: <float>`` (this process and its workers) or, with ``--anatomy-only``,
``replay_cpu_s: <float>`` (the mean replay at the default steps).
"""

from __future__ import annotations

import argparse
import importlib
import math
import resource
import sys
import time

import numpy as np

TRUE = {"kn": 1e5, "en2": 0.4, "kt": 3.5e4, "mu": 0.55}
NOISE = {"position": 2e-4, "orientation": 2e-3}
DATA_DT = 1e-7


def make_impacts(seed=48, n=4):
    """The case's trajectories (xarray.Dataset each), noisy, as a lab would have them."""
    from flowpost import engine
    from flowpost.core import quaternion as quat

    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        a = rng.uniform(0.0, 2.0 * math.pi)
        v = (0.5 * math.cos(a), -1.5, 0.5 * math.sin(a))
        w = rng.normal(size=3)
        w *= 3.0 / np.linalg.norm(w)
        ds = engine.drop_test(height=0.02, orientation=q, velocity=v, angular_velocity=w,
                              contact=TRUE, duration=0.03, dt=DATA_DT, output_interval=1e-3)
        ds = ds.drop_vars(["velocity", "angular_velocity"])
        for key in [k for k in ds.attrs if k.startswith("initial_")]:
            del ds.attrs[key]
        ds.position.values[:] += rng.normal(scale=NOISE["position"], size=ds.position.shape)
        rot = rng.normal(scale=NOISE["orientation"], size=(len(ds.time), 3))
        ds.orientation.values[:] = [
            quat.multiply(quat.from_axis_angle(r / np.linalg.norm(r), np.linalg.norm(r)), q0)
            for r, q0 in zip(rot, ds.orientation.values, strict=True)]
        out.append(ds)
    return out


def _cpu():
    s = resource.getrusage(resource.RUSAGE_SELF)
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime, c.ru_utime + c.ru_stime


def anatomy(data):
    import numba

    from flowpost.engine.dem.system import TABLE1_BRICK_SUBSTRATE, System

    ir = importlib.import_module("flowpost.engine.studies.impact_replay")
    k = len(data)
    print(f"unknowns: 4 contact parameters + {ir.N_STATE} x {k} initial-state = "
          f"{4 + ir.N_STATE * k} ({2 * k} of the state columns analytic: x, z shifts on the "
          "plane)")
    print(f"replays: {k} per evaluation, {(4 + ir.N_STATE - 2) * k} per Jacobian (forward "
          f"differences, 14 per impact), {25 * k + k} in the starting search (5 x 5 grid + "
          "the start)")
    steps = {}
    advance = System.advance

    def counted(self, n):
        steps[self.dt] = steps.get(self.dt, 0) + int(n)
        return advance(self, n)

    theta = ir.theta_of(TABLE1_BRICK_SUBSTRATE.as_dict())
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    System.advance = counted
    mean = {}
    try:
        for label, dt in (("default (dt 1e-5 s, 2.5e-7 s near the plane)", None),
                          ("the data's dt attribute (1e-7 s)", DATA_DT)):
            times = []
            print(f"one replay at Table 1's row, {label}:")
            for j, ds in enumerate(data):
                imp = ir.read_impact(ds, j, "trajectories", "brick_substrate", dt)
                ir._replay(imp, theta, imp.state0)          # warm (compiled kernels loaded)
                steps.clear()
                t0 = time.process_time()
                ir._replay(imp, theta, imp.state0)
                times.append(time.process_time() - t0)
                split = ", ".join(f"{n} at {h:.2g} s" for h, n in sorted(steps.items()))
                print(f"  impact {j}: {times[-1]:.3f} s CPU, {len(imp.frames)} frames "
                      f"({imp.flight} in flight before the contact); steps: {split}")
            mean[label] = float(np.mean(times))
            print(f"  mean {mean[label]:.3f} s")
    finally:
        System.advance = advance
        numba.set_num_threads(threads)
    return list(mean.values())


def fit(data, workers):
    cal = importlib.import_module("flowpost.engine.studies.calibrate")
    events = []
    last = {}

    def progress(p):
        key = (p.stage, p.round)
        if p.batch == (0, 0) or p.batch[0] == p.batch[1]:
            if last.get("key") != key:
                events.append(p)
            else:
                events[-1] = p
            last["key"] = key

    cpu0 = _cpu()
    t0 = time.perf_counter()
    res = cal.calibrate(data, workers=workers, progress=progress)
    wall = time.perf_counter() - t0
    cpu1 = _cpu()
    f = res.brick_substrate
    print(f"fit (workers={workers}): {'converged' if f.success else f.message}")
    prev = None
    for p in events:
        ev = p.evaluations - (prev.evaluations if prev else 0)
        jac = p.jacobians - (prev.jacobians if prev else 0)
        rep = p.replays - (prev.replays if prev else 0)
        print(f"  {p.stage:<6} round {p.round}: {ev} evaluations, {jac} Jacobians, {rep} "
              f"replays; cost {p.cost:.2f}")
        prev = p
    print(f"  in all: {f.evaluations} evaluations, {f.jacobians} Jacobians, {f.replays} replays")
    own, kids = cpu1[0] - cpu0[0], cpu1[1] - cpu0[1]
    print(f"  CPU {own:.1f} s here + {kids:.1f} s in workers = {(own + kids) / 60:.2f} min; "
          f"wall {wall:.1f} s")
    for k in cal.PARAMETERS:
        lo, hi = f.interval[k]
        print(f"  {k:<4}{f.params[k]:<11.5g} truth {TRUE[k]:<8.4g} "
              f"({(f.params[k] - TRUE[k]) / f.stderr[k]:+.2f} s.e., "
              f"{100 * (f.params[k] / TRUE[k] - 1):+.2f} %)  95% [{lo:.5g}, {hi:.5g}] "
              f"{'covers' if lo <= TRUE[k] <= hi else 'MISSES'}")
    return (own + kids) / 60


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", type=int, default=None,
                    help="replay processes of the fit (default every CPU)")
    ap.add_argument("--anatomy-only", action="store_true", help="no fit")
    ap.add_argument("--seed", type=int, default=48)
    args = ap.parse_args(argv)
    t0 = time.process_time()
    data = make_impacts(args.seed)
    print(f"data: {len(data)} impacts made at dt = {DATA_DT:g} s in "
          f"{time.process_time() - t0:.1f} s CPU")
    default, _ = anatomy(data)
    if args.anatomy_only:
        print(f"replay_cpu_s: {default:.4f}")
        return 0
    minutes = fit(data, args.workers)
    print(f"cpu_minutes: {minutes:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
