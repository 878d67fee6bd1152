"""pytest's settings for the whole repository (tests/ and the doctests of flowpost/).

The suite runs one pytest-xdist worker per CPU (``-n auto`` in pyproject.toml). Each engine test
would otherwise start as many Numba threads as the machine has CPUs, in every worker at once: on
16 CPUs, 16 workers of 16 threads, whose parallel steps each wait for their slowest thread. A
worker therefore gets its share of the CPUs, and at least 2 threads so that the tests of the
two-thread engine still run (tests/engine/test_thread_count.py skips below 2), and never more
than the CPUs. On a 2-CPU machine that is 2, Numba's own default there; with one worker nothing
is set. ``NUMBA_NUM_THREADS`` set by the user is left as it is.

This runs before any test module or doctest imports Numba, which reads the variable once.

No test's verdict depends on the machine's speed (tests/_progress.py guards the commands the
tests run). Hypothesis has two clocks of its own, its per-example ``deadline`` and its
``too_slow`` health check: the profile loaded here turns both off for every property test,
those that do not say so themselves included (a test's own ``@settings`` keeps the values it
sets and takes the others from this profile).
"""

from __future__ import annotations

import os

_workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT") or 1)
if os.environ.get("PYTEST_XDIST_WORKER") and _workers > 1 and "NUMBA_NUM_THREADS" not in os.environ:
    from flowpost.core.cpus import available_cpus  # imports no Numba

    _cpus = available_cpus()
    os.environ["NUMBA_NUM_THREADS"] = str(min(_cpus, max(2, _cpus // _workers)))

try:
    from hypothesis import HealthCheck, settings
except ImportError:                     # the test extras are not installed: nothing to set
    pass
else:
    settings.register_profile("flowpost", deadline=None,
                              suppress_health_check=[HealthCheck.too_slow])
    settings.load_profile("flowpost")
