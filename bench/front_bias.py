"""Bias of the front and tail of Appendix A1 against the smoothing (issue 14); prints Markdown.

Synthetic front (``--synthetic``): ``flowpost.data.make_moving_front`` with the paper's
kinematics, 6,000 particles, frames every 0.01 s for 2 s: the front starts at rest at
X = -1.8 m, accelerates at 7 m/s^2 on the slope to 5.0 m/s at X = 0 and decelerates at
4.5 m/s^2 on the plane; the tail starts at -2.2 m and accelerates at 4 m/s^2 (4.2 m/s at X = 0);
30 stray particles spread over 0.3 m ahead of the front. The truth is the mass's exact ends and
their speeds; the table gives the largest errors over all frames.

Run files (``RUN.h5 ...``): the largest lead of X_max over the front-most kept particle (and of
the rear-most kept particle over X_min) at any frame, with the eviction of ``flowpost analyse``
(radius 0.03 m) and 0.01 m segments.

Front on the plane (``--plane``, issue 27): the bias of ``flowpost.fronts.front.front_on_plane`` (Fig.
5b) against a known front on the horizontal plane with the paper's three stages (Sect. 3.3 [24]):
2.2 m/s at X = 0, a deceleration of 5 m/s^2 to X = 0.2 m, 1.05 m/s^2 to 0.6 m, 5 m/s^2 again
("the same rate of deceleration as in the first stage") to rest at X = 0.8 m (0.64 s on the
plane). Frames every 0.01 s from 0.1 s before the arrival (at 2.2 m/s) to 0.2 s after the stop,
the arrival at a random phase between frames; per-frame jitter like the real front's: uniform in
+-1 cm, and at 15 % of the frames a dip of 1-2.5 cm back (steps of -3.3 to +5.1 cm between
frames), frozen once the front is at rest (a deposit's front-most particle no longer moves). The
curve ends at the first frame at or after the true stop (what ``flowpost.energy.stop_time`` gives a
run). Errors are taken over every frame of the curve, against the truth at that frame's time.

    python bench/front_bias.py --synthetic [--plane] [RUN.h5 ...]
"""

from __future__ import annotations

import argparse

import numpy as np

import flowpost as fp
from flowpost.data import make_moving_front
from flowpost.fronts.front import PLANE_BANDWIDTH, front_on_plane, particle_front, smooth_curve, track_front
from flowpost.fronts.lowess import lowess_2d

SEGMENT = 0.01
THRESHOLD = 5.0


def methods(dt: float):
    """(label, function of (raw density, x, kept) -> track_front Dataset)."""
    w = SEGMENT
    out = [("surface, frac = 0.01 (before issue 14)",
            lambda d: track_front(lowess_2d(d, frac=0.01), THRESHOLD))]
    for kx, kt in ((2, 2), (3, 3), (5, 5), (3, 0.5)):
        out.append((f"surface, bandwidth ({kx:g} segments, {kt:g} frames)",
                    lambda d, kx=kx, kt=kt: track_front(lowess_2d(d, bandwidth=(kx * w, kt * dt)),
                                                        THRESHOLD)))
    out.append(("raw crossings, not smoothed", lambda d: track_front(d, THRESHOLD)))
    for kt in (2, 3, 5, 10):
        for it in (0, 2):
            out.append((f"raw crossings, time bandwidth {kt:g} frames, {it} iterations",
                        lambda d, kt=kt, it=it: track_front(d, THRESHOLD,
                                                            smooth_bandwidth=kt * dt,
                                                            iterations=it)))
    out = [(label, lambda d, x, k, fn=fn: fn(d)) for label, fn in out]
    for kt in (0, 2, 3, 5):
        out.append((f"particle window, time bandwidth {kt:g} frames",
                    lambda d, x, k, kt=kt: particle_front(
                        x, d.time.values, THRESHOLD, SEGMENT, kept=k,
                        smooth_bandwidth=kt * dt if kt else None)))
    return out


def synthetic_front(seed: int = 0):
    return make_moving_front(n_particles=6000, n_frames=201, dt=0.01, x_tail0=-2.2,
                             x_front0=-1.8, v_tail=0.0, v_front=0.0, accel=(4.0, 7.0),
                             decel=4.5, n_stray=30, stray_spread=0.3, seed=seed)


def synthetic_table(seeds=(0, 1, 2)) -> None:
    print("| method | front lead, max (m) | front error, max (m) | tail error, max (m) | "
          "front speed error, max (% of 5 m/s) | tail speed error, max (% of 4.2 m/s) |")
    print("|---|---|---|---|---|---|")
    rows = {}
    for seed in seeds:
        m = synthetic_front(seed)
        raw = fp.x_density(m.x, m.time, bin_width=SEGMENT)
        peak_f, peak_t = float(m.front_speed.max()), float(m.tail_speed.max())
        for label, fn in methods(0.01):
            ds = fn(raw, m.x, None)
            e_f = ds.x_max.values - m.front
            e_t = ds.x_min.values - m.tail
            row = (np.nanmax(e_f), np.nanmax(np.abs(e_f)), np.nanmax(np.abs(e_t)),
                   100 * np.nanmax(np.abs(ds.v_front.values - m.front_speed)) / peak_f,
                   100 * np.nanmax(np.abs(ds.v_tail.values - m.tail_speed)) / peak_t)
            rows[label] = np.maximum(rows.get(label, row), row)
    for label, r in rows.items():
        print(f"| {label} | {r[0]:.4f} | {r[1]:.4f} | {r[2]:.4f} | {r[3]:.1f} | {r[4]:.1f} |")


def kept_positions(path, radius: float = 0.03):
    with fp.open_run(path) as run:
        x = run.trajectory("position")[:, :, 0]
        kept = np.zeros(x.shape, bool)
        for i in range(run.n_frames):
            fr = run.frame(i)
            present = np.ones(run.n_particles, bool) if fr.present is None else fr.present
            kept[i, present] = fp.evict_isolated(fr.position[present], radius)
        return run.time, np.where(kept, x, 0.0), kept


def run_table(paths) -> None:
    print("| run | method | front lead over the front-most kept particle, max (m) | "
          "tail lead behind the rear-most kept particle, max (m) |")
    print("|---|---|---|---|")
    for path in paths:
        time, x, kept = kept_positions(path)
        raw = fp.x_density(x, time, bin_width=SEGMENT, kept=kept)
        first = np.where(kept, x, np.inf).min(axis=1)
        last = np.where(kept, x, -np.inf).max(axis=1)
        dt = float(np.median(np.diff(time)))
        for label, fn in methods(dt):
            ds = fn(raw, x, kept)
            lead = np.nanmax(ds.x_max.values - last)
            lag = np.nanmax(first - ds.x_min.values)
            print(f"| {path} | {label} | {lead:.4f} | {lag:.4f} |")


# the plane's three stages: (deceleration m/s^2, X where it ends m); 2.2 m/s at X = 0
PLANE_V0 = 2.2
PLANE_STAGES = ((5.0, 0.2), (1.05, 0.6), (5.0, 0.8))
FRAME = 0.01


def plane_truth(t):
    """Front position (m from the transition line) and velocity (m/s) at times t (s) after its
    arrival at X = 0 (before it: 2.2 m/s on the slope), and the time of the stop (s)."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    x, v = PLANE_V0 * t, np.full(t.shape, PLANE_V0)
    t0, x0, v0 = 0.0, 0.0, PLANE_V0
    for a, x_end in PLANE_STAGES:
        v_end = np.sqrt(max(v0 ** 2 - 2 * a * (x_end - x0), 0.0))
        t_end = t0 + (v0 - v_end) / a
        s = np.clip(t - t0, 0.0, t_end - t0)
        here = t >= t0
        x[here] = (x0 + v0 * s - 0.5 * a * s ** 2)[here]
        v[here] = (v0 - a * s)[here]
        t0, x0, v0 = t_end, x_end, v_end
    v[t >= t0] = 0.0
    return x, v, t0


def plane_front(seed: int, jitter: bool = True):
    """(time, raw front, true front, true velocity, stop frame time) of one synthetic run."""
    rng = np.random.default_rng(seed)
    _, _, t_stop = plane_truth(0.0)
    phase = rng.uniform(0.0, FRAME)
    time = np.arange(-0.1 - phase, t_stop + 0.2, FRAME)
    x, v, _ = plane_truth(time)
    if jitter:
        e = rng.uniform(-0.01, 0.01, len(time))
        e -= np.where(rng.random(len(time)) < 0.15, rng.uniform(0.01, 0.025, len(time)), 0.0)
        rest = np.flatnonzero(time >= t_stop)
        e[rest] = e[rest[0]]
        x = x + e
    stop = float(time[time >= t_stop][0])
    return time, x, plane_truth(time)[0], v, stop


def plane_errors(time, raw, x_true, v_true, stop, bandwidth):
    curve = front_on_plane(time, raw, stop_time=stop, bandwidth=bandwidth)
    k = np.searchsorted(time, curve.time.values)
    ev = curve.velocity.values - v_true[k]
    ex = curve.x.values - x_true[k]
    t = curve.time.values
    mid = (t - t[0] > bandwidth) & (t[-1] - t > bandwidth)
    return ev, ex, mid, curve


def plane_table(seeds=range(10), bandwidths=(0.02, 0.03, 0.04, 0.05, 0.06, 0.08, 0.1)) -> None:
    print(f"| bandwidth (s) | no jitter: velocity error, max (m/s) | no jitter, more than one "
          f"bandwidth from the ends (m/s) | jitter: velocity error, max (m/s) | max (% of "
          f"{PLANE_V0} m/s) | r.m.s. (m/s) | r.m.s. (%) | max, more than one bandwidth from "
          "the ends (m/s) |")
    print("|---|---|---|---|---|---|---|---|")
    runs = [plane_front(s) for s in seeds]
    for h in bandwidths:
        ev0, _, mid0, _ = plane_errors(*plane_front(seeds[0], jitter=False), h)
        ev, ex, mid = [np.concatenate(c) for c in
                       zip(*(plane_errors(*r, h)[:3] for r in runs), strict=True)]
        bold = "**" if h == PLANE_BANDWIDTH else ""
        cells = (np.abs(ev0).max(), np.abs(ev0[mid0]).max(), np.abs(ev).max(),
                 100 * np.abs(ev).max() / PLANE_V0, np.sqrt(np.mean(ev ** 2)),
                 100 * np.sqrt(np.mean(ev ** 2)) / PLANE_V0, np.abs(ev[mid]).max())
        text = " | ".join(f"{bold}{c:.{1 if i in (3, 5) else 2}f}{bold}"
                          for i, c in enumerate(cells))
        print(f"| {bold}{h:g}{bold}{' (default)' if bold else ''} | {text} |")
    print()
    print(f"Position X (the monotone fit, whatever the bandwidth), the same {len(runs)} runs: "
          f"error max {np.abs(ex).max():.4f} m, r.m.s. {np.sqrt(np.mean(ex ** 2)):.4f} m.")
    # the decelerating fit (what fig_5 draws as its main curve): no bandwidth
    dv, dx, inner = [], [], []
    for r in runs:
        _, _, mid, curve = plane_errors(*r, PLANE_BANDWIDTH)
        k = np.searchsorted(r[0], curve.time.values)
        dv.append(curve.velocity_decelerating.values - r[3][k])
        dx.append(curve.x_decelerating.values - r[2][k])
        inner.append(mid)
    dv, dx, inner = np.concatenate(dv), np.concatenate(dx), np.concatenate(inner)
    print(f"The decelerating fit (`decelerating_fit`: non-decreasing and concave), the same "
          f"{len(runs)} runs: velocity error max {np.abs(dv).max():.2f} m/s "
          f"({100 * np.abs(dv).max() / PLANE_V0:.1f} %; {np.abs(dv[inner]).max():.2f} m/s more than "
          f"{PLANE_BANDWIDTH:g} s from the ends), r.m.s. {np.sqrt(np.mean(dv ** 2)):.2f} "
          f"m/s ({100 * np.sqrt(np.mean(dv ** 2)) / PLANE_V0:.1f} %); position error max "
          f"{np.abs(dx).max():.4f} m, r.m.s. {np.sqrt(np.mean(dx ** 2)):.4f} m.")
    # what fig_5 drew before: the raw front smoothed over 3 frames, numpy.gradient
    back = neg = frames = 0
    err = []
    raw_err = []
    for time, raw, x_true, v_true, stop in runs:
        on = (time >= time[np.flatnonzero(raw >= 0)[0]]) & (time <= stop)
        x = smooth_curve(time, raw, bandwidth=3 * FRAME)
        v = np.gradient(x, time)
        back += int(np.sum(np.diff(x[on]) < 0))
        neg += int(np.sum(v[on] < 0))
        frames += int(on.sum())
        err.append(v[on] - v_true[on])
        raw_err.append(raw[on] - x_true[on])
    err, raw_err = np.concatenate(err), np.concatenate(raw_err)
    print(f"Before (the time smoothing of `particle_front` over 3 frames, `numpy.gradient`), the "
          f"same {len(runs)} runs: velocity error max {np.abs(err).max():.2f} m/s, r.m.s. "
          f"{np.sqrt(np.mean(err ** 2)):.2f} m/s; {back} backward steps in X and {neg} negative "
          f"velocities in {frames} frames on the plane. The per-frame front itself is off the "
          f"truth by up to {np.abs(raw_err).max():.4f} m (r.m.s. "
          f"{np.sqrt(np.mean(raw_err ** 2)):.4f} m).")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="*", help="run files")
    p.add_argument("--synthetic", action="store_true", help="the synthetic-front table")
    p.add_argument("--plane", action="store_true",
                   help="the bias of front_on_plane (Fig. 5b) on a three-stage front")
    args = p.parse_args(argv)
    if args.synthetic:
        synthetic_table()
    if args.plane:
        plane_table()
    if args.runs:
        run_table(args.runs)


if __name__ == "__main__":
    main()
