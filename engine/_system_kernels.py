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
def new_slots(n):
    """Empty history buffers for ``n`` pairs: feature ids, slot values, counts."""
    return (np.full((n, K), -1, dtype=np.int64), np.zeros((n, K, NSLOT)),
            np.zeros(n, dtype=np.int64))


@njit(**JIT)
def advance(nsteps, dt, gravity, skin, vmax_step,
            pos, vel, angmom, quat, rot, omg, force, torque, mass, invm, invI,
            species, half, rad, brad, bcore, bsweep, bext,
            wtype, wdata, wactive, wclass, wlo, whi, prm_bb, prm_w,
            xref, rref, disp2, diss, seg, seg_x0, seg_w,
            pairs, boff, bent, feat, slot, cnt, feat2, slot2, cnt2,
            wpairs, woff, wfeat, wslot, wcnt, wfeat2, wslot2, wcnt2):
    """Run up to ``nsteps`` steps. Returns ``(done, status, rebuilds, overflow, lists...)``.

    Wall element ``w`` touches with the contact class ``prm_w[wclass[w]]`` (class 0:
    brick_substrate); ``diss`` has 4 columns plus 2 per further wall class.

    status 0: all steps done; 2: a body moved more than ``vmax_step`` in one step or a
    non-finite value appeared (the state is that of the offending step).
    """
    n = pos.shape[0]
    status = 0
    rebuilds = 0
    overflow = 0
    done = 0
    pf = np.zeros((pairs.shape[0], NPF))
    pe = np.zeros((pairs.shape[0], NPE))
    ovf = np.zeros(pairs.shape[0], dtype=np.bool_)
    wpf = np.zeros((wpairs.shape[0], NPF))
    wpe = np.zeros((wpairs.shape[0], NPE))
    wovf = np.zeros(wpairs.shape[0], dtype=np.bool_)
    pending = False  # forces of the last step computed but not yet reduced and kicked
    # Pairs that cannot touch yet are skipped: their distance bound at the pose of the last
    # list build (xref, rref) against how far their bodies have moved since.
    gap = np.empty(pairs.shape[0])
    pair_gaps(pairs, xref, rref, species, half, rad, gap)
    moved = np.empty(n)
    for _ in range(nsteps):
        if pending:
            reduce_kick_drift(mass, gravity, boff, bent, pf, woff, wpf, force, torque,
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
            f_, s_, c_ = new_slots(npairs.shape[0])
            carry_history(pairs, feat, slot, cnt, npairs, f_, s_, c_, n)
            pairs = npairs
            feat, slot, cnt = f_, s_, c_
            feat2, slot2, cnt2 = new_slots(npairs.shape[0])
            boff, bent = body_pair_index(pairs, n)
            nw, woff = build_wall_pairs(pos, brad, skin, wtype, wdata, wactive, wlo, whi)
            f_, s_, c_ = new_slots(nw.shape[0])
            carry_history(wpairs, wfeat, wslot, wcnt, nw, f_, s_, c_, wtype.shape[0])
            wpairs = nw
            wfeat, wslot, wcnt = f_, s_, c_
            wfeat2, wslot2, wcnt2 = new_slots(nw.shape[0])
            pf = np.zeros((pairs.shape[0], NPF))
            pe = np.zeros((pairs.shape[0], NPE))
            ovf = np.zeros(pairs.shape[0], dtype=np.bool_)
            wpf = np.zeros((wpairs.shape[0], NPF))
            wpe = np.zeros((wpairs.shape[0], NPE))
            wovf = np.zeros(wpairs.shape[0], dtype=np.bool_)
            xref[:] = pos
            rref[:] = rot
            gap = np.empty(pairs.shape[0])
            pair_gaps(pairs, xref, rref, species, half, rad, gap)
            moved[:] = 0.0
        all_forces(pairs, wpairs, pos, vel, omg, rot, species, half, rad, wtype, wdata, wactive,
                   wclass, prm_bb, prm_w, dt, feat, slot, cnt, feat2, slot2, cnt2, pf, pe, ovf,
                   wfeat, wslot, wcnt, wfeat2, wslot2, wcnt2, wpf, wpe, wovf, gap, moved)
        pending = True
        accumulate_wall_dissipation(wpe, wpairs, wclass, diss, seg, seg_x0, seg_w)
        accumulate_dissipation(pe, 2, diss, seg, seg_x0, seg_w)
        for p in range(ovf.shape[0]):
            overflow += ovf[p]
        for p in range(wovf.shape[0]):
            overflow += wovf[p]
        feat, feat2 = feat2, feat
        slot, slot2 = slot2, slot
        cnt, cnt2 = cnt2, cnt
        wfeat, wfeat2 = wfeat2, wfeat
        wslot, wslot2 = wslot2, wslot
        wcnt, wcnt2 = wcnt2, wcnt
        done += 1
    if pending:
        reduce_forces(mass, gravity, boff, bent, pf, woff, wpf, force, torque)
        kick(vel, angmom, rot, omg, force, torque, invm, invI, dt)
    return (done, status, rebuilds, overflow,
            pairs, boff, bent, feat, slot, cnt, feat2, slot2, cnt2,
            wpairs, woff, wfeat, wslot, wcnt, wfeat2, wslot2, wcnt2)


@njit(**JIT)
def initial_forces(gravity, pos, vel, omg, rot, force, torque, mass, species, half, rad,
                   wtype, wdata, wactive, wclass, prm_bb, prm_w,
                   pairs, boff, bent, feat, slot, cnt, feat2, slot2, cnt2,
                   wpairs, woff, wfeat, wslot, wcnt, wfeat2, wslot2, wcnt2):
    """Forces at the initial state (dt = 0: no increments, only overlaps present at start)."""
    pf = np.zeros((pairs.shape[0], NPF))
    pe = np.zeros((pairs.shape[0], NPE))
    ovf = np.zeros(pairs.shape[0], dtype=np.bool_)
    wpf = np.zeros((wpairs.shape[0], NPF))
    wpe = np.zeros((wpairs.shape[0], NPE))
    wovf = np.zeros(wpairs.shape[0], dtype=np.bool_)
    # The step's own kernel, every pair evaluated (no gaps: nothing skipped): a simulation
    # then compiles one parallel force loop, not three (pair_forces and wall_forces are the
    # same chunks, kept for the benchmark's time split).
    none = np.empty(0)
    all_forces(pairs, wpairs, pos, vel, omg, rot, species, half, rad, wtype, wdata, wactive,
               wclass, prm_bb, prm_w, 0.0, feat, slot, cnt, feat2, slot2, cnt2, pf, pe, ovf,
               wfeat, wslot, wcnt, wfeat2, wslot2, wcnt2, wpf, wpe, wovf, none, none)
    reduce_forces(mass, gravity, boff, bent, pf, woff, wpf, force, torque)
