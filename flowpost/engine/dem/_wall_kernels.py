"""Sub-element contact detection between a swept box and a static wall element (Numba).

Wall elements have no thickness and no sweep radius (see ``flowpost.engine.dem.walls``);
normals point from the wall to the brick. Feature ids: 0-7 brick vertex against the element,
8-19 brick edge against a mesh edge, 20 mesh edge against a face of the core box, 21 mesh
vertex against the core box.
"""

from __future__ import annotations

import math

from numba import njit

from ._config import JIT, SEGMENT_BOX_ITERATIONS
from ._geometry_kernels import (
    EDGES,
    VSIGN,
    WALL_PLANE,
    WALL_RECTANGLE,
    WALL_SEGMENT,
    WALL_TRIANGLE,
    add_contact,
    clamp,
    point_box,
    point_triangle,
    segment_segment_interior,
)


@njit(**JIT)
def box_wall(x, R, a, r, wtype, wd, vl, cf, cb):
    """Sub-contacts between a swept box and one static wall element (zero thickness).

    ``vl`` is an (8, 3) scratch array for the box vertices in the lab frame. Normals point from
    the wall to the box.
    """
    m = 0
    for k in range(8):
        s0 = VSIGN[k, 0] * a[0]
        s1 = VSIGN[k, 1] * a[1]
        s2 = VSIGN[k, 2] * a[2]
        vl[k, 0] = x[0] + R[0, 0] * s0 + R[0, 1] * s1 + R[0, 2] * s2
        vl[k, 1] = x[1] + R[1, 0] * s0 + R[1, 1] * s1 + R[1, 2] * s2
        vl[k, 2] = x[2] + R[2, 0] * s0 + R[2, 1] * s1 + R[2, 2] * s2
    if wtype == WALL_PLANE or wtype == WALL_RECTANGLE:
        n0, n1, n2 = wd[3], wd[4], wd[5]
        for k in range(8):
            e0 = vl[k, 0] - wd[0]
            e1 = vl[k, 1] - wd[1]
            e2 = vl[k, 2] - wd[2]
            dist = e0 * n0 + e1 * n1 + e2 * n2
            if dist >= r:
                continue
            if wtype == WALL_RECTANGLE:
                # A rectangle has no thickness: like a triangle it holds a vertex within r of
                # its front face, never one behind it (a brick that came round its rim).
                if dist <= -r:
                    continue
                if abs(e0 * wd[6] + e1 * wd[7] + e2 * wd[8]) > wd[12]:
                    continue
                if abs(e0 * wd[9] + e1 * wd[10] + e2 * wd[11]) > wd[13]:
                    continue
            h = r - dist
            off = dist + 0.5 * h
            m = add_contact(m, k, cf, cb, vl[k, 0] - n0 * off, vl[k, 1] - n1 * off,
                             vl[k, 2] - n2 * off, n0, n1, n2, h)
        return m
    if wtype == WALL_TRIANGLE:
        n0, n1, n2 = wd[9], wd[10], wd[11]
        for k in range(8):
            region, q0, q1, q2 = point_triangle(vl[k, 0], vl[k, 1], vl[k, 2], wd)
            if region != 0:
                continue
            dist = (vl[k, 0] - q0) * n0 + (vl[k, 1] - q1) * n1 + (vl[k, 2] - q2) * n2
            if dist >= r or dist <= -r:
                continue
            h = r - dist
            m = add_contact(m, k, cf, cb, q0 - 0.5 * h * n0, q1 - 0.5 * h * n1,
                             q2 - 0.5 * h * n2, n0, n1, n2, h)
        return m
    if wtype == WALL_SEGMENT:
        g0, g1, g2 = wd[0], wd[1], wd[2]
        d0, d1, d2 = wd[3] - g0, wd[4] - g1, wd[5] - g2
        dd = d0 * d0 + d1 * d1 + d2 * d2
        for k in range(8):
            s = ((vl[k, 0] - g0) * d0 + (vl[k, 1] - g1) * d1 + (vl[k, 2] - g2) * d2) / dd
            if s <= 0.0 or s >= 1.0:
                continue
            q0, q1, q2 = g0 + s * d0, g1 + s * d1, g2 + s * d2
            w0, w1, w2 = vl[k, 0] - q0, vl[k, 1] - q1, vl[k, 2] - q2
            dist = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
            if dist >= r or dist <= 0.0:
                continue
            h = r - dist
            m = add_contact(m, k, cf, cb, q0 - 0.5 * h * w0 / dist,
                             q1 - 0.5 * h * w1 / dist, q2 - 0.5 * h * w2 / dist,
                             w0 / dist, w1 / dist, w2 / dist, h)
        for e in range(12):
            i0 = EDGES[e, 0]
            i1 = EDGES[e, 1]
            ok, s, tt, dist, n0, n1, n2 = segment_segment_interior(
                vl[i0, 0], vl[i0, 1], vl[i0, 2], vl[i1, 0], vl[i1, 1], vl[i1, 2],
                g0, g1, g2, wd[3], wd[4], wd[5])
            if not ok or dist >= r:
                continue
            h = r - dist
            q0, q1, q2 = g0 + tt * d0, g1 + tt * d1, g2 + tt * d2
            # The box's edge must lie on the outer side of the mesh edge.
            if (n0 * (x[0] - q0) + n1 * (x[1] - q1) + n2 * (x[2] - q2)) <= 0.0:
                continue
            m = add_contact(m, 8 + e, cf, cb, q0 - 0.5 * h * n0, q1 - 0.5 * h * n1,
                             q2 - 0.5 * h * n2, n0, n1, n2, h)
        # Mesh edge against a face of the core box, by alternating projection in the body frame.
        b0 = g0 - x[0]
        b1 = g1 - x[1]
        b2 = g2 - x[2]
        pa0 = R[0, 0] * b0 + R[1, 0] * b1 + R[2, 0] * b2
        pa1 = R[0, 1] * b0 + R[1, 1] * b1 + R[2, 1] * b2
        pa2 = R[0, 2] * b0 + R[1, 2] * b1 + R[2, 2] * b2
        e0 = R[0, 0] * d0 + R[1, 0] * d1 + R[2, 0] * d2
        e1 = R[0, 1] * d0 + R[1, 1] * d1 + R[2, 1] * d2
        e2 = R[0, 2] * d0 + R[1, 2] * d1 + R[2, 2] * d2
        s = 0.5
        p0 = p1 = p2 = q0 = q1 = q2 = 0.0
        for _ in range(SEGMENT_BOX_ITERATIONS):
            p0, p1, p2 = pa0 + s * e0, pa1 + s * e1, pa2 + s * e2
            q0 = clamp(p0, -a[0], a[0])
            q1 = clamp(p1, -a[1], a[1])
            q2 = clamp(p2, -a[2], a[2])
            s = clamp(((q0 - pa0) * e0 + (q1 - pa1) * e1 + (q2 - pa2) * e2) / dd, 0.0, 1.0)
        p0, p1, p2 = pa0 + s * e0, pa1 + s * e1, pa2 + s * e2
        q0 = clamp(p0, -a[0], a[0])
        q1 = clamp(p1, -a[1], a[1])
        q2 = clamp(p2, -a[2], a[2])
        on_faces = (abs(q0) >= a[0]) + (abs(q1) >= a[1]) + (abs(q2) >= a[2])
        w0, w1, w2 = q0 - p0, q1 - p1, q2 - p2
        dist = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        if 0.0 < s < 1.0 and on_faces == 1 and 0.0 < dist < r:
            h = r - dist
            nb0, nb1, nb2 = w0 / dist, w1 / dist, w2 / dist
            n0 = R[0, 0] * nb0 + R[0, 1] * nb1 + R[0, 2] * nb2
            n1 = R[1, 0] * nb0 + R[1, 1] * nb1 + R[1, 2] * nb2
            n2 = R[2, 0] * nb0 + R[2, 1] * nb1 + R[2, 2] * nb2
            c0, c1, c2 = g0 + s * d0, g1 + s * d1, g2 + s * d2
            m = add_contact(m, 20, cf, cb, c0 - 0.5 * h * n0, c1 - 0.5 * h * n1,
                             c2 - 0.5 * h * n2, n0, n1, n2, h)
        return m
    # WALL_POINT: a mesh vertex against the core box.
    b0 = wd[0] - x[0]
    b1 = wd[1] - x[1]
    b2 = wd[2] - x[2]
    p0 = R[0, 0] * b0 + R[1, 0] * b1 + R[2, 0] * b2
    p1 = R[0, 1] * b0 + R[1, 1] * b1 + R[2, 1] * b2
    p2 = R[0, 2] * b0 + R[1, 2] * b1 + R[2, 2] * b2
    dist, nb0, nb1, nb2, q0, q1, q2 = point_box(p0, p1, p2, a[0], a[1], a[2])
    if dist < r:
        h = r - dist
        n0 = -(R[0, 0] * nb0 + R[0, 1] * nb1 + R[0, 2] * nb2)
        n1 = -(R[1, 0] * nb0 + R[1, 1] * nb1 + R[1, 2] * nb2)
        n2 = -(R[2, 0] * nb0 + R[2, 1] * nb1 + R[2, 2] * nb2)
        m = add_contact(m, 21, cf, cb, wd[0] - 0.5 * h * n0, wd[1] - 0.5 * h * n1,
                         wd[2] - 0.5 * h * n2, n0, n1, n2, h)
    return m
