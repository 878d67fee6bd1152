"""Time integration kernels (Numba): velocity Verlet for translation, unit quaternions and the
body-frame angular velocity for rotation, and the per-body reduction of pair forces.

Rotation: the angular momentum ``L`` (lab frame) receives the torque kicks exactly; between kicks
the body rotates freely with ``omega_body = I^-1 R^T L``, which is what Euler's equations
``I dw/dt + w x (I w) = 0`` in the body frame describe. The free rotation over a step is done with
a midpoint quaternion update (second order, keeps ``L`` exactly and ``|q| = 1`` by
normalisation).
"""

from __future__ import annotations

import math

from numba import njit, prange
from numba import types as nt

from ._config import F1, F2, F3, F64, I1, I64, JIT, JIT_PARALLEL


@njit(**JIT)
def quat_to_matrix(q0, q1, q2, q3, R):
    R[0, 0] = 1.0 - 2.0 * (q2 * q2 + q3 * q3)
    R[0, 1] = 2.0 * (q1 * q2 - q0 * q3)
    R[0, 2] = 2.0 * (q1 * q3 + q0 * q2)
    R[1, 0] = 2.0 * (q1 * q2 + q0 * q3)
    R[1, 1] = 1.0 - 2.0 * (q1 * q1 + q3 * q3)
    R[1, 2] = 2.0 * (q2 * q3 - q0 * q1)
    R[2, 0] = 2.0 * (q1 * q3 - q0 * q2)
    R[2, 1] = 2.0 * (q2 * q3 + q0 * q1)
    R[2, 2] = 1.0 - 2.0 * (q1 * q1 + q2 * q2)


@njit(**JIT)
def _body_omega(R, L, invI):
    """omega in the body frame: I^-1 R^T L."""
    w0 = (R[0, 0] * L[0] + R[1, 0] * L[1] + R[2, 0] * L[2]) * invI[0]
    w1 = (R[0, 1] * L[0] + R[1, 1] * L[1] + R[2, 1] * L[2]) * invI[1]
    w2 = (R[0, 2] * L[0] + R[1, 2] * L[1] + R[2, 2] * L[2]) * invI[2]
    return w0, w1, w2


@njit(**JIT)
def _body_omega_at(q0, q1, q2, q3, L, invI):
    """omega in the body frame, I^-1 R^T L, at the orientation q: ``_body_omega`` of the matrix
    ``quat_to_matrix`` makes, the same arithmetic on scalars (no scratch matrix per body)."""
    r00 = 1.0 - 2.0 * (q2 * q2 + q3 * q3)
    r01 = 2.0 * (q1 * q2 - q0 * q3)
    r02 = 2.0 * (q1 * q3 + q0 * q2)
    r10 = 2.0 * (q1 * q2 + q0 * q3)
    r11 = 1.0 - 2.0 * (q1 * q1 + q3 * q3)
    r12 = 2.0 * (q2 * q3 - q0 * q1)
    r20 = 2.0 * (q1 * q3 - q0 * q2)
    r21 = 2.0 * (q2 * q3 + q0 * q1)
    r22 = 1.0 - 2.0 * (q1 * q1 + q2 * q2)
    w0 = (r00 * L[0] + r10 * L[1] + r20 * L[2]) * invI[0]
    w1 = (r01 * L[0] + r11 * L[1] + r21 * L[2]) * invI[1]
    w2 = (r02 * L[0] + r12 * L[1] + r22 * L[2]) * invI[2]
    return w0, w1, w2


@njit(**JIT)
def _rotate_quat(q0, q1, q2, q3, w0, w1, w2, h):
    """q * exp(w h / 2) with w in the body frame (right multiplication)."""
    wn = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    if wn * h == 0.0:
        return q0, q1, q2, q3
    half = 0.5 * wn * h
    c = math.cos(half)
    s = math.sin(half) / wn
    e0, e1, e2, e3 = c, s * w0, s * w1, s * w2
    r0 = q0 * e0 - q1 * e1 - q2 * e2 - q3 * e3
    r1 = q0 * e1 + q1 * e0 + q2 * e3 - q3 * e2
    r2 = q0 * e2 - q1 * e3 + q2 * e0 + q3 * e1
    r3 = q0 * e3 + q1 * e2 - q2 * e1 + q3 * e0
    nrm = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3)
    return r0 / nrm, r1 / nrm, r2 / nrm, r3 / nrm


@njit(**JIT)
def lab_omega(R, L, invI, out):
    w0, w1, w2 = _body_omega(R, L, invI)
    out[0] = R[0, 0] * w0 + R[0, 1] * w1 + R[0, 2] * w2
    out[1] = R[1, 0] * w0 + R[1, 1] * w1 + R[1, 2] * w2
    out[2] = R[2, 0] * w0 + R[2, 1] * w1 + R[2, 2] * w2


@njit(F64(I64, F2, F3, F2, F3, F2, F1), **JIT)
def _moved2(b, pos, rot, xref, rref, bcore, bsweep):
    """Squared bound on how far any point of body b moved since (xref, rref): the largest
    displacement of a core vertex (the maximum of a convex function over the box) plus the
    sweep radius times the Frobenius norm of the rotation change."""
    fro = 0.0
    for r in range(3):
        for c in range(3):
            fro += (rot[b, r, c] - rref[b, r, c]) ** 2
    best = 0.0
    for k in range(8):
        s0 = bcore[b, 0] if k & 1 else -bcore[b, 0]
        s1 = bcore[b, 1] if k & 2 else -bcore[b, 1]
        s2 = bcore[b, 2] if k & 4 else -bcore[b, 2]
        m2 = 0.0
        for r in range(3):
            d = (pos[b, r] - xref[b, r] + (rot[b, r, 0] - rref[b, r, 0]) * s0
                 + (rot[b, r, 1] - rref[b, r, 1]) * s1 + (rot[b, r, 2] - rref[b, r, 2]) * s2)
            m2 += d * d
        if m2 > best:
            best = m2
    d = math.sqrt(best) + bsweep[b] * math.sqrt(fro)
    return d * d


# The per-body helpers take plain arrays, not groups: a field read from a group is a new
# reference to its array (an atomic count up and down), which a helper called once per body
# per step pays on every call; the parallel loops read their groups' fields once, before the
# loop.
@njit(nt.void(I64, F2, F2, F2, F2, F3, F2, F2, F64), **JIT)
def _drift_body(b, pos, vel, angmom, quat, rot, omg, invI, dt):
    """Drift body b by dt: position, orientation (midpoint rule), half-step lab omega (the
    callers then bound its displacement, ``_moved2``)."""
    for k in range(3):
        pos[b, k] += dt * vel[b, k]
    q0, q1, q2, q3 = quat[b, 0], quat[b, 1], quat[b, 2], quat[b, 3]
    w0, w1, w2 = _body_omega(rot[b], angmom[b], invI[b])
    m0, m1, m2, m3 = _rotate_quat(q0, q1, q2, q3, w0, w1, w2, 0.5 * dt)
    w0, w1, w2 = _body_omega_at(m0, m1, m2, m3, angmom[b], invI[b])
    q0, q1, q2, q3 = _rotate_quat(q0, q1, q2, q3, w0, w1, w2, dt)
    quat[b, 0] = q0
    quat[b, 1] = q1
    quat[b, 2] = q2
    quat[b, 3] = q3
    quat_to_matrix(q0, q1, q2, q3, rot[b])
    lab_omega(rot[b], angmom[b], invI[b], omg[b])


@njit(**JIT_PARALLEL)
def kick_drift(bodies, props, track, dt):
    """Half kick with the forces of the current step, then a full drift; ``bodies.omg``
    becomes the half-step angular velocity (lab), ``track.disp2`` the squared bound on the
    displacement of any point of the body since the pose (``track.xref``, ``track.rref``) of
    the last list build."""
    pos, vel, angmom, quat, rot, omg = (bodies.pos, bodies.vel, bodies.angmom, bodies.quat,
                                        bodies.rot, bodies.omg)
    force, torque = bodies.force, bodies.torque
    invm, invI, bcore, bsweep = props.invm, props.invI, props.bcore, props.bsweep
    xref, rref, disp2 = track.xref, track.rref, track.disp2
    n = pos.shape[0]
    for b in prange(n):
        for k in range(3):
            vel[b, k] += 0.5 * dt * force[b, k] * invm[b]
            angmom[b, k] += 0.5 * dt * torque[b, k]
        _drift_body(b, pos, vel, angmom, quat, rot, omg, invI, dt)
        disp2[b] = _moved2(b, pos, rot, xref, rref, bcore, bsweep)


@njit(**JIT_PARALLEL)
def kick(bodies, props, dt):
    """Second half kick; ``bodies.omg`` becomes the full-step angular velocity (lab)."""
    vel, angmom, rot, omg = bodies.vel, bodies.angmom, bodies.rot, bodies.omg
    force, torque = bodies.force, bodies.torque
    invm, invI = props.invm, props.invI
    n = vel.shape[0]
    for b in prange(n):
        for k in range(3):
            vel[b, k] += 0.5 * dt * force[b, k] * invm[b]
            angmom[b, k] += 0.5 * dt * torque[b, k]
        lab_omega(rot[b], angmom[b], invI[b], omg[b])


@njit(nt.void(I64, F1, F1, I1, I1, F2, I1, F2, F2, F2), **JIT)
def _reduce_body(b, mass, gravity, boff, bent, pf, woff, wpf, force, torque):
    f0 = mass[b] * gravity[0]
    f1 = mass[b] * gravity[1]
    f2 = mass[b] * gravity[2]
    t0 = t1 = t2 = 0.0
    for e in range(boff[b], boff[b + 1]):
        p = bent[e] >> 1
        if bent[e] & 1 == 0:
            f0 += pf[p, 0]
            f1 += pf[p, 1]
            f2 += pf[p, 2]
            t0 += pf[p, 3]
            t1 += pf[p, 4]
            t2 += pf[p, 5]
        else:
            f0 -= pf[p, 0]
            f1 -= pf[p, 1]
            f2 -= pf[p, 2]
            t0 += pf[p, 6]
            t1 += pf[p, 7]
            t2 += pf[p, 8]
    for p in range(woff[b], woff[b + 1]):
        f0 += wpf[p, 0]
        f1 += wpf[p, 1]
        f2 += wpf[p, 2]
        t0 += wpf[p, 3]
        t1 += wpf[p, 4]
        t2 += wpf[p, 5]
    force[b, 0] = f0
    force[b, 1] = f1
    force[b, 2] = f2
    torque[b, 0] = t0
    torque[b, 1] = t1
    torque[b, 2] = t2


@njit(**JIT_PARALLEL)
def reduce_forces(bodies, props, lists, work, gravity):
    """Per-body force and torque (into ``bodies.force``, ``bodies.torque``): ``gravity`` + the
    pair results ``work.pf``, ``work.wpf`` of the body's pairs (``lists.boff``, ``lists.bent``,
    ``lists.woff``), an explicit reduction in a fixed order, so results do not depend on
    thread scheduling."""
    force, torque = bodies.force, bodies.torque
    mass = props.mass
    boff, bent, woff = lists.boff, lists.bent, lists.woff
    pf, wpf = work.pf, work.wpf
    n = mass.shape[0]
    for b in prange(n):
        _reduce_body(b, mass, gravity, boff, bent, pf, woff, wpf, force, torque)


@njit(**JIT_PARALLEL)
def reduce_kick_drift(bodies, props, lists, work, track, gravity, dt):
    """Fused step boundary: reduce the last forces (:func:`reduce_forces`), kick by a full dt
    (the second half kick of one step and the first of the next) and drift
    (:func:`kick_drift`); one fork-join instead of three."""
    pos, vel, angmom, quat, rot, omg = (bodies.pos, bodies.vel, bodies.angmom, bodies.quat,
                                        bodies.rot, bodies.omg)
    force, torque = bodies.force, bodies.torque
    mass, invm, invI, bcore, bsweep = props.mass, props.invm, props.invI, props.bcore, props.bsweep
    boff, bent, woff = lists.boff, lists.bent, lists.woff
    pf, wpf = work.pf, work.wpf
    xref, rref, disp2 = track.xref, track.rref, track.disp2
    n = mass.shape[0]
    for b in prange(n):
        _reduce_body(b, mass, gravity, boff, bent, pf, woff, wpf, force, torque)
        for k in range(3):
            vel[b, k] += dt * force[b, k] * invm[b]
            angmom[b, k] += dt * torque[b, k]
        _drift_body(b, pos, vel, angmom, quat, rot, omg, invI, dt)
        disp2[b] = _moved2(b, pos, rot, xref, rref, bcore, bsweep)


@njit(nt.void(F2, I64, I64, F1, F2, F64, F64), **JIT)
def _add_dissipation(pe, p, column, diss, seg, x0, width):
    diss[column] += pe[p, 0]
    diss[column + 1] += pe[p, 1]
    ns = seg.shape[0]
    if ns > 0:
        k = int(math.floor((pe[p, 2] - x0) / width))
        if k < 0:
            k = 0
        elif k >= ns:
            k = ns - 1
        seg[k, column] += pe[p, 0]
        seg[k, column + 1] += pe[p, 1]


@njit(**JIT)
def accumulate_dissipation(pe, column, books):
    """Add a step's per-pair dissipation ``pe`` to the cumulative totals and the X segments of
    ``books``.

    ``column`` is 0 for brick-substrate pairs (columns bs_normal, bs_tangential) and 2 for
    brick-brick pairs. Contacts outside the segment range go to the first or last segment.
    """
    diss = books.diss
    seg = books.seg
    x0 = books.seg_x0
    width = books.seg_w
    for p in range(pe.shape[0]):
        if pe[p, 3] == 0.0:
            continue
        _add_dissipation(pe, p, column, diss, seg, x0, width)


@njit(**JIT)
def accumulate_wall_dissipation(wpe, wpairs, wclass, books):
    """Body-wall pairs' dissipation, booked by the element's contact class ``wclass``.

    Class 0 (brick_substrate) goes to columns 0-1 of the totals and of the X segments (the
    paper's Fig. 9b); class ``c >= 1`` (a wall class of its own, such as the release box) to
    columns ``4 + 2 (c - 1)`` and ``+ 1`` of the totals only: it is not substrate dissipation.
    """
    diss = books.diss
    seg = books.seg
    x0 = books.seg_x0
    width = books.seg_w
    no_seg = seg[:0]
    for p in range(wpe.shape[0]):
        if wpe[p, 3] == 0.0:
            continue
        c = wclass[wpairs[p, 1]]
        if c == 0:
            _add_dissipation(wpe, p, 0, diss, seg, x0, width)
        else:
            _add_dissipation(wpe, p, 4 + 2 * (c - 1), diss, no_seg, x0, width)
