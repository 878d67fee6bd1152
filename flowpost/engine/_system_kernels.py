"""The time-stepping loop (Numba): many steps per call, Verlet lists rebuilt inside the loop.

One step (kick-drift-kick velocity Verlet):

1. half kick with the current forces, drift positions and orientations (``kick_drift``; between
   two steps of one call the second half kick of a step, the first of the next and the drift are
   one fused loop, ``reduce_kick_drift``, to save fork-joins);
2. rebuild the Verlet lists if a point of a body moved more than ``skin / 2`` since the last build,
   carrying each pair's sub-contact history into the new list;
3. contact forces of body pairs and body-wall pairs into per-pair buffers (one ``prange``);
4. per-body reduction plus gravity, second half kick (at the start of the next step, or at the
   end of the call);
5. the step's dissipation into the cumulative totals and X segments; swap history buffers.

Memory: the loop allocates nothing while the lists fit their buffers. The history and the
per-pair work arrays are capacity buffers, made by the caller (:func:`new_slots`,
:func:`new_work`, ``thread_scratch``) with room to spare (:func:`capacity`) and reused across
rebuilds; the kernels see views of the used rows (``feat[:P]``). A rebuild carries the history
from the current buffers into the next ones and cleans the rest (:func:`carry_into`), so both
hold exactly what freshly made ones would; only a list longer than its buffers makes larger ones
(half as large again). The list builders themselves still allocate at a rebuild (the cell list,
the pair lists and their CSR: O(N + P) integers).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._config import JIT, MAX_SUBCONTACTS
from ._contact_kernels import NPE, NPF, NSLOT, all_forces, pair_gaps
from ._integrate_kernels import (
    accumulate_dissipation,
    accumulate_wall_dissipation,
    kick,
    kick_drift,
    reduce_forces,
    reduce_kick_drift,
)
from ._neighbour_kernels import body_pair_index, build_pairs, build_wall_pairs, carry_history

K = MAX_SUBCONTACTS


@njit(**JIT)
def capacity(n):
    """Rows to make for ``n`` pairs: half as many again (and 64), so that a list that grows
    between rebuilds seldom outgrows its buffers, and a growing one does so a few times only."""
    return n + n // 2 + 64


@njit(**JIT)
def new_slots(n):
    """Empty history buffers for ``n`` pairs: feature ids, slot values, counts."""
    return (np.full((n, K), -1, dtype=np.int64), np.zeros((n, K, NSLOT)),
            np.zeros(n, dtype=np.int64))


@njit(**JIT)
def new_work(n):
    """Per-pair work buffers for ``n`` pairs: forces ``(n, NPF)``, energy increments
    ``(n, NPE)``, overflow flags ``(n,)``."""
    return np.zeros((n, NPF)), np.zeros((n, NPE)), np.zeros(n, dtype=np.bool_)


@njit(**JIT)
def work_with_room(pf, pe, ovf, n):
    """These work buffers if they hold ``n`` rows, else new ones of :func:`capacity` rows (no
    content to keep: every step writes the rows it reads)."""
    if pf.shape[0] >= n:
        return pf, pe, ovf
    return new_work(capacity(n))


@njit(**JIT)
def gap_with_room(gap, n):
    """The distance bounds' buffer (m), or a new one of :func:`capacity` rows."""
    if gap.shape[0] >= n:
        return gap
    return np.zeros(capacity(n))


@njit(**JIT)
def _clean_slots(feat, slot, cnt, used, n):
    """History buffers of at least ``n`` rows, all clean (as :func:`new_slots` makes them):
    these with their first ``used`` rows cleaned (the rows beyond are clean already), or new ones.

    A sub-contact row is written with its feature id (>= 0), so a row whose id is -1 is clean.
    """
    if feat.shape[0] < n:
        return new_slots(capacity(n))
    for p in range(used):
        cnt[p] = 0
        for q in range(K):
            if feat[p, q] != -1:
                feat[p, q] = -1
                for c in range(NSLOT):
                    slot[p, q, c] = 0.0
    return feat, slot, cnt


@njit(**JIT)
def carry_into(old_pairs, feat, slot, cnt, feat2, slot2, cnt2, new_pairs, stride):
    """The history of ``old_pairs`` (rows of ``feat``, ``slot``, ``cnt``) carried to
    ``new_pairs`` in the other buffers (``feat2``...); returns ``(feat, slot, cnt, feat2, slot2,
    cnt2)`` for the new list: the carried history first, then clean buffers for the next step.

    Every row outside the used ones is clean in both buffers before and after, so they hold
    what new buffers would (a checkpoint of them is the same).
    """
    po = old_pairs.shape[0]
    pn = new_pairs.shape[0]
    f, s, c = _clean_slots(feat2, slot2, cnt2, po, pn)
    carry_history(old_pairs, feat[:po], slot[:po], cnt[:po], new_pairs, f[:pn], s[:pn], c[:pn],
                  stride)
    f2, s2, c2 = _clean_slots(feat, slot, cnt, po, pn)
    return f, s, c, f2, s2, c2


@njit(**JIT)
def advance(nsteps, pending, finish, dt, gravity, skin, vmax_step,
            pos, vel, angmom, quat, rot, omg, force, torque, mass, invm, invI,
            species, half, rad, brad, bcore, bsweep, bext,
            wtype, wdata, wactive, wclass, wlo, whi, prm_bb, prm_w,
            xref, rref, disp2, diss, seg, seg_x0, seg_w,
            pairs, boff, bent, feat, slot, cnt, feat2, slot2, cnt2,
            wpairs, woff, wfeat, wslot, wcnt, wfeat2, wslot2, wcnt2,
            pf, pe, ovf, gap, wpf, wpe, wovf, moved, sc, vl, cf, cb, zero):
    """Run up to ``nsteps`` steps. Returns ``(done, status, rebuilds, overflow, lists...,
    work..., pending)``.

    ``pending``: the previous call ended with ``finish=False``, its last forces computed (in
    ``pf``, ``wpf``) but not yet reduced and kicked; ``finish=False`` ends this call so too.
    A run split into calls that way takes exactly the steps of one call (the fused boundary
    kick of ``reduce_kick_drift`` rounds differently from two half kicks), so that the
    adaptive thread count can cut the steps where it likes without changing a bit; a call
    with ``finish=True`` leaves the velocities at the full step, as outputs need them.

    Wall element ``w`` touches with the contact class ``prm_w[wclass[w]]`` (class 0:
    brick_substrate); ``diss`` has 4 columns plus 2 per further wall class.

    ``feat`` ... ``cnt2`` and ``wfeat`` ... ``wcnt2`` are history buffers of at least ``P``
    (``pairs``) and ``W`` (``wpairs``) rows, clean beyond the used ones; ``pf, pe, ovf`` and
    ``wpf, wpe, wovf`` work buffers of as many (:func:`new_work`), ``gap (P,)``,
    ``moved (N,)``; ``sc`` ...
    ``zero`` the per-thread scratch (``thread_scratch``). They come back in the same order,
    larger ones where a list outgrew them.

    status 0: all steps done; 2: a body moved more than ``vmax_step`` in one step or a
    non-finite value appeared (the state is that of the offending step).
    """
    n = pos.shape[0]
    status = 0
    rebuilds = 0
    overflow = 0
    done = 0
    P = pairs.shape[0]
    W = wpairs.shape[0]
    pf, pe, ovf = work_with_room(pf, pe, ovf, P)
    gap = gap_with_room(gap, P)
    wpf, wpe, wovf = work_with_room(wpf, wpe, wovf, W)
    # Pairs that cannot touch yet are skipped: their distance bound at the pose of the last
    # list build (xref, rref) against how far their bodies have moved since. A call that
    # continues a pending one finds the bounds of the same build in ``gap`` already.
    if not pending:
        pair_gaps(pairs, xref, rref, species, half, rad, gap[:P])
    for _ in range(nsteps):
        if pending:  # forces of the last step computed but not yet reduced and kicked
            reduce_kick_drift(mass, gravity, boff, bent, pf[:P], woff, wpf[:W], force, torque,
                              pos, vel, angmom, quat, rot, omg, invm, invI, dt, xref, rref,
                              bcore, bsweep, disp2)
        else:
            kick_drift(pos, vel, angmom, quat, rot, omg, force, torque, invm, invI, dt, xref,
                       rref, bcore, bsweep, disp2)
        pending = False
        dmax = 0.0
        vmax = 0.0
        finite = True
        for b in range(n):
            moved[b] = math.sqrt(disp2[b])
            if disp2[b] > dmax:
                dmax = disp2[b]
            v2 = vel[b, 0] ** 2 + vel[b, 1] ** 2 + vel[b, 2] ** 2
            if v2 > vmax:
                vmax = v2
            if not (math.isfinite(disp2[b]) and math.isfinite(v2)):
                finite = False
        if not finite or math.sqrt(vmax) * dt > vmax_step:
            status = 2
            break
        if dmax > 0.25 * skin * skin:
            rebuilds += 1
            npairs = build_pairs(pos, brad, skin, rot, bext)
            feat, slot, cnt, feat2, slot2, cnt2 = carry_into(pairs, feat, slot, cnt, feat2,
                                                             slot2, cnt2, npairs, n)
            pairs = npairs
            P = pairs.shape[0]
            boff, bent = body_pair_index(pairs, n)
            nw, woff = build_wall_pairs(pos, brad, skin, wtype, wdata, wactive, wlo, whi)
            wfeat, wslot, wcnt, wfeat2, wslot2, wcnt2 = carry_into(
                wpairs, wfeat, wslot, wcnt, wfeat2, wslot2, wcnt2, nw, wtype.shape[0])
            wpairs = nw
            W = wpairs.shape[0]
            pf, pe, ovf = work_with_room(pf, pe, ovf, P)
            gap = gap_with_room(gap, P)
            wpf, wpe, wovf = work_with_room(wpf, wpe, wovf, W)
            xref[:] = pos
            rref[:] = rot
            pair_gaps(pairs, xref, rref, species, half, rad, gap[:P])
            moved[:] = 0.0
        all_forces(pairs, wpairs, pos, vel, omg, rot, species, half, rad, wtype, wdata, wactive,
                   wclass, prm_bb, prm_w, dt, feat[:P], slot[:P], cnt[:P], feat2[:P],
                   slot2[:P], cnt2[:P], pf[:P], pe[:P], ovf[:P], wfeat[:W], wslot[:W],
                   wcnt[:W], wfeat2[:W], wslot2[:W], wcnt2[:W], wpf[:W], wpe[:W], wovf[:W],
                   gap[:P], moved, sc, vl, cf, cb, zero)
        pending = True
        accumulate_wall_dissipation(wpe[:W], wpairs, wclass, diss, seg, seg_x0, seg_w)
        accumulate_dissipation(pe[:P], 2, diss, seg, seg_x0, seg_w)
        for p in range(P):
            overflow += ovf[p]
        for p in range(W):
            overflow += wovf[p]
        feat, feat2 = feat2, feat
        slot, slot2 = slot2, slot
        cnt, cnt2 = cnt2, cnt
        wfeat, wfeat2 = wfeat2, wfeat
        wslot, wslot2 = wslot2, wslot
        wcnt, wcnt2 = wcnt2, wcnt
        done += 1
    if pending and (finish or status != 0):
        reduce_forces(mass, gravity, boff, bent, pf[:P], woff, wpf[:W], force, torque)
        kick(vel, angmom, rot, omg, force, torque, invm, invI, dt)
        pending = False
    return (done, status, rebuilds, overflow,
            pairs, boff, bent, feat, slot, cnt, feat2, slot2, cnt2,
            wpairs, woff, wfeat, wslot, wcnt, wfeat2, wslot2, wcnt2,
            pf, pe, ovf, gap, wpf, wpe, wovf, pending)


@njit(**JIT)
def initial_forces(gravity, pos, vel, omg, rot, force, torque, mass, species, half, rad,
                   wtype, wdata, wactive, wclass, prm_bb, prm_w,
                   pairs, boff, bent, feat, slot, cnt, feat2, slot2, cnt2,
                   wpairs, woff, wfeat, wslot, wcnt, wfeat2, wslot2, wcnt2,
                   sc, vl, cf, cb, zero):
    """Forces at the initial state (dt = 0: no increments, only overlaps present at start).
    ``sc`` ... ``zero``: the per-thread scratch (``thread_scratch``), as for :func:`advance`."""
    pf = np.zeros((pairs.shape[0], NPF))
    pe = np.zeros((pairs.shape[0], NPE))
    ovf = np.zeros(pairs.shape[0], dtype=np.bool_)
    wpf = np.zeros((wpairs.shape[0], NPF))
    wpe = np.zeros((wpairs.shape[0], NPE))
    wovf = np.zeros(wpairs.shape[0], dtype=np.bool_)
    # The step's own kernel, every pair evaluated (no gaps: nothing skipped): a simulation
    # then compiles one parallel force loop, not three (the benchmark's time split,
    # bench/engine_bench.py, runs the same chunks apart).
    none = np.empty(0)
    all_forces(pairs, wpairs, pos, vel, omg, rot, species, half, rad, wtype, wdata, wactive,
               wclass, prm_bb, prm_w, 0.0, feat, slot, cnt, feat2, slot2, cnt2, pf, pe, ovf,
               wfeat, wslot, wcnt, wfeat2, wslot2, wcnt2, wpf, wpe, wovf, none, none,
               sc, vl, cf, cb, zero)
    reduce_forces(mass, gravity, boff, bent, pf, woff, wpf, force, torque)
