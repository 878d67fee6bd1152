"""The CPUs this process may use: the default of every parallel part (the engine's threads, the
analysis's worker processes, a sweep's local cluster), as NumPy, Numba and OpenMP programs count
them.
"""

from __future__ import annotations

import os

__all__ = ["available_cpus"]


def available_cpus() -> int:
    """CPUs this process may run on: its affinity mask (``os.sched_getaffinity``: what
    ``taskset``, a container or a batch scheduler grants), else ``os.cpu_count()``; at least 1.

    The load average is not read: a browser or an editor open beside a run would halve the
    default on a 2-core machine. Pass a thread or worker count to share a busy machine.

    Examples
    --------
    >>> 1 <= available_cpus() <= (os.cpu_count() or 1)
    True
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1
