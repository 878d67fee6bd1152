"""The default thread count: every CPU the process may use, or NUMBA_NUM_THREADS; never the
load average."""

from __future__ import annotations

import os
import sys

import pytest

from flowpost.core.cpus import available_cpus
from flowpost.engine.dem.threads import default_threads
from tests._progress import run_watched


def test_the_default_is_the_affinity_mask_not_the_load(monkeypatch):
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    monkeypatch.setattr(os, "getloadavg", lambda: (64.0, 64.0, 64.0))
    expected = (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                else os.cpu_count())
    assert available_cpus() == expected
    assert default_threads() == expected


def test_numba_num_threads_in_the_environment_wins(monkeypatch):
    monkeypatch.setenv("NUMBA_NUM_THREADS", "1")
    assert default_threads() == 1


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="no affinity masks here")
def test_a_process_pinned_to_one_cpu_gets_one_thread():
    code = ("import os; os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]}); "
            "from flowpost.engine.dem.threads import set_threads; print(set_threads())")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_NUM_THREADS"}
    out = run_watched([sys.executable, "-c", code], env=env, check=True)
    assert out.stdout.strip() == "1"
