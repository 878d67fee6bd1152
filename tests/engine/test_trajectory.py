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
