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

    python bench/front_bias.py --synthetic [RUN.h5 ...]
"""

from __future__ import annotations

import argparse

import numpy as np

import flowpost as fp
from flowpost.data import make_moving_front
from flowpost.front import particle_front, track_front
from flowpost.lowess import lowess_2d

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


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="*", help="run files")
    p.add_argument("--synthetic", action="store_true", help="the synthetic-front table")
    args = p.parse_args(argv)
    if args.synthetic:
        synthetic_table()
    if args.runs:
        run_table(args.runs)


if __name__ == "__main__":
    main()
