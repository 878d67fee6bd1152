"""Numba settings shared by every flowpost kernel.

One place for the jit options (docs/conventions.md, rule 5): kernels import ``JIT`` or
``JIT_PARALLEL`` from here instead of spelling options at each ``@njit``. ``cache=True`` keeps the
compiled code on disk so the test suite pays compile time once; ``nogil=True`` lets thread pools
run kernels side by side (the solid-fraction driver relies on it). ``fastmath`` is left off: the
geometric kernels compare near-zero determinants and circumradii, where reassociation would
change results.
"""

from __future__ import annotations

__all__ = ["JIT", "JIT_PARALLEL", "FLAT_TOL"]

from .core.kernel_cache import guard_kernels

# Before any kernel is loaded from Numba's cache: drop the entries compiled from older sources
# of a module they call (Numba checks only each kernel's own file; see flowpost.core.kernel_cache).
guard_kernels()

#: options for serial kernels
JIT = dict(cache=True, nogil=True)

#: options for kernels with ``prange`` loops
JIT_PARALLEL = dict(cache=True, nogil=True, parallel=True)

#: a tetrahedron whose |6 V| is below FLAT_TOL * (longest edge)^3 is treated as flat
FLAT_TOL = 1e-10
