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

Arguments: the arrays travel in the named groups of ``_config`` (``Params``, ``Bodies``,
``Props``, ``Walls``, ``Track``, ``Books``, ``Lists``, ``Work``, ``Scratch``), each field read by
name; a kernel reads a group's fields into locals before its loops, since each read of a field is
a new reference to its array (an atomic count up and down).

Memory: the loop allocates nothing while the lists fit their buffers. The history and the
per-pair work arrays are capacity buffers, made by the caller (:func:`new_slots`,
:func:`new_work`, ``thread_scratch``) with room to spare (:func:`capacity`) and reused across
rebuilds; the kernels take the whole buffers and use the rows of their lists (``P``, ``W``). A
rebuild carries the history from the current buffers into the next ones and cleans the rest
(:func:`carry_into`), so both hold exactly what freshly made ones would; only a list longer than
its buffers makes larger ones (half as large again). The list builders themselves still allocate
at a rebuild (the cell list, the pair lists and their CSR: O(N + P) integers).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._config import JIT, MAX_SUBCONTACTS, Lists, Params, Work
from ._contact_kernels import NPE, NPF, NSLOT, all_forces
from ._gap_kernels import pair_gaps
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
def _with_room(work, P, W):
    """These work buffers if they hold ``P`` body pairs and ``W`` body-wall pairs, else (side by
    side) new ones of :func:`capacity` rows."""
    pf, pe, ovf = work_with_room(work.pf, work.pe, work.ovf, P)
    gap = gap_with_room(work.gap, P)
    wpf, wpe, wovf = work_with_room(work.wpf, work.wpe, work.wovf, W)
    return Work(pf=pf, pe=pe, ovf=ovf, gap=gap, wpf=wpf, wpe=wpe, wovf=wovf)


@njit(**JIT)
def _swapped(lists):
    """The lists with their two history sets exchanged: the next step reads what this one
    wrote."""
    return Lists(pairs=lists.pairs, boff=lists.boff, bent=lists.bent,
                 feat=lists.feat2, slot=lists.slot2, cnt=lists.cnt2,
                 feat2=lists.feat, slot2=lists.slot, cnt2=lists.cnt,
                 wpairs=lists.wpairs, woff=lists.woff,
                 wfeat=lists.wfeat2, wslot=lists.wslot2, wcnt=lists.wcnt2,
                 wfeat2=lists.wfeat, wslot2=lists.wslot, wcnt2=lists.wcnt)


@njit(**JIT)
def _rebuilt(bodies, props, walls, skin, lists):
    """New Verlet lists from the current positions, the history carried into them
    (:func:`carry_into`)."""
    pos = bodies.pos
    n = pos.shape[0]
    npairs = build_pairs(pos, props.brad, skin, bodies.rot, props.bext)
    feat, slot, cnt, feat2, slot2, cnt2 = carry_into(
        lists.pairs, lists.feat, lists.slot, lists.cnt, lists.feat2, lists.slot2, lists.cnt2,
        npairs, n)
    boff, bent = body_pair_index(npairs, n)
    nw, woff = build_wall_pairs(pos, props.brad, skin, walls.wtype, walls.wdata, walls.wactive,
                                walls.lo, walls.hi)
    wfeat, wslot, wcnt, wfeat2, wslot2, wcnt2 = carry_into(
        lists.wpairs, lists.wfeat, lists.wslot, lists.wcnt, lists.wfeat2, lists.wslot2,
        lists.wcnt2, nw, walls.wtype.shape[0])
    return Lists(pairs=npairs, boff=boff, bent=bent, feat=feat, slot=slot, cnt=cnt,
                 feat2=feat2, slot2=slot2, cnt2=cnt2, wpairs=nw, woff=woff, wfeat=wfeat,
                 wslot=wslot, wcnt=wcnt, wfeat2=wfeat2, wslot2=wslot2, wcnt2=wcnt2)


@njit(**JIT)
def advance(nsteps, pending, finish, params, bodies, props, walls, track, books, lists, work,
            scratch):
    """Run up to ``nsteps`` steps. Returns ``(done, status, rebuilds, overflow, lists, work,
    pending)``.

    The arrays come in the named groups of ``_config``: ``params`` (:class:`Params`),
    ``bodies`` (:class:`Bodies`, advanced in place), ``props`` (:class:`Props`), ``walls``
    (:class:`Walls`), ``track`` (:class:`Track`), ``books`` (:class:`Books`, added to),
    ``lists`` (:class:`Lists`), ``work`` (:class:`Work`) and ``scratch`` (:class:`Scratch`,
    from ``thread_scratch``).

    ``pending``: the previous call ended with ``finish=False``, its last forces computed (in
    ``work.pf``, ``work.wpf``) but not yet reduced and kicked; ``finish=False`` ends this call
    so too. A run split into calls that way takes exactly the steps of one call (the fused
    boundary kick of ``reduce_kick_drift`` rounds differently from two half kicks), so that the
    adaptive thread count can cut the steps where it likes without changing a bit; a call
    with ``finish=True`` leaves the velocities at the full step, as outputs need them.

    Wall element ``w`` touches with the contact class ``params.prm_w[walls.wclass[w]]`` (class
    0: brick_substrate); ``books.diss`` has 4 columns plus 2 per further wall class.

    The history arrays of ``lists`` are buffers of at least ``P`` (``pairs``) and ``W``
    (``wpairs``) rows, clean beyond the used ones; ``work`` holds buffers of as many
    (:func:`new_work`; ``gap (P,)``), ``track.moved (N,)``. The kernels take the whole buffers
    (the lists' lengths say which rows they use). The lists and work buffers that come back
    are these, or larger ones where a list outgrew them.

    status 0: all steps done; 2: a body moved more than ``vmax_step`` in one step or a
    non-finite value appeared (the state is that of the offending step).
    """
    pos = bodies.pos
    vel = bodies.vel
    disp2 = track.disp2
    moved = track.moved
    dt = params.dt
    skin = params.skin
    gravity = params.gravity
    n = pos.shape[0]
    status = 0
    rebuilds = 0
    overflow = 0
    done = 0
    work = _with_room(work, lists.pairs.shape[0], lists.wpairs.shape[0])
    # Pairs that cannot touch yet are skipped: their distance bound at the pose of the last
    # list build (xref, rref) against how far their bodies have moved since. A call that
    # continues a pending one finds the bounds of the same build in ``gap`` already.
    if not pending:
        pair_gaps(lists.pairs, track.xref, track.rref, props.species, props.half, props.rad,
                  work.gap[:lists.pairs.shape[0]])
    for _ in range(nsteps):
        if pending:  # forces of the last step computed but not yet reduced and kicked
            reduce_kick_drift(bodies, props, lists, work, track, gravity, dt)
        else:
            kick_drift(bodies, props, track, dt)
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
        if not finite or math.sqrt(vmax) * dt > params.vmax_step:
            status = 2
            break
        if dmax > 0.25 * skin * skin:
            rebuilds += 1
            lists = _rebuilt(bodies, props, walls, skin, lists)
            work = _with_room(work, lists.pairs.shape[0], lists.wpairs.shape[0])
            track.xref[:] = pos
            track.rref[:] = bodies.rot
            pair_gaps(lists.pairs, track.xref, track.rref, props.species, props.half,
                      props.rad, work.gap[:lists.pairs.shape[0]])
            moved[:] = 0.0
        all_forces(params, bodies, props, walls, lists, work, moved, scratch)
        pending = True
        P = lists.pairs.shape[0]
        W = lists.wpairs.shape[0]
        accumulate_wall_dissipation(work.wpe[:W], lists.wpairs, walls.wclass, books)
        accumulate_dissipation(work.pe[:P], 2, books)
        # a group's field read once, not in the loop (each read is a new reference)
        ovf = work.ovf
        wovf = work.wovf
        for p in range(P):
            overflow += ovf[p]
        for p in range(W):
            overflow += wovf[p]
        lists = _swapped(lists)
        done += 1
    if pending and (finish or status != 0):
        reduce_forces(bodies, props, lists, work, gravity)
        kick(bodies, props, dt)
        pending = False
    return done, status, rebuilds, overflow, lists, work, pending


@njit(**JIT)
def initial_forces(params, bodies, props, walls, lists, scratch):
    """Forces at the initial state (dt = 0: no increments, only overlaps present at start),
    into ``bodies.force`` and ``bodies.torque``. The groups as for :func:`advance`; the
    history of ``lists`` may be buffers longer than the lists."""
    P = lists.pairs.shape[0]
    W = lists.wpairs.shape[0]
    # The step's own kernel, every pair evaluated (no gaps: nothing skipped): a simulation
    # then compiles one parallel force loop, not three (the benchmark's time split,
    # bench/engine_bench.py, runs the same chunks apart).
    none = np.empty(0)
    work = Work(pf=np.zeros((P, NPF)), pe=np.zeros((P, NPE)), ovf=np.zeros(P, dtype=np.bool_),
                gap=none, wpf=np.zeros((W, NPF)), wpe=np.zeros((W, NPE)),
                wovf=np.zeros(W, dtype=np.bool_))
    at_rest = Params(dt=0.0, gravity=params.gravity, skin=params.skin,
                     vmax_step=params.vmax_step, prm_bb=params.prm_bb, prm_w=params.prm_w)
    all_forces(at_rest, bodies, props, walls, lists, work, none, scratch)
    reduce_forces(bodies, props, lists, work, params.gravity)
