"""Make ``flow-2000.npz``: the engine's trajectory fixture (engine-speed issue).

The bench's 2,000-brick block on the 45 degree slope (``bench/engine_bench.py``: a lattice with
2 % gaps and tilts up to 2 degrees), run 4,000 steps of 5e-6 s, is saved with its contact
history (``flowpost.engine.dem.saved_state``); the state 1,000 steps later is kept beside it.
A faster engine must
continue the saved state to the same positions (``tests/engine/test_trajectory.py``).

    python tests/engine/data/make_flow_fixture.py    # from the repository root

Regenerate only on a deliberate change of the physics, and say so in the commit.
"""

from __future__ import annotations

import json
import pathlib
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "bench"))

from engine_bench import sliding_block  # noqa: E402

from flowpost.engine.dem.saved_state import read_state, save_state, system_from_state  # noqa: E402
from flowpost.engine.dem.system import TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE, System  # noqa: E402
from flowpost.engine.dem.walls import slope_and_plane  # noqa: E402

DT = 5e-6
WARMUP = 4000
STEPS = 1000
OUT = pathlib.Path(__file__).with_name("flow-2000.npz")


def continue_state(path, steps):
    """The saved state, continued ``steps`` steps (what the test does)."""
    shape = sliding_block(1)[0]
    s = system_from_state(read_state(path), [shape], list(slope_and_plane(45.0)),
                          TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE, DT)
    s.advance(steps)
    return s


def main():
    shape, pos, ori = sliding_block(2000)
    n = len(pos)
    zeros = np.zeros((n, 3))
    s = System([shape], np.zeros(n, dtype=np.int64), pos, ori, zeros, zeros,
               list(slope_and_plane(45.0)), TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE, DT)
    s.advance(WARMUP)
    start = OUT.with_name("flow-2000-start.tmp.npz")
    save_state(s, start, meta={"warmup_steps": WARMUP, "dt": DT,
                               "made_by": "tests/engine/data/make_flow_fixture.py"})
    end = continue_state(start, STEPS)
    st = read_state(start)
    e = end.energy()
    # One file: the start state's arrays, then the expected end under ``end_*``.
    with np.load(start) as d:
        arrays = {k: d[k] for k in d.files}
    arrays.update(end_position=end.pos, end_orientation=end.quat, end_velocity=end.vel,
                  end_angular_momentum=end.angmom, end_steps=np.int64(STEPS),
                  end_energy=np.array(json.dumps(e)))
    np.savez_compressed(OUT, **arrays)
    start.unlink()
    print(f"{OUT.name}: {n} bricks, {len(st.pairs)} touching pairs, "
          f"{int(st.count.sum())} brick-brick sub-contacts; end after {STEPS} steps, "
          f"mean speed {np.linalg.norm(end.vel, axis=1).mean():.4f} m/s")


if __name__ == "__main__":
    main()
