"""Seeded synthetic data for tests, doctests and examples (docs/conventions.md, rule 9).

Every generator takes a ``seed`` and returns the same data for the same arguments. Bricks follow the
engine's convention: body x = length (31 mm), body y = height (8 mm), body z = width (15 mm).

The generators live by what they make: bricks in :mod:`flowpost.data_bricks`, a moving front in
:mod:`flowpost.data_front`, run files and their substrate in :mod:`flowpost.data_runs`; they are
imported from here.
"""

from __future__ import annotations

from flowpost.data_bricks import (
    BRICK_SIZE,
    DENSITY,
    BrickCloud,
    brick_corners,
    make_brick_cloud,
    make_packing,
)
from flowpost.data_front import MovingFront, make_moving_front
from flowpost.data_runs import make_rough_slope, make_run_file, make_sphere_run

__all__ = ["BrickCloud", "MovingFront", "BRICK_SIZE", "DENSITY", "make_brick_cloud",
           "make_packing", "make_moving_front", "make_run_file", "make_sphere_run",
           "make_rough_slope", "brick_corners"]


if __name__ == "__main__":
    # The module's old entry point, removed: say what replaces it rather than do nothing.
    raise SystemExit("python -m flowpost.data was removed; use: flowpost synth OUT.h5 "
                     "(flowpost synth --help)")
