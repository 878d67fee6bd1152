"""Numba kernels of contact detection and the contact law (paper Sect. 2, eqs. 1-4).

Conventions shared by every kernel here:

- A body pair ``(i, j)`` has ``i < j``; body ``i`` is "A", body ``j`` is "B". The normal ``n`` of a
  sub-contact points from B to A; the force ``F = f_n n + f_t`` acts on A and ``-F`` on B. For a
  body-wall pair the wall is B.
- A sub-contact is identified within its pair by a feature id that survives frame to frame, so the
  tangential force history follows the same geometric feature:
  body pairs: 0-7 vertex of A against the core box of B, 8-15 vertex of B against A,
  16 + 12 ea + eb edge ea of A against edge eb of B;
  wall pairs: 0-7 vertex against the wall element, 8-19 edge against a mesh edge, 20 mesh edge
  against a face of the core box, 21 mesh vertex against the core box.
- Slot storage per pair: ``feat (P, K)`` and ``slot (P, K, NSLOT)`` with the columns below.
- Each pair writes its own rows of ``pf`` (force and torques) and ``pe`` (energy increments); the
  per-body reduction is a separate kernel (no shared accumulation inside ``prange``).
- The narrow phase's scratch is per thread (:func:`thread_scratch`, row ``get_thread_id()``),
  made once by the caller: a chunk of pairs runs on one thread from start to end, and every
  scratch entry is written before it is read within one pair's test.
- The force kernels take their arrays in the named groups of ``_config`` (``Params``,
  ``Bodies``, ``Props``, ``Walls``, ``Lists``, ``Work``, ``Scratch``; ``Slots`` and ``Motion``
  for the contact law), read by field name.
"""

from __future__ import annotations

import math

import numpy as np
from numba import get_thread_id, njit, prange
from numba import types as nt

from ._box_box_kernels import box_box
from ._config import (
    EDGE_MARGIN,
    EN2,
    F1,
    F2,
    F64,
    I1,
    I64,
    JIT,
    JIT_PARALLEL,
    KN,
    KT,
    MAX_SUBCONTACTS,
    MOTION,
    MU,
    SLOTS,
    Motion,
    Scratch,
    Slots,
)
from ._geometry_kernels import (
    CB_COLS,
    CB_NORMAL,
    CB_NORMAL2,
    CB_OVERLAP,
    CB_POINT,
    CB_POINT2,
    CB_SECONDARY,
    SCRATCH_ROWS,
    WALL_PLANE,
    WALL_POINT,
    WALL_RECTANGLE,
    WALL_SEGMENT,
    WALL_TRIANGLE,
)
from ._wall_kernels import box_wall

__all__ = ["WALL_PLANE", "WALL_RECTANGLE", "WALL_TRIANGLE", "WALL_SEGMENT", "WALL_POINT",
           "box_box", "box_wall", "contact_law", "all_forces", "thread_scratch",
           "elastic_energy", "wall_elastic_energy", "K", "NSLOT"]

K = MAX_SUBCONTACTS
# Slot columns.
S_FN, S_FT, S_H, S_N, S_C, S_W = 0, 1, 4, 5, 8, 11
NSLOT = 12
# Pair-force columns: force on A (3), torque on A (3), torque on B (3).
NPF = 9
# Pair-energy columns: dissipated normal, dissipated tangential, x of the contacts (for segments),
# and a flag telling whether the pair had any contact activity this step.
NPE = 4

@njit(nt.void(I64, I64, I1, F2, SLOTS, SLOTS, MOTION, MOTION, F1, F64, F2, F2), **JIT)
def contact_law(p, m, cf, cb, old, new, a, b, prm, dt, pf, pe):
    """Forces of the ``m`` sub-contacts of pair ``p`` (eqs. 1-2) and their energy increments.

    ``cf``, ``cb``: the candidate contacts (the narrow phase's); ``old``, ``new``: the history
    sets (:class:`~flowpost.engine.dem._config.Slots`) this step reads and writes; ``a``, ``b``: the
    pair's bodies A and B (:class:`~flowpost.engine.dem._config.Motion`); ``prm`` the contact class;
    results into row ``p`` of ``pf`` and ``pe``.

    History (f_n, f_t, h_n, normal, point) is looked up in the old slots by feature id; old slots
    without a successor are closed (their stored elastic energy is released as dissipation,
    less the work their force does during the last half step). Work is measured as the power of
    the contact forces on the bodies with the half-step velocities, the displacement the
    integrator actually applies, so the energy balance closes up to the integrator's error.
    """
    ofeat = old.feat
    oslot = old.slot
    ocount = old.cnt
    nfeat = new.feat
    nslot = new.slot
    ncount = new.cnt
    xA = a.x
    vA = a.v
    wA = a.w
    xB = b.x
    vB = b.v
    wB = b.w
    kn = prm[KN]
    en2 = prm[EN2]
    kt = prm[KT]
    mu = prm[MU]
    if m > K:
        m = K
    F0 = F1 = F2 = 0.0
    TA0 = TA1 = TA2 = 0.0
    TB0 = TB1 = TB2 = 0.0
    dDn = 0.0
    dDt = 0.0
    xs = 0.0
    no = ocount[p]
    matched = 0
    for q in range(m):
        f = cf[q]
        n0 = cb[q, CB_NORMAL + 0]
        n1 = cb[q, CB_NORMAL + 1]
        n2 = cb[q, CB_NORMAL + 2]
        c0 = cb[q, CB_POINT + 0]
        c1 = cb[q, CB_POINT + 1]
        c2 = cb[q, CB_POINT + 2]
        h = cb[q, CB_OVERLAP]
        found = -1
        for o in range(no):
            if ofeat[p, o] == f:
                found = o
                break
        if found >= 0:
            matched |= 1 << found
            fn0 = oslot[p, found, S_FN]
            u0 = oslot[p, found, S_FT]
            u1 = oslot[p, found, S_FT + 1]
            u2 = oslot[p, found, S_FT + 2]
            h0 = oslot[p, found, S_H]
            m0 = oslot[p, found, S_N]
            m1 = oslot[p, found, S_N + 1]
            m2 = oslot[p, found, S_N + 2]
        else:
            fn0 = u0 = u1 = u2 = h0 = 0.0
            m0 = n0
            m1 = n1
            m2 = n2
        ra0 = c0 - xA[0]
        ra1 = c1 - xA[1]
        ra2 = c2 - xA[2]
        rb0 = c0 - xB[0]
        rb1 = c1 - xB[1]
        rb2 = c2 - xB[2]
        vr0 = (vA[0] + wA[1] * ra2 - wA[2] * ra1) - (vB[0] + wB[1] * rb2 - wB[2] * rb1)
        vr1 = (vA[1] + wA[2] * ra0 - wA[0] * ra2) - (vB[1] + wB[2] * rb0 - wB[0] * rb2)
        vr2 = (vA[2] + wA[0] * ra1 - wA[1] * ra0) - (vB[2] + wB[0] * rb1 - wB[1] * rb0)
        vn = vr0 * n0 + vr1 * n1 + vr2 * n2
        # Eq. 1: incremental loading with kn, unloading on the line en2 kn h; never attractive.
        dh = h - h0
        if dh >= 0.0:
            fn = fn0 + kn * dh
        else:
            fn = en2 * kn * h
        if fn < 0.0:
            fn = 0.0
        # Eq. 2 with Hart et al. (1988): rotate the old tangential force into the new tangent
        # plane keeping its magnitude, add the elastic increment, cap at mu fn.
        un = u0 * n0 + u1 * n1 + u2 * n2
        g0 = u0 - un * n0
        g1 = u1 - un * n1
        g2 = u2 - un * n2
        mag0 = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        magr = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
        if magr > 0.0:
            sc = mag0 / magr
            g0 *= sc
            g1 *= sc
            g2 *= sc
        vt0 = vr0 - vn * n0
        vt1 = vr1 - vn * n1
        vt2 = vr2 - vn * n2
        ft0 = g0 - kt * vt0 * dt
        ft1 = g1 - kt * vt1 * dt
        ft2 = g2 - kt * vt2 * dt
        mag = math.sqrt(ft0 * ft0 + ft1 * ft1 + ft2 * ft2)
        cap = mu * fn
        if mag > cap:
            sc = cap / mag
            ft0 *= sc
            ft1 *= sc
            ft2 *= sc
            mag = cap
        # Work absorbed by the contact over the last step (trapezoid of the old and new force).
        dWn = -0.5 * (fn0 * (m0 * vr0 + m1 * vr1 + m2 * vr2) + fn * vn) * dt
        dWt = -0.5 * ((u0 + ft0) * vr0 + (u1 + ft1) * vr1 + (u2 + ft2) * vr2) * dt
        dDn += dWn - 0.5 * en2 * kn * (h * h - h0 * h0)
        dDt += dWt - 0.5 * (mag * mag - mag0 * mag0) / kt
        Fx = fn * n0 + ft0
        Fy = fn * n1 + ft1
        Fz = fn * n2 + ft2
        if cb[q, CB_SECONDARY] != 0.0:
            # Secondary of an edge-edge contact: -fn along the end vertex's normal, on that
            # vertex contact's line of action (the gradient of -h_v in h = h_ee - h_v).
            e0 = cb[q, CB_NORMAL2 + 0]
            e1 = cb[q, CB_NORMAL2 + 1]
            e2 = cb[q, CB_NORMAL2 + 2]
            sa0 = cb[q, CB_POINT2 + 0] - xA[0]
            sa1 = cb[q, CB_POINT2 + 1] - xA[1]
            sa2 = cb[q, CB_POINT2 + 2] - xA[2]
            sb0 = cb[q, CB_POINT2 + 0] - xB[0]
            sb1 = cb[q, CB_POINT2 + 1] - xB[1]
            sb2 = cb[q, CB_POINT2 + 2] - xB[2]
            ws0 = (vA[0] + wA[1] * sa2 - wA[2] * sa1) - (vB[0] + wB[1] * sb2 - wB[2] * sb1)
            ws1 = (vA[1] + wA[2] * sa0 - wA[0] * sa2) - (vB[1] + wB[2] * sb0 - wB[0] * sb2)
            ws2 = (vA[2] + wA[0] * sa1 - wA[1] * sa0) - (vB[2] + wB[0] * sb1 - wB[1] * sb0)
            old_on = found >= 0 and oslot[p, found, S_W] != 0.0
            dDn += 0.5 * ((fn0 if old_on else 0.0) + fn) * (e0 * ws0 + e1 * ws1 + e2 * ws2) * dt
            c0x = -fn * e0
            c1x = -fn * e1
            c2x = -fn * e2
            F0 += c0x
            F1 += c1x
            F2 += c2x
            TA0 += sa1 * c2x - sa2 * c1x
            TA1 += sa2 * c0x - sa0 * c2x
            TA2 += sa0 * c1x - sa1 * c0x
            TB0 -= sb1 * c2x - sb2 * c1x
            TB1 -= sb2 * c0x - sb0 * c2x
            TB2 -= sb0 * c1x - sb1 * c0x
        nslot[p, q, S_W] = cb[q, CB_SECONDARY]
        F0 += Fx
        F1 += Fy
        F2 += Fz
        TA0 += ra1 * Fz - ra2 * Fy
        TA1 += ra2 * Fx - ra0 * Fz
        TA2 += ra0 * Fy - ra1 * Fx
        TB0 -= rb1 * Fz - rb2 * Fy
        TB1 -= rb2 * Fx - rb0 * Fz
        TB2 -= rb0 * Fy - rb1 * Fx
        nfeat[p, q] = f
        nslot[p, q, S_FN] = fn
        nslot[p, q, S_FT] = ft0
        nslot[p, q, S_FT + 1] = ft1
        nslot[p, q, S_FT + 2] = ft2
        nslot[p, q, S_H] = h
        nslot[p, q, S_N] = n0
        nslot[p, q, S_N + 1] = n1
        nslot[p, q, S_N + 2] = n2
        nslot[p, q, S_C] = c0
        nslot[p, q, S_C + 1] = c1
        nslot[p, q, S_C + 2] = c2
        xs += c0
    n_dead = 0
    xd = 0.0
    for o in range(no):
        if (matched >> o) & 1:
            continue
        fn0 = oslot[p, o, S_FN]
        u0 = oslot[p, o, S_FT]
        u1 = oslot[p, o, S_FT + 1]
        u2 = oslot[p, o, S_FT + 2]
        h0 = oslot[p, o, S_H]
        c0 = oslot[p, o, S_C]
        c1 = oslot[p, o, S_C + 1]
        c2 = oslot[p, o, S_C + 2]
        ra0 = c0 - xA[0]
        ra1 = c1 - xA[1]
        ra2 = c2 - xA[2]
        rb0 = c0 - xB[0]
        rb1 = c1 - xB[1]
        rb2 = c2 - xB[2]
        vr0 = (vA[0] + wA[1] * ra2 - wA[2] * ra1) - (vB[0] + wB[1] * rb2 - wB[2] * rb1)
        vr1 = (vA[1] + wA[2] * ra0 - wA[0] * ra2) - (vB[1] + wB[2] * rb0 - wB[0] * rb2)
        vr2 = (vA[2] + wA[0] * ra1 - wA[1] * ra0) - (vB[2] + wB[0] * rb1 - wB[1] * rb0)
        dWn = -0.5 * fn0 * (oslot[p, o, S_N] * vr0 + oslot[p, o, S_N + 1] * vr1
                            + oslot[p, o, S_N + 2] * vr2) * dt
        dWt = -0.5 * (u0 * vr0 + u1 * vr1 + u2 * vr2) * dt
        dDn += dWn + 0.5 * en2 * kn * h0 * h0
        dDt += dWt + 0.5 * (u0 * u0 + u1 * u1 + u2 * u2) / kt
        n_dead += 1
        xd += c0
    ncount[p] = m
    pf[p, 0] = F0
    pf[p, 1] = F1
    pf[p, 2] = F2
    pf[p, 3] = TA0
    pf[p, 4] = TA1
    pf[p, 5] = TA2
    pf[p, 6] = TB0
    pf[p, 7] = TB1
    pf[p, 8] = TB2
    pe[p, 0] = dDn
    pe[p, 1] = dDt
    if m > 0:
        pe[p, 2] = xs / m
        pe[p, 3] = 1.0
    elif n_dead > 0:
        pe[p, 2] = xd / n_dead
        pe[p, 3] = 1.0
    else:
        pe[p, 2] = 0.0
        pe[p, 3] = 0.0


@njit(**JIT)
def _pair_chunk(lo, hi, t, params, bodies, props, lists, work, moved, scratch):
    """Body pairs ``lo:hi`` (serial; called from the parallel loops) of ``lists.pairs``, with
    the calling thread's row ``t`` of ``scratch``; the contact class ``params.prm_bb``.

    ``work.gap`` bounds each pair's distance at the pose of the last list build
    (:func:`pair_gaps`) and ``moved (N,)`` how far any point of each body has gone since; a
    pair without history whose ``moved[i] + moved[j]`` is below its gap cannot touch, and is
    skipped with the result ``box_box`` would give (no contact). A ``gap`` of fewer rows than
    the list (empty): no skipping.
    """
    pairs = lists.pairs
    pos = bodies.pos
    vel = bodies.vel
    omg = bodies.omg
    rot = bodies.rot
    species = props.species
    half = props.half
    rad = props.rad
    prm = params.prm_bb
    dt = params.dt
    old = Slots(feat=lists.feat, slot=lists.slot, cnt=lists.cnt)
    new = Slots(feat=lists.feat2, slot=lists.slot2, cnt=lists.cnt2)
    ocount = old.cnt
    ncount = new.cnt
    pf = work.pf
    pe = work.pe
    overflow = work.ovf
    gap = work.gap
    sc = scratch.sc[t]
    cf = scratch.cf[t]
    cb = scratch.cb[t]
    use_gap = gap.shape[0] >= pairs.shape[0]
    for p in range(lo, hi):
        i = pairs[p, 0]
        j = pairs[p, 1]
        if use_gap and ocount[p] == 0 and moved[i] + moved[j] < gap[p] - EDGE_MARGIN:
            m = 0
        else:
            # The Verlet list is built on oriented boxes, so the separating-axis test of
            # box_box is the first (and cheapest useful) rejection.
            m = box_box(i, j, pos, rot, species[i], species[j], half, rad, sc, cf, cb)
        overflow[p] = m > K
        if m == 0 and ocount[p] == 0:
            ncount[p] = 0
            for c in range(NPF):
                pf[p, c] = 0.0
            for c in range(NPE):
                pe[p, c] = 0.0
            continue
        contact_law(p, m, cf, cb, old, new, Motion(x=pos[i], v=vel[i], w=omg[i]),
                    Motion(x=pos[j], v=vel[j], w=omg[j]), prm, dt, pf, pe)


@njit(**JIT)
def _wall_chunk(lo, hi, t, params, bodies, props, walls, lists, work, scratch):
    """Body-wall pairs ``lo:hi`` of ``lists.wpairs`` (the wall is B, static), with the calling
    thread's row ``t`` of ``scratch``; element ``w`` touches with the contact class
    ``params.prm_w[walls.wclass[w]]``."""
    wpairs = lists.wpairs
    pos = bodies.pos
    vel = bodies.vel
    omg = bodies.omg
    rot = bodies.rot
    species = props.species
    half = props.half
    rad = props.rad
    wtype = walls.wtype
    wdata = walls.wdata
    wactive = walls.wactive
    wclass = walls.wclass
    prm_w = params.prm_w
    dt = params.dt
    old = Slots(feat=lists.wfeat, slot=lists.wslot, cnt=lists.wcnt)
    new = Slots(feat=lists.wfeat2, slot=lists.wslot2, cnt=lists.wcnt2)
    ocount = old.cnt
    ncount = new.cnt
    pf = work.wpf
    pe = work.wpe
    overflow = work.wovf
    vl = scratch.vl[t]
    cf = scratch.cf[t]
    cb = scratch.cb[t]
    # the wall's velocity and angular velocity
    zero = scratch.zero
    for p in range(lo, hi):
        b = wpairs[p, 0]
        w = wpairs[p, 1]
        s = species[b]
        m = 0
        if wactive[w]:
            m = box_wall(pos[b], rot[b], half[s], rad[s], wtype[w], wdata[w], vl, cf, cb)
        overflow[p] = m > K
        if m == 0 and ocount[p] == 0:
            ncount[p] = 0
            for c in range(NPF):
                pf[p, c] = 0.0
            for c in range(NPE):
                pe[p, c] = 0.0
            continue
        contact_law(p, m, cf, cb, old, new, Motion(x=pos[b], v=vel[b], w=omg[b]),
                    Motion(x=pos[b], v=zero, w=zero), prm_w[wclass[w]], dt, pf, pe)


#: Pairs per parallel work item (small enough to balance two threads).
CHUNK = 64


@njit(**JIT)
def thread_scratch(threads):
    """The narrow phase's scratch for ``threads`` threads (a
    :class:`~flowpost.engine.dem._config.Scratch`): ``sc (T, SCRATCH_ROWS, 7)`` and ``vl (T, 8,
    3)`` (box_box's and box_wall's work rows), ``cf (T, K)`` and ``cb (T, K, CB_COLS)`` (a
    pair's candidate contacts), and ``zero (3,)``, a static wall's velocity. Made once and
    passed to the force kernels, so that a step allocates nothing."""
    return Scratch(sc=np.empty((threads, SCRATCH_ROWS, 7)), vl=np.empty((threads, 8, 3)),
                   cf=np.empty((threads, K), dtype=np.int64),
                   cb=np.empty((threads, K, CB_COLS)), zero=np.zeros(3))


@njit(**JIT_PARALLEL)
def all_forces(params, bodies, props, walls, lists, work, moved, scratch):
    """Body pairs and body-wall pairs in one parallel loop (one fork-join per step), their
    results into ``work``'s rows and the history ``lists.feat2`` ... (``wfeat2`` ...); body
    pairs that cannot touch are skipped by ``work.gap`` and ``moved`` (see ``_pair_chunk``).
    The history and work arrays may be buffers longer than the lists (``P`` and ``W`` rows of
    them are used); ``scratch``: from :func:`thread_scratch`, for at least as many threads as
    run the loop."""
    P = lists.pairs.shape[0]
    W = lists.wpairs.shape[0]
    ncp = (P + CHUNK - 1) // CHUNK
    ncw = (W + CHUNK - 1) // CHUNK
    for ci in prange(ncp + ncw):
        t = get_thread_id()
        if ci < ncp:
            _pair_chunk(ci * CHUNK, min(P, (ci + 1) * CHUNK), t, params, bodies, props, lists,
                        work, moved, scratch)
        else:
            c = ci - ncp
            _wall_chunk(c * CHUNK, min(W, (c + 1) * CHUNK), t, params, bodies, props, walls,
                        lists, work, scratch)


@njit(**JIT)
def _slot_elastic(slot, p, q, prm):
    h = slot[p, q, S_H]
    t0 = slot[p, q, S_FT]
    t1 = slot[p, q, S_FT + 1]
    t2 = slot[p, q, S_FT + 2]
    return 0.5 * prm[EN2] * prm[KN] * h * h + 0.5 * (t0 * t0 + t1 * t1 + t2 * t2) / prm[KT]


@njit(**JIT)
def elastic_energy(count, slot, prm):
    """Stored elastic energy, J: en2 kn h^2 / 2 (recoverable on unloading) + |f_t|^2 / (2 kt)."""
    e = 0.0
    for p in range(count.shape[0]):
        for q in range(count[p]):
            e += _slot_elastic(slot, p, q, prm)
    return e


@njit(**JIT)
def wall_elastic_energy(count, slot, wpairs, wclass, prm_w):
    """Stored elastic energy of body-wall sub-contacts per wall contact class, (C,) J."""
    e = np.zeros(prm_w.shape[0])
    for p in range(count.shape[0]):
        c = wclass[wpairs[p, 1]]
        for q in range(count[p]):
            e[c] += _slot_elastic(slot, p, q, prm_w[c])
    return e
