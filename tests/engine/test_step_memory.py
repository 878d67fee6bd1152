"""The step loop allocates nothing while the lists fit their buffers (issue 31, item 4).

The history of the sub-contacts and the per-pair work arrays are capacity buffers reused across
Verlet-list rebuilds; a rebuild carries the history into the other buffer and cleans the rest,
so the buffers hold what freshly made ones would (checkpoints unchanged).
"""

import contextlib

import numpy as np
from numba.core.runtime import _nrt_python as nrt
from numba.core.runtime import rtsys

from flowpost.core import quaternion as quat
from flowpost.engine.dem import _system_kernels as sk
from flowpost.engine.dem._neighbour_kernels import carry_history
from flowpost.engine.dem.shapes import brick
from flowpost.engine.dem.system import TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE, System
from flowpost.engine.dem.walls import Plane


def _heap(n=40, seed=2):
    """Bricks dropped spinning in a heap on a plane: contacts form and the lists are rebuilt
    every few hundred steps."""
    rng = np.random.default_rng(seed)
    pos = np.column_stack([rng.uniform(-0.03, 0.03, n), 0.01 + 0.012 * np.arange(n),
                           rng.uniform(-0.02, 0.02, n)])
    q = quat.normalise(rng.normal(size=(n, 4)))
    w = rng.normal(scale=30.0, size=(n, 3))
    return System([brick()], np.zeros(n, dtype=np.int64), pos, q, np.zeros((n, 3)), w,
                  [Plane([0, 0, 0], [0, 1, 0])], TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE,
                  5e-6)


def _address(a):
    return a.__array_interface__["data"][0]


@contextlib.contextmanager
def _nrt_allocations():
    """Count the Numba runtime's allocations inside the block: ``yield``s a list that holds
    the count afterwards."""
    was = nrt.memsys_stats_enabled()
    nrt.memsys_enable_stats()
    out = []
    before = rtsys.get_allocation_stats().alloc
    try:
        yield out
    finally:
        out.append(rtsys.get_allocation_stats().alloc - before)
        if not was:
            nrt.memsys_disable_stats()


def test_history_buffers_are_reused_across_rebuilds():
    s = _heap()
    s.advance(300)
    names = ("feat", "slot", "cnt", "wfeat", "wslot", "wcnt")
    rebuilds = 0
    for _ in range(8):
        # The two buffers of each history array (current and next swap every step).
        held = {k: {_address(getattr(s, k)), _address(getattr(s, k + "2"))} for k in names}
        room = (s._buf["slot"].shape[0], s._buf["wslot"].shape[0])
        work = _address(s._work["pf"])
        res = s.advance(400)
        rebuilds += res.rebuilds
        if len(s.pairs) <= room[0] and len(s.wpairs) <= room[1]:
            for k in names:
                assert {_address(getattr(s, k)), _address(getattr(s, k + "2"))} == held[k], k
            assert _address(s._work["pf"]) == work
        # What goes out is the used rows only.
        assert len(s.feat) == len(s.slot2) == len(s.pairs)
        assert len(s.wcnt) == len(s.wpairs)
        d = s.state_dict()
        assert d["slot"].shape == (len(s.pairs), sk.K, s.slot.shape[2])
    assert rebuilds >= 3
    assert s.n_contacts()[0] > 0


def test_steps_without_a_rebuild_allocate_nothing():
    # A row of bricks lying on a plane, each pressed 0.1 um into the plane and its neighbour:
    # brick-brick and brick-plane contacts, motions far below skin / 2 (no rebuild). A
    # call's arguments are wrapped on the way in (one runtime record per array), so the count
    # of a call of no step is subtracted: what is left is the steps' own.
    shape = brick()
    length, height, _ = shape.outer_dimensions
    n = 6
    pos = np.column_stack([(length - 1e-7) * np.arange(n), np.full(n, 0.5 * height - 1e-7),
                           np.zeros(n)])
    z = np.zeros((n, 3))
    s = System([shape], np.zeros(n, dtype=np.int64), pos, np.tile([1.0, 0, 0, 0], (n, 1)), z,
               z, [Plane([0, 0, 0], [0, 1, 0])], TABLE1_BRICK_BRICK, TABLE1_BRICK_SUBSTRATE,
               5e-6)
    s.advance(10)
    assert s.n_contacts()[0] >= n - 1
    with _nrt_allocations() as call:
        s.advance(0)
    with _nrt_allocations() as count:
        res = s.advance(200)
    assert res.rebuilds == 0
    assert s.n_contacts()[0] >= n - 1 and s.n_contacts()[1] >= n
    steps = count[0] - call[0]
    assert steps == 0, f"{steps} allocations in 200 steps without a rebuild"


def test_carry_into_gives_what_new_buffers_would():
    # Twin: the history carried into new buffers (the loop before the capacity buffers), in
    # full, against carry_into's reused ones, with and without enough room.
    rng = np.random.default_rng(0)
    n = 30
    old_pairs = np.array(sorted({(i, j) for i, j in rng.integers(0, n, (60, 2)) if i < j}))
    new_pairs = np.array(sorted({(i, j) for i, j in rng.integers(0, n, (90, 2)) if i < j}
                                | {tuple(p) for p in old_pairs[::2]}))
    po = len(old_pairs)

    def dirty(rows):
        f, s, c = sk.new_slots(rows)
        for p in range(po):
            c[p] = rng.integers(0, 4)
            m = rng.integers(c[p], 6)  # stale rows beyond the count, as a step leaves them
            f[p, :m] = rng.integers(0, 100, m)
            s[p, :m] = rng.normal(size=(m, s.shape[2]))
        return f, s, c

    for rows in (po, len(new_pairs) + 5):
        cur, nxt = dirty(rows), dirty(rows)
        want = sk.new_slots(len(new_pairs))
        carry_history(old_pairs, cur[0][:po], cur[1][:po], cur[2][:po], new_pairs, *want, n)
        got = sk.carry_into(old_pairs, *cur, *nxt, new_pairs, n)
        pn = len(new_pairs)
        for a, b in zip(got[:3], want, strict=True):
            np.testing.assert_array_equal(a[:pn], b)
        for a, b in zip(got[3:], sk.new_slots(pn), strict=True):
            np.testing.assert_array_equal(a[:pn], b)
        for a, b in zip(got, sk.new_slots(len(got[0])) * 2, strict=True):
            np.testing.assert_array_equal(a[pn:], b[pn:])  # clean beyond the used rows
        reused = rows >= pn
        assert np.shares_memory(got[0], nxt[0]) == reused
        assert np.shares_memory(got[3], cur[0]) == reused
        assert len(got[0]) >= pn
