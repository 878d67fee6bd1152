"""Slow, obviously-correct twins of the engine's contact kernels (plain NumPy/SciPy).

Vertex against box: the closest point of the box is found with ``scipy.optimize.lsq_linear``
(minimise |y - p| subject to -a <= y <= a) instead of clamping. Edge against edge: all 12 x 12
pairs are enumerated (no candidate filter) and the closest points of the two lines solved with
``numpy.linalg.lstsq``. The definitions (contact point in the middle of the overlap, normal from
B to A, interior-only edge-edge with the normal leaving B and entering A) are those of the
engine's docs, and the edge-edge overlap is reduced by the largest overlap of the four end
vertices against the other core box.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import lsq_linear

from flowpost.core import quaternion as quat
from flowpost.engine.dem.shapes import BOX_EDGES, box_vertices


def closest_on_box(p, a):
    """(signed distance, normal from box to p, closest point) for a box of half extents a."""
    p = np.asarray(p, dtype=float)
    if np.all(np.abs(p) <= a):
        gaps = a - np.abs(p)
        k = int(np.argmin(gaps))
        n = np.zeros(3)
        n[k] = 1.0 if p[k] >= 0 else -1.0
        q = p.copy()
        q[k] = n[k] * a[k]
        return -gaps[k], n, q
    q = lsq_linear(np.eye(3), p, bounds=(-a, a), method="bvls").x
    d = p - q
    dist = np.linalg.norm(d)
    return dist, d / dist, q


def pair_contacts(shape_a, xa, qa, shape_b, xb, qb):
    """Sub-contacts {feature: (point, normal, overlap)} between two bricks, lab frame."""
    Ra = quat.to_matrix(quat.normalise(np.asarray(qa, float)))
    Rb = quat.to_matrix(quat.normalise(np.asarray(qb, float)))
    xa, xb = np.asarray(xa, float), np.asarray(xb, float)
    aA, aB = shape_a.half_extents, shape_b.half_extents
    rA, rB = shape_a.sweep_radius, shape_b.sweep_radius
    rs = rA + rB
    out = {}
    hv = {}
    va_lab = xa + box_vertices(aA) @ Ra.T
    vb_lab = xb + box_vertices(aB) @ Rb.T
    for k in range(8):
        p = Rb.T @ (va_lab[k] - xb)
        dist, n, q = closest_on_box(p, aB)
        hv[("A", k)] = rs - dist
        if dist < rs:
            c = q + n * 0.5 * (rB + dist - rA)
            out[k] = (xb + Rb @ c, Rb @ n, rs - dist)
    for k in range(8):
        p = Ra.T @ (vb_lab[k] - xa)
        dist, n, q = closest_on_box(p, aA)
        hv[("B", k)] = rs - dist
        if dist < rs:
            c = q + n * 0.5 * (rA + dist - rB)
            out[8 + k] = (xa + Ra @ c, -(Ra @ n), rs - dist)
    for ea, (a0, a1) in enumerate(BOX_EDGES):
        p0, p1 = va_lab[a0], va_lab[a1]
        for eb, (b0, b1) in enumerate(BOX_EDGES):
            q0, q1 = vb_lab[b0], vb_lab[b1]
            d1, d2 = p1 - p0, q1 - q0
            sin = np.linalg.norm(np.cross(d1, d2)) / (np.linalg.norm(d1) * np.linalg.norm(d2))
            if sin < 1e-6:
                continue
            (s, t), *_ = np.linalg.lstsq(np.stack([d1, -d2], axis=1), q0 - p0, rcond=None)
            if not (1e-9 < s < 1 - 1e-9 and 1e-9 < t < 1 - 1e-9):
                continue
            pa, pb = p0 + s * d1, q0 + t * d2
            dist = np.linalg.norm(pa - pb)
            if not 0 < dist < rs:
                continue
            n = (pa - pb) / dist
            if np.dot(n, pb - xb) <= 0 or np.dot(n, pa - xa) >= 0:
                continue
            # Edge-edge overlap less the largest end-vertex overlap (continuous hand-over).
            h = rs - dist - max(0.0, hv[("A", a0)], hv[("A", a1)], hv[("B", b0)], hv[("B", b1)])
            if h > 0:
                out[16 + 12 * ea + eb] = (pb + n * 0.5 * (rB + dist - rA), n, h)
    return out


def plane_contacts(shape, x, q, point, normal):
    """Vertex contacts of a brick with the half-space below a plane."""
    R = quat.to_matrix(quat.normalise(np.asarray(q, float)))
    v = np.asarray(x, float) + box_vertices(shape.half_extents) @ R.T
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    out = {}
    for k in range(8):
        dist = np.dot(v[k] - point, n)
        if dist < shape.sweep_radius:
            h = shape.sweep_radius - dist
            out[k] = (v[k] - n * (dist + h / 2), n, h)
    return out


def _point_segment_distance(p, a, b):
    d = b - a
    s = np.clip(np.dot(p - a, d) / np.dot(d, d), 0.0, 1.0)
    return float(np.linalg.norm(p - a - s * d))


def _point_triangle_distance(p, a, b, c):
    """Distance to a triangle: to its plane where the projection falls inside, else to the
    nearest of its edges (which then holds the closest point)."""
    n = np.cross(b - a, c - a)
    n = n / np.linalg.norm(n)
    q = p - np.dot(p - a, n) * n
    lam = np.linalg.solve(np.stack([b - a, c - a, n], axis=1), q - a)[:2]
    if lam[0] >= 0 and lam[1] >= 0 and lam.sum() <= 1:
        return abs(float(np.dot(p - a, n)))
    return min(_point_segment_distance(p, a, b), _point_segment_distance(p, b, c),
               _point_segment_distance(p, c, a))


def wall_pairs(pos, brad, skin, wtype, wdata, wactive):
    """Body-element pairs whose centre is within ``brad + skin`` of a (finite) element or in
    front of a plane by less: every body against every active element, distances in NumPy."""
    from flowpost.engine.dem._contact_kernels import (
        WALL_PLANE,
        WALL_POINT,
        WALL_RECTANGLE,
        WALL_SEGMENT,
        WALL_TRIANGLE,
    )

    out = []
    for b, p in enumerate(np.asarray(pos, float)):
        for w in range(len(wtype)):
            if not wactive[w]:
                continue
            d = wdata[w]
            if wtype[w] == WALL_PLANE:
                dist = float(np.dot(p - d[:3], d[3:6]))
            elif wtype[w] == WALL_TRIANGLE:
                dist = _point_triangle_distance(p, d[0:3], d[3:6], d[6:9])
            elif wtype[w] == WALL_SEGMENT:
                dist = _point_segment_distance(p, d[0:3], d[3:6])
            elif wtype[w] == WALL_RECTANGLE:
                # centre, normal, u, v, half sizes: the nearest point clamps p's coordinates
                e = p - d[:3]
                q = (d[:3] + np.clip(np.dot(e, d[6:9]), -d[12], d[12]) * d[6:9]
                     + np.clip(np.dot(e, d[9:12]), -d[13], d[13]) * d[9:12])
                dist = float(np.linalg.norm(p - q))
            elif wtype[w] == WALL_POINT:
                dist = float(np.linalg.norm(p - d[:3]))
            else:
                raise ValueError(f"wall type {wtype[w]} is not handled by this twin")
            if dist < brad[b] + skin:
                out.append((b, w))
    return out
