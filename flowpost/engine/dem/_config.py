"""One place for the engine's Numba options, dtypes and tolerances (docs/conventions.md,
rule 5), and the named groups in which the step's kernels take their arrays (:class:`Bodies`,
:class:`Lists`, ...).

``JIT`` is for serial kernels, ``JIT_PARALLEL`` for kernels with ``prange`` (the names of
flowpost's ``_config``). ``fastmath`` is off
everywhere: the contact law branches on signs of small differences (loading versus unloading, the
Coulomb cap) and the energy balance is checked to 0.5 %, so reassociation is not worth the risk.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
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


# -- The kernels' argument groups ---------------------------------------------------------------
# The step's kernels take their arrays in named groups, one NamedTuple per meaning, so that no
# kernel takes more than a dozen arguments (tests/engine/test_kernel_arguments.py) and no two
# arrays of one type can change places unnoticed: a kernel reads a group's fields by name, and a
# group is made with keywords. Numba unboxes a group field by field (as it would the arrays
# passed one by one), builds and returns groups in nopython mode, and a parallel loop receives a
# group argument as its fields. Reading a field makes a new reference to its array (an atomic
# count up and down that Numba does not always prune), so a kernel reads the fields it uses into
# locals once, before its loops, and the helpers called once per body take plain arrays. Groups
# are flat (no group in a group): a parallel loop unpacks one level only. The shapes: N bodies,
# S shapes, P body pairs, W body-wall pairs, E wall elements, C wall contact classes, T threads.
# These classes live here, with the options and the signature types, because the kernels'
# compiled code depends on them: a change of a field must reach Numba's cache
# (flowpost.core.kernel_cache hashes this file).


class Params(NamedTuple):
    """The step's parameters.

    ``dt`` s; ``gravity (3,)`` m/s^2; ``skin`` m, the Verlet skin (lists rebuilt when a body has
    moved ``skin / 2``); ``vmax_step`` m, the most any body may move in one step; ``prm_bb
    (4,)`` the brick-brick contact class and ``prm_w (C, 4)`` the wall contact classes (columns
    ``KN, EN2, KT, MU``; wall element ``e`` touches with ``prm_w[wclass[e]]``).
    """

    dt: float
    gravity: np.ndarray
    skin: float
    vmax_step: float
    prm_bb: np.ndarray
    prm_w: np.ndarray


class Bodies(NamedTuple):
    """The bodies' state, changed by every step: ``pos (N, 3)`` m, ``vel (N, 3)`` m/s,
    ``angmom (N, 3)`` the lab-frame angular momentum, ``quat (N, 4)`` unit quaternions (w, x,
    y, z), ``rot (N, 3, 3)`` their rotation matrices (body to lab), ``omg (N, 3)`` the lab-frame
    angular velocity, ``force`` and ``torque (N, 3)`` the last reduced ones (gravity
    included)."""

    pos: np.ndarray
    vel: np.ndarray
    angmom: np.ndarray
    quat: np.ndarray
    rot: np.ndarray
    omg: np.ndarray
    force: np.ndarray
    torque: np.ndarray


class Props(NamedTuple):
    """The bodies' constant properties: ``mass``, ``invm (N,)`` and ``invI (N, 3)`` (the
    inverse principal inertia, body frame); ``species (N,)`` each body's shape, ``half (S, 3)``
    and ``rad (S,)`` each shape's core half extents and sweep radius; per body ``brad (N,)``
    the bounding radius, ``bcore (N, 3)`` and ``bsweep (N,)`` the core half extents and sweep
    radius, ``bext (N, 3)`` the box of the core grown by the sweep radius."""

    mass: np.ndarray
    invm: np.ndarray
    invI: np.ndarray
    species: np.ndarray
    half: np.ndarray
    rad: np.ndarray
    brad: np.ndarray
    bcore: np.ndarray
    bsweep: np.ndarray
    bext: np.ndarray


class Walls(NamedTuple):
    """The wall elements (``flowpost.engine.dem.walls.compile_walls``): ``wtype (E,)``, ``wdata
    (E, 15)``, ``wactive (E,)`` (False once its wall is removed), ``wclass (E,)`` its contact
    class (a row of ``Params.prm_w``), bounding boxes ``lo`` and ``hi (E, 3)``."""

    wtype: np.ndarray
    wdata: np.ndarray
    wactive: np.ndarray
    wclass: np.ndarray
    lo: np.ndarray
    hi: np.ndarray


class Track(NamedTuple):
    """How far the bodies have moved since the last list build: the pose of that build,
    ``xref (N, 3)`` and ``rref (N, 3, 3)``; ``disp2 (N,)`` the squared bound on the
    displacement of any point of each body since, ``moved (N,)`` its square root (the step's
    buffer for the pair skipping)."""

    xref: np.ndarray
    rref: np.ndarray
    disp2: np.ndarray
    moved: np.ndarray


class Books(NamedTuple):
    """The dissipation books: ``diss`` the cumulative totals, J (4 columns, then 2 per further
    wall class), ``seg (S, 4)`` the same per X segment of width ``seg_w`` m from ``seg_x0`` m
    (no rows: no segments)."""

    diss: np.ndarray
    seg: np.ndarray
    seg_x0: float
    seg_w: float


class Lists(NamedTuple):
    """The Verlet lists and the sub-contact history (a b... name is of body pairs, a w... name
    of body-wall pairs).

    ``pairs (P, 2)`` body pairs ``i < j`` within the skin, sorted; ``boff (N + 1,)`` and
    ``bent (2 P,)`` their CSR per body (body ``b``'s entries ``bent[boff[b]:boff[b + 1]]``
    hold ``pair << 1 | side``, side 0: the body is the pair's first); ``wpairs (W, 2)`` (body,
    wall element), sorted, and ``woff (N + 1,)`` (body ``b``'s pairs are
    ``wpairs[woff[b]:woff[b + 1]]``). ``feat (P, K)``, ``slot (P, K, NSLOT)``, ``cnt (P,)``:
    the sub-contacts of this step, feature ids, slot values (columns ``S_*`` of
    ``_contact_kernels``) and counts; ``feat2``, ``slot2``, ``cnt2`` the same for the next step
    (swapped after each step); ``wfeat`` ... ``wcnt2`` the same of the wall pairs. The history
    arrays may be capacity buffers, longer than their list (``_system_kernels``).
    """

    pairs: np.ndarray
    boff: np.ndarray
    bent: np.ndarray
    feat: np.ndarray
    slot: np.ndarray
    cnt: np.ndarray
    feat2: np.ndarray
    slot2: np.ndarray
    cnt2: np.ndarray
    wpairs: np.ndarray
    woff: np.ndarray
    wfeat: np.ndarray
    wslot: np.ndarray
    wcnt: np.ndarray
    wfeat2: np.ndarray
    wslot2: np.ndarray
    wcnt2: np.ndarray


class Work(NamedTuple):
    """The step's per-pair results: per body pair ``pf (P, NPF)`` force and torques, ``pe (P,
    NPE)`` energy increments, ``ovf (P,)`` overflow flags, ``gap (P,)`` the distance bounds
    (m) of the pair skipping (no rows: no skipping); per body-wall pair ``wpf``, ``wpe``,
    ``wovf``. May be capacity buffers, longer than their list."""

    pf: np.ndarray
    pe: np.ndarray
    ovf: np.ndarray
    gap: np.ndarray
    wpf: np.ndarray
    wpe: np.ndarray
    wovf: np.ndarray


class Scratch(NamedTuple):
    """The narrow phase's scratch, a row per thread (``_contact_kernels.thread_scratch``):
    ``sc (T, SCRATCH_ROWS, 7)`` and ``vl (T, 8, 3)`` the work rows of ``box_box`` and
    ``box_wall``, ``cf (T, K)`` and ``cb (T, K, CB_COLS)`` a pair's candidate contacts;
    ``zero (3,)`` a static wall's velocity (read only)."""

    sc: np.ndarray
    vl: np.ndarray
    cf: np.ndarray
    cb: np.ndarray
    zero: np.ndarray


class Slots(NamedTuple):
    """One set of sub-contact history of a list: ``feat (P, K)``, ``slot (P, K, NSLOT)``,
    ``cnt (P,)`` (the ``feat, slot, cnt`` of :class:`Lists`)."""

    feat: np.ndarray
    slot: np.ndarray
    cnt: np.ndarray


class Motion(NamedTuple):
    """One body's motion, as the contact law sees it: ``x (3,)`` its centre, m, ``v (3,)`` its
    velocity, m/s, ``w (3,)`` its lab-frame angular velocity, rad/s (a static wall: its
    contact point's body, zero velocities)."""

    x: np.ndarray
    v: np.ndarray
    w: np.ndarray


def _group_type(cls, *field_types):
    """The Numba type of a group ``cls`` whose fields have ``field_types``, for explicit
    signatures (a group of one type throughout is a NamedUniTuple, as Numba types it)."""
    if len(field_types) != len(cls._fields):
        raise ValueError(f"{cls.__name__} has {len(cls._fields)} fields; got {len(field_types)} types")
    return nt.BaseTuple.from_types(field_types, cls)


# The groups' types in explicit signatures (the contact law's): C-ordered float64 and int64.
SLOTS = _group_type(Slots, I2, F3, I1)
MOTION = _group_type(Motion, F1, F1, F1)
