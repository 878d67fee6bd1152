"""Synthetic drop tests with the paper's Table 1 values, as a camera system would record them.

Writes ``bs_1.csv`` .. ``bs_4.csv`` (a brick hitting the substrate, the plane y = 0) and
``bb_1.csv``, ``bb_2.csv`` (a brick hitting a fixed brick lying flat at ``TARGET``), the
layout of the paper's Sect. 3.2: 4 brick-substrate and 2 brick-brick impacts at 1,000
frames/s. Each file holds the poses ``time,x,y,z,qw,qx,qy,qz`` (s, m, unit quaternion body ->
lab) with Gaussian noise: 0.2 mm on positions and 0.01 rad on orientations (a small rotation
about a random axis; 0.2 mm on markers some 20 mm apart). The trajectories are made with a
time step of 1e-7 s, 2.5 times finer than the replays of the calibration in contact, so the
calibration does not meet its own discretisation.

    python examples/calibration/make_impacts.py [OUTDIR]

The impacts start 20 mm above their obstacle with random orientations (seeded), so that about
ten frames of free flight precede the contact; they last 30 ms.
"""

from __future__ import annotations

import pathlib
import sys

import numpy as np

from flowpost.core import quaternion as quat
from flowpost.engine.dem.shapes import brick
from flowpost.engine.studies.drop_test import FixedBrick, impact, lowest_point_offset

#: Table 1 (kt from kt/kn).
BRICK_SUBSTRATE = {"kn": 1e5, "en2": 0.53, "kt": 0.42e5, "mu": 0.46}
BRICK_BRICK = {"kn": 1e5, "en2": 0.13, "kt": 0.27e5, "mu": 0.86}
#: Centre of the fixed brick of the brick-brick impacts, m (lying flat on y = 0).
TARGET = (0.0, 0.004, 0.0)
NOISE = {"position": 2e-4, "orientation": 1e-2}
FRAME = 1e-3
DT = 1e-7
DURATION = 0.03
SEED = 2012


def _random_quaternion(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def _noisy(ds, rng):
    pos = ds.position.values + rng.normal(scale=NOISE["position"], size=ds.position.shape)
    rot = rng.normal(scale=NOISE["orientation"], size=(len(ds.time), 3))
    q = np.array([quat.multiply(quat.from_axis_angle(r / np.linalg.norm(r), np.linalg.norm(r)),
                                q) for r, q in zip(rot, ds.orientation.values, strict=True)])
    return np.column_stack([ds.time.values, pos, q])


def make(outdir):
    outdir = pathlib.Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(SEED)
    shape = brick()
    target = FixedBrick(TARGET)
    top = TARGET[1] + shape.half_extents[1] + shape.sweep_radius
    runs = []
    for i in range(4):
        q = _random_quaternion(rng)
        y = 0.02 + lowest_point_offset(shape, q)
        v = (rng.uniform(-1.0, 1.0), -1.5, rng.uniform(-0.5, 0.5))
        runs.append((f"bs_{i + 1}.csv", dict(position=(0.0, y, 0.0), orientation=q, velocity=v,
                                             angular_velocity=rng.normal(scale=3.0, size=3),
                                             contact=BRICK_SUBSTRATE)))
    for i in range(2):
        q = _random_quaternion(rng)
        y = top + 0.02 + lowest_point_offset(shape, q)
        v = (rng.uniform(-0.3, 0.3), -1.5, rng.uniform(-0.2, 0.2))
        runs.append((f"bb_{i + 1}.csv", dict(position=(0.0, y, 0.0), orientation=q, velocity=v,
                                             angular_velocity=rng.normal(scale=3.0, size=3),
                                             contact=BRICK_BRICK, target=target)))
    header = "time,x,y,z,qw,qx,qy,qz"
    for name, kw in runs:
        ds = impact(shape, duration=DURATION, dt=DT, output_interval=FRAME, **kw)
        table = _noisy(ds, rng)
        cls = "brick_brick" if "target" in kw else "brick_substrate"
        comment = (f"# synthetic {cls} impact, examples/calibration/make_impacts.py: Table 1 "
                   f"{kw['contact']}, noise {NOISE['position'] * 1e3:g} mm / "
                   f"{NOISE['orientation']:g} rad"
                   + (f", fixed brick at {TARGET} m" if "target" in kw else ""))
        np.savetxt(outdir / name, table, delimiter=",", fmt="%.9g",
                   header=comment + "\n" + header, comments="")
    return [outdir / n for n, _ in runs]


if __name__ == "__main__":
    for path in make(sys.argv[1] if len(sys.argv) > 1 else pathlib.Path(__file__).parent):
        print(path)
