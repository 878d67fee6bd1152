"""One thread or two: the same motion to the last bit.

Each pair writes its own rows of the force and energy arrays and the per-body reduction runs
after the parallel loop, so the number of threads must not change any result (the README says
so). The system has enough bricks to run in parallel (``SERIAL_BELOW``), collisions and list
rebuilds. (A narrow-phase scratch shared by the two threads, instead of one row per thread, was
not caught here in 4,000 steps, probably because the compiled kernel keeps those values in
registers between the store and the load; the per-thread rows rest on
``numba.get_thread_id()`` lying in ``[0, get_num_threads())``.)
"""

import numba
import numpy as np
import pytest

from flowpost.core import quaternion as quat
from flowpost.engine.dem.shapes import brick
from flowpost.engine.dem.system import SERIAL_BELOW, TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE, System
from flowpost.engine.dem.walls import Plane

pytestmark = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2,
                                reason="Numba has one thread on this machine")


def _jostled_block(seed=3):
    """A lattice of bricks 0.5 mm apart, tilted a little, with random velocities and spins:
    they collide with each other and the floor within a few hundred steps."""
    rng = np.random.default_rng(seed)
    nx, ny, nz = 8, 5, 8
    assert nx * ny * nz >= SERIAL_BELOW
    cell = np.array([0.0335, 0.0105, 0.0175])  # outer dimensions 33 x 10 x 17 mm, + 0.5 mm
    grid = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"),
                    axis=-1).reshape(-1, 3)
    pos = (grid + 0.5) * cell + np.array([0.0, 0.0002, 0.0])
    n = len(pos)
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    q = np.array([quat.from_axis_angle(a, np.radians(1.0) * rng.random()) for a in axis])
    vel = rng.normal(scale=0.3, size=(n, 3))
    omg = rng.normal(scale=10.0, size=(n, 3))
    return System([brick()], np.zeros(n, dtype=np.int64), pos, quat.normalise(q), vel, omg,
                  [Plane([0, 0, 0], [0, 1, 0])], TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE,
                  5e-6)


def _run(threads, steps=1500):
    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        s = _jostled_block()
        s.advance(steps)
    finally:
        numba.set_num_threads(before)
    return s


def test_two_threads_give_the_one_thread_motion_bit_for_bit():
    one = _run(1)
    two = _run(2)
    # The run must have had work for both threads: contacts and at least one list rebuild.
    assert one.rebuilds >= 1
    assert sum(one.n_contacts()) > 50
    for name in ("pos", "quat", "vel", "angmom", "force", "torque", "diss"):
        np.testing.assert_array_equal(getattr(two, name), getattr(one, name), err_msg=name)
    np.testing.assert_array_equal(two.pairs, one.pairs)
    np.testing.assert_array_equal(two.cnt, one.cnt)
    np.testing.assert_array_equal(two.slot, one.slot)


class _Alternating:
    """A governor that switches between one and two threads at every chunk of 37 steps: the
    most switching any load could cause."""

    def __init__(self):
        self.calls = 0
        self.seen = set()

    def threads(self):
        return 1 + self.calls % 2

    def chunk_steps(self):
        return 37

    def record(self, threads, steps, wall_s):
        self.calls += 1
        self.seen.add(threads)


def test_chunks_on_alternating_thread_counts_give_the_one_call_motion(monkeypatch):
    """The adaptive default (flowpost.engine.dem.threads.ThreadGovernor) splits the steps into
    chunks and changes the thread count between them: neither may change a bit."""
    from flowpost.engine.dem import threads as th

    one = _run(1)
    gov = _Alternating()
    monkeypatch.setattr(th, "_GOVERNOR", gov)
    s = _jostled_block()
    res = s.advance(1500)
    assert res.steps == 1500 and gov.seen == {1, 2} and gov.calls == -(-1500 // 37)
    for name in ("pos", "quat", "vel", "angmom", "force", "torque", "diss"):
        np.testing.assert_array_equal(getattr(s, name), getattr(one, name), err_msg=name)
    np.testing.assert_array_equal(s.pairs, one.pairs)
    np.testing.assert_array_equal(s.slot, one.slot)
    assert s.rebuilds == one.rebuilds


def test_two_threads_beside_busy_processes_give_the_one_thread_motion_bit_for_bit(monkeypatch):
    """Beside two busy processes on a 2-core machine a thread waits for its time slice at each
    join, so the threads finish their halves in any order and at any time: the motion must not
    see it, neither on a fixed two threads nor on the adaptive default (its own governor,
    switching as the measured pace says)."""
    import subprocess
    import sys

    from flowpost.engine.dem import threads as th

    one = _run(1)
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        two = _run(2)
        gov = th.ThreadGovernor(2, chunk_s=0.05)   # several chunks and probes in 1,500 steps
        monkeypatch.setattr(th, "_GOVERNOR", gov)
        adaptive = _jostled_block()
        res = adaptive.advance(1500)
    finally:
        for p in busy:
            p.kill()
            p.wait()
    assert res.steps == 1500 and gov.chunks > 2
    for s in (two, adaptive):
        for name in ("pos", "quat", "vel", "angmom", "force", "torque", "diss"):
            np.testing.assert_array_equal(getattr(s, name), getattr(one, name), err_msg=name)
        np.testing.assert_array_equal(s.slot, one.slot)


def _chunks(gov, pace, n):
    """Run ``n`` chunks of the governor at ``pace[threads]`` s a step; the counts it chose."""
    seen = []
    for _ in range(n):
        t = gov.threads()
        steps = gov.chunk_steps()
        gov.record(t, steps, steps * pace[t])
        seen.append(t)
    return seen


def test_a_run_started_beside_busy_processes_finds_one_thread_at_its_first_probe():
    from flowpost.engine.dem.threads import ThreadGovernor

    busy = {2: 0.008, 1: 0.006}           # one thread faster: the machine is oversubscribed
    seen = _chunks(ThreadGovernor(2), busy, 6)
    # chunk 1 compiles (not a pace), chunk 2 is measured on 2 threads, chunk 3 probes one
    # thread and wins: from there on one thread, until the next probe
    assert seen[:3] == [2, 2, 1] and seen[3:] == [1, 1, 1]


def test_on_a_quiet_machine_the_first_probe_costs_a_quarter_chunk():
    from flowpost.engine.dem.threads import ThreadGovernor

    quiet = {2: 0.0035, 1: 0.005}
    gov = ThreadGovernor(2)
    seen, steps = [], []
    for _ in range(8):
        t = gov.threads()
        n = gov.chunk_steps()
        gov.record(t, n, n * quiet[t])
        seen.append(t)
        steps.append(n)
    assert seen[2] == 1 and seen.count(1) == 1          # one probe, then 2 threads again
    # the probe is a quarter of a chunk at the pace it guesses (the 2-thread pace): about a
    # quarter of a second of one thread's time
    assert steps[2] == int(gov.chunk_s / 4 / quiet[2])
    assert all(t == 2 for t in seen[3:])


def test_a_probe_won_by_chance_is_undone_by_the_first_whole_chunk():
    """Beside busy processes a short probe can be fast by chance. The governor switches, but
    the first whole chunk on the new count, slower than the count it left, sends it back at
    once, and the next probe comes twice as late."""
    from flowpost.engine.dem.threads import ThreadGovernor

    gov = ThreadGovernor(2)
    seen = []
    for k in range(8):
        t = gov.threads()
        steps = gov.chunk_steps()
        # two threads take 3.5 ms a step throughout; one thread 5 ms, except the lucky probe
        per = 0.0035 if t == 2 else (0.003 if k == 2 else 0.005)
        gov.record(t, steps, steps * per)
        seen.append(t)
    # chunk 0 compiles, 1 is measured, 2 is the probe (won by chance: 3 ms < 3.5 / 1.1),
    # 3 the first whole one-thread chunk (5 ms: slower than 3.5), then two threads again
    assert seen == [2, 2, 1, 1, 2, 2, 2, 2]
    assert gov.switches == 2 and gov.current == 2
    assert gov.until_probe == 2 * gov.probe_min - 4      # probe_min doubled, 4 chunks since


def test_a_probe_must_win_by_the_margin_and_one_slow_chunk_does_not_set_the_pace():
    from flowpost.engine.dem.threads import ThreadGovernor

    gov = ThreadGovernor(2)
    for per in (0.005, 0.005):   # the compiling chunk, then a measured one
        gov.record(2, 200, 200 * per)
    # the early probe: one thread 4.8 ms against 5: faster, but by less than the margin (1.1)
    assert gov.probing and gov.threads() == 1
    gov.record(1, 50, 50 * 0.0048)
    assert gov.current == 2 and gov.switches == 0
    # a chunk three times as slow (noise) leaves the pace the median of the last three
    gov.record(2, 200, 200 * 0.005)
    gov.record(2, 200, 200 * 0.015)
    assert gov.pace(2) == 0.005
    assert gov.pace(1) == 0.0048
