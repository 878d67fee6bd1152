"""pytest's settings for the whole repository (tests/ and the doctests of flowpost/).

The suite runs one pytest-xdist worker per CPU (``-n auto`` in pyproject.toml). Each engine test
would otherwise start as many Numba threads as the machine has CPUs, in every worker at once: on
16 CPUs, 16 workers of 16 threads, whose parallel steps each wait for their slowest thread. A
worker therefore gets its share of the CPUs, and at least 2 threads so that the tests of the
two-thread engine still run (tests/engine/test_thread_count.py skips below 2), and never more
than the CPUs. On a 2-CPU machine that is 2, Numba's own default there; with one worker nothing
is set. ``NUMBA_NUM_THREADS`` set by the user is left as it is.

This runs before any test module or doctest imports Numba, which reads the variable once.
"""

from __future__ import annotations

import os

_workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT") or 1)
if os.environ.get("PYTEST_XDIST_WORKER") and _workers > 1 and "NUMBA_NUM_THREADS" not in os.environ:
    from flowpost.core.cpus import available_cpus  # imports no Numba

    _cpus = available_cpus()
    os.environ["NUMBA_NUM_THREADS"] = str(min(_cpus, max(2, _cpus // _workers)))
