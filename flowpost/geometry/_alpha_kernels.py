"""Numba kernels of the alpha-shape envelope (see :mod:`flowpost.geometry.alpha`).

Inputs are a Delaunay triangulation as plain arrays: ``points`` (N, 3) float64, ``simplices``
(K, 4) int64 and ``neighbors`` (K, 4) int64, where ``neighbors[s, i]`` is the tetrahedron across
the face of ``s`` opposite its vertex i (-1 on the convex hull), as scipy.spatial.Delaunay gives.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange
from numba import types as nt

from flowpost._config import FLAT_TOL, JIT, JIT_PARALLEL

# vertices of the face opposite vertex i, in an order whose normal points away from vertex i
# when the tetrahedron (0, 1, 2, 3) is positively oriented
FACES = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]], dtype=np.int64)


@njit(**JIT)
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(**JIT)
def _triangle_circumradius(p, a, b, c):
    """R = |ab| |bc| |ca| / (4 area) of the triangle of rows a, b, c of p; inf if degenerate."""
    ux = p[b, 0] - p[a, 0]
    uy = p[b, 1] - p[a, 1]
    uz = p[b, 2] - p[a, 2]
    vx = p[c, 0] - p[a, 0]
    vy = p[c, 1] - p[a, 1]
    vz = p[c, 2] - p[a, 2]
    wx = p[c, 0] - p[b, 0]
    wy = p[c, 1] - p[b, 1]
    wz = p[c, 2] - p[b, 2]
    nx, ny, nz = _cross(ux, uy, uz, vx, vy, vz)
    area2 = np.sqrt(nx * nx + ny * ny + nz * nz)  # twice the area
    lu = np.sqrt(ux * ux + uy * uy + uz * uz)
    lv = np.sqrt(vx * vx + vy * vy + vz * vz)
    lw = np.sqrt(wx * wx + wy * wy + wz * wz)
    if area2 <= 1e-14 * max(lu * lv, 1e-300):
        return np.inf
    return lu * lv * lw / (2.0 * area2)


@njit(**JIT)
def tetra_radius(p, a, b, c, d):
    """(signed 6 x volume, circumradius, flat) of the tetrahedron of rows a, b, c, d of p.

    It is flat when |6 V| <= FLAT_TOL * (longest edge)^3: its circumsphere is then undefined in
    floating point, and the radius reported is the largest circumradius of its four faces (for
    four concyclic points, the radius of their common circle: the smallest sphere through them).
    Indices, not row views, are passed: a view costs a reference count per call.
    """
    ux = p[b, 0] - p[a, 0]
    uy = p[b, 1] - p[a, 1]
    uz = p[b, 2] - p[a, 2]
    vx = p[c, 0] - p[a, 0]
    vy = p[c, 1] - p[a, 1]
    vz = p[c, 2] - p[a, 2]
    wx = p[d, 0] - p[a, 0]
    wy = p[d, 1] - p[a, 1]
    wz = p[d, 2] - p[a, 2]
    cx, cy, cz = _cross(vx, vy, vz, wx, wy, wz)  # v x w
    det = ux * cx + uy * cy + uz * cz
    lu = ux * ux + uy * uy + uz * uz
    lv = vx * vx + vy * vy + vz * vz
    lw = wx * wx + wy * wy + wz * wz
    e2 = max(lu, lv, lw)
    ex, ey, ez = vx - ux, vy - uy, vz - uz  # c - b
    e2 = max(e2, ex * ex + ey * ey + ez * ez)
    ex, ey, ez = wx - ux, wy - uy, wz - uz  # d - b
    e2 = max(e2, ex * ex + ey * ey + ez * ez)
    ex, ey, ez = wx - vx, wy - vy, wz - vz  # d - c
    e2 = max(e2, ex * ex + ey * ey + ez * ez)
    lmax = np.sqrt(e2)
    if abs(det) <= FLAT_TOL * lmax * lmax * lmax:
        r = max(_triangle_circumradius(p, b, c, d), _triangle_circumradius(p, a, c, d))
        r = max(r, _triangle_circumradius(p, a, b, d))
        return det, max(r, _triangle_circumradius(p, a, b, c)), True
    # circumcentre - a = (|u|^2 (v x w) + |v|^2 (w x u) + |w|^2 (u x v)) / (2 u . (v x w))
    px, py, pz = _cross(wx, wy, wz, ux, uy, uz)
    qx, qy, qz = _cross(ux, uy, uz, vx, vy, vz)
    ox = (lu * cx + lv * px + lw * qx) / (2.0 * det)
    oy = (lu * cy + lv * py + lw * qy) / (2.0 * det)
    oz = (lu * cz + lv * pz + lw * qz) / (2.0 * det)
    return det, np.sqrt(ox * ox + oy * oy + oz * oz), False


@njit(**JIT)
def tetra_geometry(points, simplices):
    """:func:`tetra_radius` of every tetrahedron: (six_v (K,), radius (K,), flat (K,) bool).

    Serial: ~0.1 us per tetrahedron, less than a thread pool's start-up on a busy machine.
    """
    k = simplices.shape[0]
    six_v = np.empty(k)
    radius = np.empty(k)
    flat = np.zeros(k, dtype=np.bool_)
    for s in range(k):
        six_v[s], radius[s], flat[s] = tetra_radius(
            points, simplices[s, 0], simplices[s, 1], simplices[s, 2], simplices[s, 3]
        )
    return six_v, radius, flat


@njit(**JIT)
def _spread_bits(x):
    """Bits of a 10-bit integer spread to every third bit (for a 3-D Morton code)."""
    x = x & 0x3FF
    x = (x | (x << 16)) & 0x30000FF
    x = (x | (x << 8)) & 0x300F00F
    x = (x | (x << 4)) & 0x30C30C3
    x = (x | (x << 2)) & 0x9249249
    return x


@njit(**JIT)
def morton_codes(pts):
    """(M,) 30-bit 3-D Morton (Z-order) codes of the rows of ``pts`` (M, 3), on a 1024-cell grid
    over their bounding box (bit ``3 b + k`` is bit ``b`` of the cell index along axis ``k``)."""
    m = pts.shape[0]
    lo = np.empty(3)
    span = np.empty(3)
    for k in range(3):
        lo[k] = pts[:, k].min()
        span[k] = max(pts[:, k].max() - lo[k], 1e-300)
    code = np.empty(m, dtype=np.int64)
    for i in range(m):
        c = 0
        for k in range(3):
            q = int((pts[i, k] - lo[k]) / span[k] * 1023.0)
            c |= _spread_bits(q) << k
        code[i] = c
    return code


@njit(**JIT)
def _find(parent, x):
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


@njit(**JIT)
def count_components(neighbors, filled, solid):
    """Connected regions of filled tetrahedra through shared faces, counting only regions that
    hold at least one ``solid`` (non-flat) tetrahedron. Returns (n_regions, label (K,) int64,
    -1 for tetrahedra not filled)."""
    k = neighbors.shape[0]
    parent = np.arange(k)
    for s in range(k):
        if not filled[s]:
            continue
        for i in range(4):
            t = neighbors[s, i]
            if t > s and filled[t]:
                rs = _find(parent, s)
                rt = _find(parent, t)
                if rs != rt:
                    parent[max(rs, rt)] = min(rs, rt)
    label = np.full(k, -1, dtype=np.int64)
    root_label = np.full(k, -1, dtype=np.int64)
    has_solid = np.zeros(k, dtype=np.bool_)
    for s in range(k):
        if filled[s]:
            r = _find(parent, s)
            if solid[s]:
                has_solid[r] = True
    n = 0
    for s in range(k):
        if filled[s]:
            r = _find(parent, s)
            if has_solid[r]:
                if root_label[r] < 0:
                    root_label[r] = n
                    n += 1
                label[s] = root_label[r]
    return n, label


@njit(**JIT_PARALLEL)
def boundary_faces(points, simplices, neighbors, filled, flat, six_v):
    """Faces of filled tetrahedra whose neighbour is not filled, oriented outward.

    Returns (faces (M, 3) int64, area (M,) float64). A face of a non-flat tetrahedron is turned so
    that its normal points away from the opposite vertex. A flat tetrahedron has no inside of its
    own, so its boundary faces are turned away from the apexes of its filled, non-flat neighbours.
    """
    k = simplices.shape[0]
    count = np.zeros(k, dtype=np.int64)
    for s in prange(k):
        if filled[s]:
            c = 0
            for i in range(4):
                t = neighbors[s, i]
                if t < 0 or not filled[t]:
                    c += 1
            count[s] = c
    offset = np.zeros(k + 1, dtype=np.int64)
    for s in range(k):
        offset[s + 1] = offset[s] + count[s]
    faces = np.empty((offset[k], 3), dtype=np.int64)
    area = np.empty(offset[k])
    for s in prange(k):
        if count[s] == 0:
            continue
        m = offset[s]
        for i in range(4):
            t = neighbors[s, i]
            if t >= 0 and filled[t]:
                continue
            f0 = simplices[s, FACES[i, 0]]
            f1 = simplices[s, FACES[i, 1]]
            f2 = simplices[s, FACES[i, 2]]
            ux = points[f1, 0] - points[f0, 0]
            uy = points[f1, 1] - points[f0, 1]
            uz = points[f1, 2] - points[f0, 2]
            vx = points[f2, 0] - points[f0, 0]
            vy = points[f2, 1] - points[f0, 1]
            vz = points[f2, 2] - points[f0, 2]
            nx, ny, nz = _cross(ux, uy, uz, vx, vy, vz)
            if not flat[s]:
                flip = six_v[s] < 0.0
            else:
                side = 0.0
                for j in range(4):
                    nb = neighbors[s, j]
                    if j == i or nb < 0 or not filled[nb] or flat[nb]:
                        continue
                    # the neighbour's vertex not on the shared face is on the inside
                    for v in range(4):
                        apex = simplices[nb, v]
                        shared = False
                        for w in range(4):
                            if simplices[s, w] == apex:
                                shared = True
                        if not shared:
                            ax = points[apex, 0] - points[f0, 0]
                            ay = points[apex, 1] - points[f0, 1]
                            az = points[apex, 2] - points[f0, 2]
                            side += nx * ax + ny * ay + nz * az
                flip = side > 0.0
            if flip:
                faces[m, 0] = f0
                faces[m, 1] = f2
                faces[m, 2] = f1
            else:
                faces[m, 0] = f0
                faces[m, 1] = f1
                faces[m, 2] = f2
            area[m] = 0.5 * np.sqrt(nx * nx + ny * ny + nz * nz)
            m += 1
    return faces, area


# One signature (issue 30): callers pass literal rows (-1 for the query point) and int64 ones,
# which would otherwise compile a specialisation per combination.
@njit(nt.float64(nt.float64[:, ::1], nt.float64[::1], nt.int64, nt.int64, nt.int64, nt.int64),
      **JIT)
def _orient4(p, q, a, b, c, d):
    """Signed 6 x volume of (a, b, c, d) where an index of -1 stands for the query point q."""
    ax = q[0] if a < 0 else p[a, 0]
    ay = q[1] if a < 0 else p[a, 1]
    az = q[2] if a < 0 else p[a, 2]
    bx = (q[0] if b < 0 else p[b, 0]) - ax
    by = (q[1] if b < 0 else p[b, 1]) - ay
    bz = (q[2] if b < 0 else p[b, 2]) - az
    cx = (q[0] if c < 0 else p[c, 0]) - ax
    cy = (q[1] if c < 0 else p[c, 1]) - ay
    cz = (q[2] if c < 0 else p[c, 2]) - az
    dx = (q[0] if d < 0 else p[d, 0]) - ax
    dy = (q[1] if d < 0 else p[d, 1]) - ay
    dz = (q[2] if d < 0 else p[d, 2]) - az
    return bx * (cy * dz - cz * dy) - by * (cx * dz - cz * dx) + bz * (cx * dy - cy * dx)


@njit(**JIT)
def _barycentric(p, simplices, t, q, sign, lam):
    """Barycentric coordinates of q in tetrahedron t (sign: +1 or -1, its orientation)."""
    a, b, c, d = simplices[t, 0], simplices[t, 1], simplices[t, 2], simplices[t, 3]
    whole = _orient4(p, q, a, b, c, d)
    lam[0] = _orient4(p, q, -1, b, c, d) / whole
    lam[1] = _orient4(p, q, a, -1, c, d) / whole
    lam[2] = _orient4(p, q, a, b, -1, d) / whole
    lam[3] = _orient4(p, q, a, b, c, -1) / whole


@njit(**JIT)
def _walk(p, simplices, neighbors, sign, six_v, q, start, max_steps):
    """Stochastic visibility walk to the tetrahedron holding q.

    Returns its index, -1 when q is outside the convex hull, -2 if the step limit is reached. The
    face tried first is drawn at random at each step, which breaks the cycles a deterministic
    order can fall into around nearly flat tetrahedra (Devillers, Pion & Teillaud 2002).
    """
    t = start
    rnd = np.uint32(2463534242)
    for _step in range(max_steps):
        a, b, c, d = simplices[t, 0], simplices[t, 1], simplices[t, 2], simplices[t, 3]
        moved = False
        # xorshift32
        rnd ^= rnd << np.uint32(13)
        rnd ^= rnd >> np.uint32(17)
        rnd ^= rnd << np.uint32(5)
        first = np.int64(rnd & np.uint32(3))
        for r in range(4):
            i = (r + first) & 3
            if i == 0:
                o = _orient4(p, q, -1, b, c, d)
            elif i == 1:
                o = _orient4(p, q, a, -1, c, d)
            elif i == 2:
                o = _orient4(p, q, a, b, -1, d)
            else:
                o = _orient4(p, q, a, b, c, -1)
            # q within rounding of a face (on a vertex, an edge, a face) counts as inside it:
            # without the margin the walk can circle a vertex it stands on
            if o * sign[t] < -1e-12 * abs(six_v[t]):
                t = neighbors[t, i]
                moved = True
                break
        if not moved:
            return t
        if t < 0:
            return -1
    return -2


@njit(**JIT_PARALLEL)
def locate(points, simplices, neighbors, six_v, flat, queries, n_chunks):
    """Tetrahedron holding each query point and its barycentric coordinates there.

    Queries are split into ``n_chunks`` runs walked in parallel; in a run, each walk starts from
    the previous answer, so queries in grid order take a few steps each. A point found in a flat
    tetrahedron is moved to a non-flat neighbour holding it (up to 1e-9 in barycentric terms).
    Returns (simplex (Q,) int64, -1 outside the convex hull; bary (Q, 4)).
    """
    nq = queries.shape[0]
    k = simplices.shape[0]
    sign = np.where(six_v < 0.0, -1.0, 1.0)
    out = np.full(nq, -1, dtype=np.int64)
    bary = np.full((nq, 4), np.nan)
    chunk = (nq + n_chunks - 1) // n_chunks
    start0 = 0
    for s in range(k):
        if not flat[s]:
            start0 = s
            break
    for c in prange(n_chunks):
        lam = np.empty(4)
        start = start0
        for j in range(c * chunk, min(nq, (c + 1) * chunk)):
            q = queries[j]
            t = _walk(points, simplices, neighbors, sign, six_v, q, start, 4 * k + 16)
            if t == -2:  # lost (possible only around flat tetrahedra): try every tetrahedron
                t = -1
                for s in range(k):
                    if flat[s]:
                        continue
                    _barycentric(points, simplices, s, q, sign[s], lam)
                    if lam.min() >= -1e-12:
                        t = s
                        break
            if t >= 0 and flat[t]:
                found = -1
                for i in range(4):
                    nb = neighbors[t, i]
                    if nb >= 0 and not flat[nb]:
                        _barycentric(points, simplices, nb, q, sign[nb], lam)
                        if lam.min() >= -1e-9:
                            found = nb
                            break
                t = found
            if t >= 0:
                _barycentric(points, simplices, t, q, sign[t], lam)
                out[j] = t
                bary[j] = lam
                start = t
    return out, bary
