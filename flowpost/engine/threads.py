"""How many threads the engine's parallel kernels use (Numba's thread count).

The default is every CPU the process may run on (:func:`flowpost.core.cpus.available_cpus`), or
``NUMBA_NUM_THREADS`` when the environment sets it, as NumPy, Numba and OpenMP programs count
them. ``flowpost simulate``, ``flowpost demo`` and the runs of a sweep set it through
:func:`set_threads`; ``--threads`` overrides it.

The parallel kernels synchronise their threads several times per step: beside other jobs that
keep the cores busy, every synchronisation waits for a time slice and two threads can run
slower than one. On a busy machine pass ``--threads 1`` (a sweep's workers share the CPUs among
themselves already).
"""

from __future__ import annotations

import os

from flowpost.core.cpus import available_cpus

__all__ = ["default_threads", "set_threads"]


def default_threads() -> int:
    """``NUMBA_NUM_THREADS`` where the environment sets it, else :func:`available_cpus`.

    Examples
    --------
    >>> 1 <= default_threads()
    True
    """
    env = os.environ.get("NUMBA_NUM_THREADS", "").strip()
    if env:
        try:
            return max(1, int(env))
        except ValueError:
            pass     # Numba itself refuses a bad value when it starts
    return available_cpus()


def set_threads(threads: int | None = None) -> int:
    """Set Numba's thread count and return it: ``threads`` (``None``: :func:`default_threads`),
    at most Numba's ``NUMBA_NUM_THREADS``.

    Raises
    ------
    ValueError
        ``threads`` below 1.
    """
    import numba

    n = default_threads() if threads is None else int(threads)
    if n < 1:
        raise ValueError(f"--threads is {n}; expected at least 1")
    n = min(n, numba.config.NUMBA_NUM_THREADS)
    numba.set_num_threads(n)
    return n
