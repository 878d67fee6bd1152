"""One place for the engine's Numba options, dtypes and tolerances (docs/conventions.md,
rule 5).

``JIT`` is for serial kernels, ``JIT_PARALLEL`` for kernels with ``prange`` (the names of
flowpost's ``_config``). ``fastmath`` is off
everywhere: the contact law branches on signs of small differences (loading versus unloading, the
Coulomb cap) and the energy balance is checked to 0.5 %, so reassociation is not worth the risk.
"""

from __future__ import annotations

from numba import types as nt

from flowpost.core.kernel_cache import guard_kernels
from flowpost.io.schema import GRAVITY_VECTOR

# Before any kernel is loaded from Numba's cache: drop the entries compiled from older sources
# of a module they call (Numba checks only each kernel's own file; see flowpost.core.kernel_cache).
guard_kernels()

JIT = {"cache": True, "nogil": True, "fastmath": False}
JIT_PARALLEL = {"cache": True, "nogil": True, "fastmath": False, "parallel": True}

# Types for explicit kernel signatures. A helper called from several places with literal
# constants (``m = 0``, feature 20), int64 loop indices and uint64 ``prange`` indices compiles a
# specialisation for each combination; with an explicit signature the arguments are converted at
# the call and the helper compiles once (issue 30). The state arrays are C-ordered.
I64 = nt.int64
F64 = nt.float64
F1 = nt.float64[::1]
F2 = nt.float64[:, ::1]
F3 = nt.float64[:, :, ::1]
I1 = nt.int64[::1]
I2 = nt.int64[:, ::1]

#: Gravity, m/s^2, lab frame (Y up): the shared layer's (flowpost.io.schema).
GRAVITY = GRAVITY_VECTOR

#: Sub-contact slots kept per body pair or body-wall pair (history of the tangential force).
MAX_SUBCONTACTS = 24

#: Parametric tolerance for "interior" closest points of edge-edge tests (fraction of the edge).
INTERIOR_EPS = 1e-9

#: Slack, m, of the narrow phase's edge filters (necessary conditions for an edge-edge contact):
#: far above rounding at brick sizes (~1e-17 m), far below any overlap that matters.
EDGE_MARGIN = 1e-9

#: Edges whose directions have |sin(angle)| below this are treated as parallel (edge-edge skipped;
#: the vertex tests cover parallel edges).
PARALLEL_EPS = 1e-6

#: Iterations of alternating projection for the segment-against-box test of wall meshes.
SEGMENT_BOX_ITERATIONS = 12

#: Verlet skin as a fraction of the sweep radius plus this absolute part, m.
DEFAULT_SKIN = 0.002

#: Contact-class parameter vector layout: kn (N/m), en2 (1), kt (N/m), mu (1).
KN, EN2, KT, MU = 0, 1, 2, 3
