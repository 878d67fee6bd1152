"""The engine's trajectory fixture: a faster engine must move the bricks as the recorded one did.

``data/flow-2000.npz`` (made by ``data/make_flow_fixture.py`` with the engine before the
speed work) holds a 2,000-brick block sliding on the 45 degree slope, saved with its contact
history, and its state 1,000 steps (5 ms) later. Continuing the saved state must reproduce
that end to 1e-9 m in position (the engine-speed issue's bound) and its energy books to 1e-9
relative: an optimisation may skip work, never change what a contact does.
"""

from __future__ import annotations

import json
import pathlib
import sys

import numpy as np
import pytest

DATA = pathlib.Path(__file__).with_name("data")
sys.path.insert(0, str(DATA))

from make_flow_fixture import OUT, continue_state  # noqa: E402


@pytest.fixture(scope="module")
def continued():
    with np.load(OUT) as d:
        expected = {k: d[k] for k in d.files if k.startswith("end_")}
    return continue_state(OUT, int(expected["end_steps"])), expected


def test_fixture_is_a_flow_with_contacts(continued):
    s, expected = continued
    speed = np.linalg.norm(expected["end_velocity"], axis=1)
    # A flow, not a pile at rest: the block slides at ~0.16 m/s with thousands of contacts.
    assert 0.05 < speed.mean() < 1.0
    bb, bs = s.n_contacts()
    assert bb > 1000 and bs > 100


def test_positions_and_orientations_match_the_recorded_engine(continued):
    s, expected = continued
    assert np.abs(s.pos - expected["end_position"]).max() <= 1e-9
    # Quaternions q and -q are the same rotation.
    dq = np.minimum(np.abs(s.quat - expected["end_orientation"]).max(axis=1),
                    np.abs(s.quat + expected["end_orientation"]).max(axis=1))
    assert dq.max() <= 1e-9
    assert np.abs(s.vel - expected["end_velocity"]).max() <= 1e-6


def test_energy_books_match_the_recorded_engine(continued):
    s, expected = continued
    recorded = json.loads(str(expected["end_energy"]))
    got = s.energy()
    scale = sum(abs(v) for v in recorded.values())
    for name, value in recorded.items():
        assert got[name] == pytest.approx(value, rel=1e-9, abs=1e-9 * scale), name


def _continued_on(threads, steps, governor=None):
    """The fixture's start continued ``steps`` steps on ``threads`` Numba threads (with
    ``governor`` as the adaptive default, choosing between 1 and ``threads`` chunk by chunk)."""
    import numba

    from flowpost.engine.dem import threads as th

    before, gov_before = numba.get_num_threads(), th._GOVERNOR
    numba.set_num_threads(threads)
    th._GOVERNOR = governor
    try:
        return continue_state(OUT, steps)
    finally:
        numba.set_num_threads(before)
        th._GOVERNOR = gov_before


@pytest.mark.skipif(__import__("numba").config.NUMBA_NUM_THREADS < 2,
                    reason="Numba has one thread on this machine")
def test_the_fixture_moves_bit_for_bit_alike_on_one_and_two_threads_and_beside_busy_processes():
    """Two threads split the pairs and the bodies between them, and beside busy processes each
    waits for its time slice at the joins; the adaptive default switches between the counts as
    its timings say: none of it may change a bit of the motion or of the books."""
    import subprocess

    from flowpost.engine.dem.threads import ThreadGovernor

    steps = 300
    one = _continued_on(1, steps)
    runs = {"two threads": _continued_on(2, steps)}
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        runs["two threads beside two busy processes"] = _continued_on(2, steps)
        gov = ThreadGovernor(2, chunk_s=0.02, min_steps=20)
        # primed as after its compiling chunk and one measured one (10 ms a step): from the
        # first step on, chunks of 20 steps and a probe of one thread
        gov.record(2, 1, 1.0)
        gov.record(2, 20, 0.2)
        runs["adaptive beside two busy processes"] = _continued_on(2, steps, gov)
    finally:
        for p in busy:
            p.kill()
            p.wait()
    assert gov.chunks >= 2 + 300 // 20
    for label, s in runs.items():
        for name in ("pos", "quat", "vel", "angmom", "force", "torque", "diss", "seg"):
            assert np.array_equal(getattr(s, name), getattr(one, name)), (label, name)
        assert np.array_equal(s.slot, one.slot) and np.array_equal(s.pairs, one.pairs), label
