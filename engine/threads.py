"""How many threads the engine's parallel kernels use (Numba's thread count).

The engine's parallel kernels synchronise their threads several times per step; on a machine
whose cores are taken by other processes every synchronisation waits for a time slice, and two
threads run several times slower than one. So the default is the CPUs the 1-minute load average
leaves idle (:func:`idle_cpus`). ``flowpost simulate``, ``flowpost demo`` and the runs of a sweep
set it through :func:`set_threads`.
"""

from __future__ import annotations

import os

__all__ = ["idle_cpus", "set_threads"]


def idle_cpus() -> int:
    """CPUs not busy with other work (from the 1-minute load average), at least one; all of
    them where the load average is not available.

    Examples
    --------
    >>> 1 <= idle_cpus() <= (os.cpu_count() or 1)
    True
    """
    n = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):
        return n
    return max(1, min(n, int(n - load + 0.5)))


def set_threads(threads: int | None = None) -> int:
    """Set Numba's thread count and return it: ``threads`` (``None``: :func:`idle_cpus`), at
    most Numba's ``NUMBA_NUM_THREADS``.

    Raises
    ------
    ValueError
        ``threads`` below 1.
    """
    import numba

    n = idle_cpus() if threads is None else int(threads)
    if n < 1:
        raise ValueError(f"--threads is {n}; expected at least 1")
    n = min(n, numba.config.NUMBA_NUM_THREADS)
    numba.set_num_threads(n)
    return n
