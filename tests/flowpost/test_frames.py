"""The frame mapper (flowpost/analysis/_frames.py): order of results, and the pool's thread budget."""

import numba

from flowpost.analysis._frames import map_frames
from flowpost.core.cpus import available_cpus


def numba_threads(i):
    """A frame task: the frame index and the Numba threads its process may use."""
    return i, numba.get_num_threads()


def test_pool_workers_share_the_cores():
    # each of the pool's workers gets its share of the CPUs for Numba's parallel kernels, not
    # all of them (threads that outnumber the cores spin and slow every worker)
    workers = 2
    out = map_frames(numba_threads, [3, 1, 2], workers=workers)
    assert [i for i, _ in out] == [3, 1, 2]
    want = max(1, min(available_cpus() // workers, numba.config.NUMBA_NUM_THREADS))
    assert {n for _, n in out} == {want}


def test_serial_mapping_leaves_this_process_s_threads_alone():
    before = numba.get_num_threads()
    assert map_frames(numba_threads, [0, 5]) == [(0, before), (5, before)]
    assert numba.get_num_threads() == before
