"""Numba kernel of the narrow phase between two bricks: the sub-contacts of a body pair (paper
Sect. 2.1), found as vertex-against-core-box and edge-against-edge tests between the two
spheropolyhedra's core boxes grown by their sweep radii.

Conventions (those of :mod:`flowpost.engine.dem._contact_kernels`, which calls it for every pair):
body ``i`` is "A", body ``j`` is "B", the normal points from B to A, and a sub-contact's feature
id is 0-7 for a vertex of A against the core box of B, 8-15 for a vertex of B against A, and
16 + 12 ea + eb for edge ea of A against edge eb of B.
"""

from __future__ import annotations

from typing import NamedTuple

from numba import njit

from ._config import EDGE_MARGIN, JIT, MAX_SUBCONTACTS
from ._geometry_kernels import (
    CB_NORMAL,
    CB_NORMAL2,
    CB_POINT,
    CB_SECONDARY,
    EDGES,
    SC_M,
    VSIGN,
    add_contact,
    point_box,
    point_box_distance2,
    segment_segment_interior,
)

__all__ = ["box_box"]

K = MAX_SUBCONTACTS


class Radii(NamedTuple):
    """The sweep radii of one vertex test: ``r_box`` of the body whose core box is met,
    ``r_vertex`` of the body whose vertices meet it, ``rs`` the pair's (their sum) and ``rs2``
    its square."""

    r_box: float
    r_vertex: float
    rs: float
    rs2: float


@njit(inline="always", **JIT)
def _vertex_contacts(m, row0, b, sb, radii, sign, sc, cf, cb, pos, rot, half):
    """The vertex-against-core-box sub-contacts of one body's eight vertices (``sc`` rows
    ``row0 .. row0 + 7``, in the frame of body ``b``, shape ``sb``, whose core box they meet;
    the sweep radii ``radii``, a :class:`Radii`); feature ids ``row0 + k``; the normal in the
    lab is ``sign`` times the box's outward normal (+1: A's vertices on B, -1: B's on A, so it
    points from B to A). Each vertex's overlap (or -1 when out of reach) and, for a contact,
    its normal and point go to rows ``16 + row0 + k`` for the edge-edge hand-over. Returns the
    new count."""
    r_box = radii.r_box
    r_vertex = radii.r_vertex
    rs = radii.rs
    rs2 = radii.rs2
    h0 = half[sb, 0]
    h1 = half[sb, 1]
    h2 = half[sb, 2]
    for k in range(8):
        p0 = sc[row0 + k, 0]
        p1 = sc[row0 + k, 1]
        p2 = sc[row0 + k, 2]
        # Squared distance first: most vertices are out of reach, and the normal (a square
        # root and three divisions) is only needed for the others.
        if point_box_distance2(p0, p1, p2, h0, h1, h2) >= rs2:
            sc[16 + row0 + k, 0] = -1.0
            continue
        dist, n0, n1, n2, q0, q1, q2 = point_box(p0, p1, p2, h0, h1, h2)
        sc[16 + row0 + k, 0] = rs - dist
        if dist < rs:
            off = 0.5 * (r_box + dist - r_vertex)
            c0 = q0 + n0 * off
            c1 = q1 + n1 * off
            c2 = q2 + n2 * off
            m = add_contact(
                m, row0 + k, cf, cb,
                pos[b, 0] + rot[b, 0, 0] * c0 + rot[b, 0, 1] * c1 + rot[b, 0, 2] * c2,
                pos[b, 1] + rot[b, 1, 0] * c0 + rot[b, 1, 1] * c1 + rot[b, 1, 2] * c2,
                pos[b, 2] + rot[b, 2, 0] * c0 + rot[b, 2, 1] * c1 + rot[b, 2, 2] * c2,
                sign * (rot[b, 0, 0] * n0 + rot[b, 0, 1] * n1 + rot[b, 0, 2] * n2),
                sign * (rot[b, 1, 0] * n0 + rot[b, 1, 1] * n1 + rot[b, 1, 2] * n2),
                sign * (rot[b, 2, 0] * n0 + rot[b, 2, 1] * n1 + rot[b, 2, 2] * n2),
                rs - dist,
            )
            _keep_vertex(sc, 16 + row0 + k, m - 1, cb)
    return m


@njit(inline="always", **JIT)
def _edge_candidates(row0, s_own, s_other, sc, half, rs, rsm):
    """Bit mask of the edges of one body (vertices in ``sc`` rows ``row0 .. row0 + 7``, in the
    other body's frame; shape ``s_own``) that pass the necessary conditions for an edge-edge
    contact with the other's core box (shape ``s_other``): its bounding box there overlaps the
    box grown by ``rsm``, and its bounding sphere is within ``rs`` of the box."""
    h0 = half[s_other, 0]
    h1 = half[s_other, 1]
    h2 = half[s_other, 2]
    cand = 0
    for e in range(12):
        i0 = row0 + EDGES[e, 0]
        i1 = row0 + EDGES[e, 1]
        if (min(sc[i0, 0], sc[i1, 0]) >= h0 + rsm or max(sc[i0, 0], sc[i1, 0]) <= -h0 - rsm
                or min(sc[i0, 1], sc[i1, 1]) >= h1 + rsm
                or max(sc[i0, 1], sc[i1, 1]) <= -h1 - rsm
                or min(sc[i0, 2], sc[i1, 2]) >= h2 + rsm
                or max(sc[i0, 2], sc[i1, 2]) <= -h2 - rsm):
            continue
        reach = half[s_own, e >> 2] + rs
        d2 = point_box_distance2(0.5 * (sc[i0, 0] + sc[i1, 0]), 0.5 * (sc[i0, 1] + sc[i1, 1]),
                                 0.5 * (sc[i0, 2] + sc[i1, 2]), h0, h1, h2)
        if d2 < reach * reach:
            cand |= 1 << e
    return cand


@njit(inline="always", **JIT)
def box_box(i, j, pos, rot, si, sj, half, rad, sc, cf, cb):
    """Sub-contacts between bodies i (A) and j (B), shapes si and sj; returns how many were
    found (may exceed K).

    Bodies are passed as indices into the state arrays and all scratch lives in two arrays: a
    call with many array arguments costs more than the separating-axis test (each array is
    passed as its seven fields). ``sc (SCRATCH_ROWS, 7)``: rows 0-7 A's vertices in B's frame,
    8-15 B's vertices in A's frame (columns 0-2), rows 16-31 the vertex contacts of A then B
    (overlap, lab normal, lab point), rows 32-34 ``M = RB^T RA``. Contacts go to ``cf`` (feature
    ids) and ``cb (K, CB_COLS)``: point (0-2), normal from B to A (3-5), an edge-edge contact's
    secondary normal and point (6-11, see ``contact_law``), overlap (12), secondary flag (13).
    """
    rA = rad[si]
    rB = rad[sj]
    rs = rA + rB
    rs2 = rs * rs
    # M = RB^T RA maps A's body frame to B's; t = RB^T (xA - xB) is A's centre in B's frame.
    for r in range(3):
        for c in range(3):
            sc[SC_M + r, c] = (rot[j, 0, r] * rot[i, 0, c] + rot[j, 1, r] * rot[i, 1, c]
                             + rot[j, 2, r] * rot[i, 2, c])
    d0 = pos[i, 0] - pos[j, 0]
    d1 = pos[i, 1] - pos[j, 1]
    d2 = pos[i, 2] - pos[j, 2]
    t0 = rot[j, 0, 0] * d0 + rot[j, 1, 0] * d1 + rot[j, 2, 0] * d2
    t1 = rot[j, 0, 1] * d0 + rot[j, 1, 1] * d1 + rot[j, 2, 1] * d2
    t2 = rot[j, 0, 2] * d0 + rot[j, 1, 2] * d1 + rot[j, 2, 2] * d2
    # Separating-axis pre-filter (15 axes, written out: no tuple indexing in the hot path) on
    # the core boxes grown by their sweep radii, which contain the swept bricks. In B's frame
    # A's axes are the columns of M; AM = |M| + eps guards near-parallel cross axes.
    a00 = abs(sc[SC_M + 0, 0]) + 1e-12
    a01 = abs(sc[SC_M + 0, 1]) + 1e-12
    a02 = abs(sc[SC_M + 0, 2]) + 1e-12
    a10 = abs(sc[SC_M + 1, 0]) + 1e-12
    a11 = abs(sc[SC_M + 1, 1]) + 1e-12
    a12 = abs(sc[SC_M + 1, 2]) + 1e-12
    a20 = abs(sc[SC_M + 2, 0]) + 1e-12
    a21 = abs(sc[SC_M + 2, 1]) + 1e-12
    a22 = abs(sc[SC_M + 2, 2]) + 1e-12
    m00 = sc[SC_M + 0, 0]
    m01 = sc[SC_M + 0, 1]
    m02 = sc[SC_M + 0, 2]
    m10 = sc[SC_M + 1, 0]
    m11 = sc[SC_M + 1, 1]
    m12 = sc[SC_M + 1, 2]
    m20 = sc[SC_M + 2, 0]
    m21 = sc[SC_M + 2, 1]
    m22 = sc[SC_M + 2, 2]
    eA0 = half[si, 0] + rA
    eA1 = half[si, 1] + rA
    eA2 = half[si, 2] + rA
    eB0 = half[sj, 0] + rB
    eB1 = half[sj, 1] + rB
    eB2 = half[sj, 2] + rB
    if abs(t0) > eB0 + a00 * eA0 + a01 * eA1 + a02 * eA2:
        return 0
    if abs(t1) > eB1 + a10 * eA0 + a11 * eA1 + a12 * eA2:
        return 0
    if abs(t2) > eB2 + a20 * eA0 + a21 * eA1 + a22 * eA2:
        return 0
    if abs(m00 * t0 + m10 * t1 + m20 * t2) > eA0 + a00 * eB0 + a10 * eB1 + a20 * eB2:
        return 0
    if abs(m01 * t0 + m11 * t1 + m21 * t2) > eA1 + a01 * eB0 + a11 * eB1 + a21 * eB2:
        return 0
    if abs(m02 * t0 + m12 * t1 + m22 * t2) > eA2 + a02 * eB0 + a12 * eB1 + a22 * eB2:
        return 0
    if (abs(t2 * m10 - t1 * m20) > eB1 * a20 + eB2 * a10
            + eA1 * a02 + eA2 * a01):
        return 0
    if (abs(t2 * m11 - t1 * m21) > eB1 * a21 + eB2 * a11
            + eA2 * a00 + eA0 * a02):
        return 0
    if (abs(t2 * m12 - t1 * m22) > eB1 * a22 + eB2 * a12
            + eA0 * a01 + eA1 * a00):
        return 0
    if (abs(t0 * m20 - t2 * m00) > eB2 * a00 + eB0 * a20
            + eA1 * a12 + eA2 * a11):
        return 0
    if (abs(t0 * m21 - t2 * m01) > eB2 * a01 + eB0 * a21
            + eA2 * a10 + eA0 * a12):
        return 0
    if (abs(t0 * m22 - t2 * m02) > eB2 * a02 + eB0 * a22
            + eA0 * a11 + eA1 * a10):
        return 0
    if (abs(t1 * m00 - t0 * m10) > eB0 * a10 + eB1 * a00
            + eA1 * a22 + eA2 * a21):
        return 0
    if (abs(t1 * m01 - t0 * m11) > eB0 * a11 + eB1 * a01
            + eA2 * a20 + eA0 * a22):
        return 0
    if (abs(t1 * m02 - t0 * m12) > eB0 * a12 + eB1 * a02
            + eA0 * a21 + eA1 * a20):
        return 0
    # The vertices of each body in the other's frame: A's in B's (p = t + M s, rows 0-7), B's
    # in A's (p = M^T (s - t), rows 8-15). From here on the two roles are the same tests with
    # the bodies swapped (_vertex_contacts, _edge_candidates).
    for k in range(8):
        s0 = VSIGN[k, 0] * half[si, 0]
        s1 = VSIGN[k, 1] * half[si, 1]
        s2 = VSIGN[k, 2] * half[si, 2]
        sc[k, 0] = t0 + sc[SC_M + 0, 0] * s0 + sc[SC_M + 0, 1] * s1 + sc[SC_M + 0, 2] * s2
        sc[k, 1] = t1 + sc[SC_M + 1, 0] * s0 + sc[SC_M + 1, 1] * s1 + sc[SC_M + 1, 2] * s2
        sc[k, 2] = t2 + sc[SC_M + 2, 0] * s0 + sc[SC_M + 2, 1] * s1 + sc[SC_M + 2, 2] * s2
    for k in range(8):
        s0 = VSIGN[k, 0] * half[sj, 0] - t0
        s1 = VSIGN[k, 1] * half[sj, 1] - t1
        s2 = VSIGN[k, 2] * half[sj, 2] - t2
        sc[8 + k, 0] = sc[SC_M + 0, 0] * s0 + sc[SC_M + 1, 0] * s1 + sc[SC_M + 2, 0] * s2
        sc[8 + k, 1] = sc[SC_M + 0, 1] * s0 + sc[SC_M + 1, 1] * s1 + sc[SC_M + 2, 1] * s2
        sc[8 + k, 2] = sc[SC_M + 0, 2] * s0 + sc[SC_M + 1, 2] * s1 + sc[SC_M + 2, 2] * s2
    # Vertices of A against the core box of B, then of B against A (normal from B to A).
    m = _vertex_contacts(0, 0, j, sj, Radii(r_box=rB, r_vertex=rA, rs=rs, rs2=rs2), 1.0, sc, cf,
                         cb, pos, rot, half)
    m = _vertex_contacts(m, 8, i, si, Radii(r_box=rA, r_vertex=rB, rs=rs, rs2=rs2), -1.0, sc,
                         cf, cb, pos, rot, half)
    # Edge candidates. Each filter below is a necessary condition for an edge-edge contact
    # (closest points closer than rs), so it skips work without changing any contact: a point
    # within rs of a box (or of an edge) is within rs of it along each axis of the box's frame,
    # so the edge's bounding box there must overlap the other box (or edge) grown by rs; and an
    # edge's bounding sphere must be within rs of the other box. EDGE_MARGIN keeps the tests
    # conservative against rounding (the exact test decides every pair it lets through).
    # (Edges 0-3 run along x, 4-7 along y, 8-11 along z: half length a[e // 4].)
    rsm = rs + EDGE_MARGIN
    hB0 = half[sj, 0]
    hB1 = half[sj, 1]
    hB2 = half[sj, 2]
    candA = _edge_candidates(0, si, sj, sc, half, rs, rsm)
    if candA == 0:
        return m
    candB = _edge_candidates(8, sj, si, sc, half, rs, rsm)
    if candB == 0:
        return m
    for ea in range(12):
        if not (candA >> ea) & 1:
            continue
        a0 = EDGES[ea, 0]
        a1 = EDGES[ea, 1]
        axa = ea >> 2
        ma0 = 0.5 * (sc[a0, 0] + sc[a1, 0])
        ma1 = 0.5 * (sc[a0, 1] + sc[a1, 1])
        ma2 = 0.5 * (sc[a0, 2] + sc[a1, 2])
        # A's edge's bounding box in B's frame, grown by rs.
        lo0 = min(sc[a0, 0], sc[a1, 0]) - rsm
        lo1 = min(sc[a0, 1], sc[a1, 1]) - rsm
        lo2 = min(sc[a0, 2], sc[a1, 2]) - rsm
        hi0 = max(sc[a0, 0], sc[a1, 0]) + rsm
        hi1 = max(sc[a0, 1], sc[a1, 1]) + rsm
        hi2 = max(sc[a0, 2], sc[a1, 2]) + rsm
        for eb in range(12):
            if not (candB >> eb) & 1:
                continue
            axb = eb >> 2
            b0 = EDGES[eb, 0]
            b1 = EDGES[eb, 1]
            # B's edge is axis-aligned in its frame: fixed on the two other axes, which A's
            # grown edge box must contain (along its own axis candA already checked).
            if axb != 0:
                v = VSIGN[b0, 0] * hB0
                if v <= lo0 or v >= hi0:
                    continue
            if axb != 1:
                v = VSIGN[b0, 1] * hB1
                if v <= lo1 or v >= hi1:
                    continue
            if axb != 2:
                v = VSIGN[b0, 2] * hB2
                if v <= lo2 or v >= hi2:
                    continue
            # Parallel edges are left to the vertex tests; edges whose bounding spheres are
            # out of reach cannot touch (both checks are cheaper than the segment test).
            if abs(sc[SC_M + axb, axa]) > 1.0 - 1e-9:
                continue
            g0 = ma0 - 0.5 * (VSIGN[b0, 0] + VSIGN[b1, 0]) * hB0
            g1 = ma1 - 0.5 * (VSIGN[b0, 1] + VSIGN[b1, 1]) * hB1
            g2 = ma2 - 0.5 * (VSIGN[b0, 2] + VSIGN[b1, 2]) * hB2
            reach = half[si, axa] + half[sj, axb] + rs
            if g0 * g0 + g1 * g1 + g2 * g2 >= reach * reach:
                continue
            ok, s, tt, dist, n0, n1, n2 = segment_segment_interior(
                sc[a0, 0], sc[a0, 1], sc[a0, 2], sc[a1, 0], sc[a1, 1], sc[a1, 2],
                VSIGN[b0, 0] * half[sj, 0], VSIGN[b0, 1] * half[sj, 1], VSIGN[b0, 2] * half[sj, 2],
                VSIGN[b1, 0] * half[sj, 0], VSIGN[b1, 1] * half[sj, 1], VSIGN[b1, 2] * half[sj, 2])
            if not ok or dist >= rs:
                continue
            # Overlap less that of the edges' most overlapping end vertex: where the closest
            # points reach an edge end, that vertex's contact has the same overlap, so the
            # edge-edge overlap grows from zero there instead of doubling the contact. The
            # potential (1/2) kn h^2 of h = h_ee - h_v then also pulls back along the vertex's
            # normal (the secondary force of contact_law), which keeps the law conservative.
            hv = 0.0
            srow = -1
            for row in (16 + a0, 16 + a1, 24 + b0, 24 + b1):
                if sc[row, 0] > hv:
                    hv = sc[row, 0]
                    srow = row
            h = rs - dist - hv
            if h <= 0.0:
                continue
            q0 = VSIGN[b0, 0] * half[sj, 0] * (1.0 - tt) + VSIGN[b1, 0] * half[sj, 0] * tt
            q1 = VSIGN[b0, 1] * half[sj, 1] * (1.0 - tt) + VSIGN[b1, 1] * half[sj, 1] * tt
            q2 = VSIGN[b0, 2] * half[sj, 2] * (1.0 - tt) + VSIGN[b1, 2] * half[sj, 2] * tt
            # The normal must leave B outwards and enter A from outside; otherwise the edges
            # have crossed through each other and the vertex tests own the contact.
            if n0 * q0 + n1 * q1 + n2 * q2 <= 0.0:
                continue
            pa0 = sc[a0, 0] + s * (sc[a1, 0] - sc[a0, 0]) - t0
            pa1 = sc[a0, 1] + s * (sc[a1, 1] - sc[a0, 1]) - t1
            pa2 = sc[a0, 2] + s * (sc[a1, 2] - sc[a0, 2]) - t2
            if n0 * pa0 + n1 * pa1 + n2 * pa2 >= 0.0:
                continue
            off = 0.5 * (rB + dist - rA)
            c0 = q0 + n0 * off
            c1 = q1 + n1 * off
            c2 = q2 + n2 * off
            m = add_contact(
                m, 16 + 12 * ea + eb, cf, cb,
                pos[j, 0] + rot[j, 0, 0] * c0 + rot[j, 0, 1] * c1 + rot[j, 0, 2] * c2,
                pos[j, 1] + rot[j, 1, 0] * c0 + rot[j, 1, 1] * c1 + rot[j, 1, 2] * c2,
                pos[j, 2] + rot[j, 2, 0] * c0 + rot[j, 2, 1] * c1 + rot[j, 2, 2] * c2,
                rot[j, 0, 0] * n0 + rot[j, 0, 1] * n1 + rot[j, 0, 2] * n2,
                rot[j, 1, 0] * n0 + rot[j, 1, 1] * n1 + rot[j, 1, 2] * n2,
                rot[j, 2, 0] * n0 + rot[j, 2, 1] * n1 + rot[j, 2, 2] * n2,
                h,
            )
            if srow >= 0 and m <= K:
                for c in range(6):
                    cb[m - 1, CB_NORMAL2 + c] = sc[srow, 1 + c]
                cb[m - 1, CB_SECONDARY] = 1.0
    return m


@njit(**JIT)
def _keep_vertex(sc, row, q, cb):
    """Remember a vertex contact's normal and point (candidate q) for the edge-edge hand-over."""
    if q >= K:
        sc[row, 0] = 0.0
        return
    for c in range(3):
        sc[row, 1 + c] = cb[q, CB_NORMAL + c]
        sc[row, 4 + c] = cb[q, CB_POINT + c]
