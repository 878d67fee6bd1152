"""Slow, obviously correct twins of flowpost's fast algorithms (docs/conventions.md, rule 7).

Each function here is the plain NumPy/SciPy transcription of a definition, written for clarity and
not speed, and named as the public function it stands beside; the tests compare the fast code to
it. Keep the file organised by section. (The engine's twins are in tests/engine/naive.py.)
"""

from __future__ import annotations

import numpy as np

from flowpost.core.quaternion import to_matrix

# ---------------------------------------------------------------------------------------------
# Appendix A1: eviction, x-density, LOWESS, front
# ---------------------------------------------------------------------------------------------


def evict_isolated(centres, radius):
    """Kept = some other centre within ``radius``: all pairwise distances."""
    centres = np.asarray(centres, dtype=float)
    d = np.linalg.norm(centres[:, None, :] - centres[None, :, :], axis=-1)
    np.fill_diagonal(d, np.inf)
    return (d <= radius).any(axis=1)


def x_density(x_by_frame, edges, kept=None):
    """(F, B) counts, one numpy.histogram per frame."""
    rows = []
    for f, x in enumerate(x_by_frame):
        x = np.asarray(x, dtype=float)
        if kept is not None:
            x = x[np.asarray(kept[f], dtype=bool)]
        rows.append(np.histogram(x, bins=edges)[0])
    return np.array(rows, dtype=float)


def lowess_2d(u, v, y, q, robust=None, h=None):
    """Local linear fit at every point of the grid (v[j], u[i]) by direct weighted least squares.

    The q nearest points (all distances sorted) set the bandwidth, or (q None) the bandwidth is
    the fixed ``h``; tricube weights; the fitted plane's value at the target is returned.
    """
    uu, vv = np.meshgrid(u, v)
    pu, pv, py = uu.ravel(), vv.ravel(), y.ravel()
    rw = np.ones_like(py) if robust is None else robust.ravel()
    out = np.empty_like(py)
    for k in range(len(py)):
        d = np.hypot(pu - pu[k], pv - pv[k])
        hk = np.sort(d)[q - 1] if q is not None else h
        w = np.where(d < hk, (1 - (d / hk) ** 3) ** 3, 0.0) * rw
        a = np.column_stack([np.ones_like(pu), pu - pu[k], pv - pv[k]])
        sw = np.sqrt(w)
        beta = np.linalg.lstsq(a * sw[:, None], py * sw, rcond=None)[0]
        out[k] = beta[0]
    return out.reshape(y.shape)


def threshold_crossings(values, x, threshold):
    """First/last crossing of ``threshold`` per row, by an explicit scan."""
    x_min, x_max = [], []
    for row in np.asarray(values, dtype=float):
        idx = np.flatnonzero(row >= threshold)
        if len(idx) == 0:
            x_min.append(np.nan)
            x_max.append(np.nan)
            continue
        i, k = idx[0], idx[-1]
        if i == 0:
            x_min.append(x[0])
        else:
            f = (threshold - row[i - 1]) / (row[i] - row[i - 1])
            x_min.append(x[i - 1] + f * (x[i] - x[i - 1]))
        if k == len(row) - 1:
            x_max.append(x[-1])
        else:
            f = (threshold - row[k + 1]) / (row[k] - row[k + 1])
            x_max.append(x[k + 1] + f * (x[k] - x[k + 1]))
    return np.array(x_min), np.array(x_max)


# ---------------------------------------------------------------------------------------------
# Appendix A2: alpha shapes
# ---------------------------------------------------------------------------------------------


def circumradius(a, b, c, d):
    """Circumradius from the linear system |x - p|^2 = |x - a|^2 for p in b, c, d."""
    m = 2.0 * np.array([b - a, c - a, d - a])
    rhs = np.array([b @ b - a @ a, c @ c - a @ a, d @ d - a @ a])
    centre = np.linalg.solve(m, rhs)
    return float(np.linalg.norm(centre - a))


def alpha_tetrahedra(points, alpha):
    """Kept tetrahedra by a loop over scipy's Delaunay simplices (non-degenerate input only)."""
    from scipy.spatial import Delaunay

    points = np.asarray(points, dtype=float)
    tri = Delaunay(points)
    kept = []
    for s in tri.simplices:
        a, b, c, d = points[s]
        if abs(np.linalg.det(np.array([b - a, c - a, d - a]))) < 1e-14:
            continue
        if circumradius(a, b, c, d) < alpha:
            kept.append(s)
    return np.array(kept, dtype=np.int64).reshape(-1, 4)


def orient_sign(points, a, b, c, d):
    """Sign of det(b - a, c - a, d - a) in rational arithmetic (exact for the input doubles)."""
    from fractions import Fraction

    p = [[Fraction(float(x)) for x in points[i]] for i in (a, b, c, d)]
    u, v, w = ([p[k][j] - p[0][j] for j in range(3)] for k in (1, 2, 3))
    det = (u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0])
           + u[2] * (v[0] * w[1] - v[1] * w[0]))
    return (det > 0) - (det < 0)


def insphere_sign(points, a, b, c, d, e):
    """Sign of the in-sphere determinant of e against the positively oriented (a, b, c, d), in
    rational arithmetic: +1 inside, 0 on, -1 outside. The 5 x 5 determinant with rows
    (x, y, z, |x|^2, 1), reduced by subtracting the row of e."""
    from fractions import Fraction

    ref = [Fraction(float(x)) for x in points[e]]
    rows = []
    for i in (a, b, c, d):
        r = [Fraction(float(x)) - ref[j] for j, x in enumerate(points[i])]
        rows.append(r + [sum(x * x for x in r)])

    def det(m):
        if len(m) == 1:
            return m[0][0]
        return sum((-1) ** j * m[0][j] * det([row[:j] + row[j + 1:] for row in m[1:]])
                   for j in range(len(m)))

    # with det(b - a, c - a, d - a) > 0 this determinant is negative for e inside
    value = -det(rows)
    return (value > 0) - (value < 0)


def tetra_volume(points, simplices):
    """Sum of |det| / 6 over the tetrahedra."""
    p = np.asarray(points)[simplices]
    return float(sum(abs(np.linalg.det(t[1:] - t[0])) / 6.0 for t in p))


def boundary_faces(simplices):
    """Faces (as sorted vertex triples) that belong to exactly one tetrahedron."""
    from collections import Counter

    count = Counter()
    for s in simplices:
        for i in range(4):
            count[tuple(sorted(np.delete(s, i)))] += 1
    return {f for f, n in count.items() if n == 1}


def in_tetrahedra(points, simplices, query, tol=1e-12):
    """Brute force: is each query point inside any tetrahedron (barycentric coordinates >= -tol)?"""
    points = np.asarray(points, dtype=float)
    out = np.zeros(len(query), dtype=bool)
    for s in simplices:
        a = points[s[0]]
        m = (points[s[1:]] - a).T
        lam = np.linalg.solve(m, (np.asarray(query) - a).T).T
        bary = np.column_stack([1 - lam.sum(axis=1), lam])
        out |= (bary >= -tol).all(axis=1)
    return out


# ---------------------------------------------------------------------------------------------
# Appendix A3: solid fraction
# ---------------------------------------------------------------------------------------------


def solid_fraction(corners, centres, particle_volume, n_neighbors, alpha, which=None):
    """Loop over particles: sorted distances for the neighbours, scipy Delaunay for the envelope."""
    from scipy.spatial import Delaunay

    corners = np.asarray(corners, dtype=float)
    centres = np.asarray(centres, dtype=float)
    which = range(len(centres)) if which is None else which
    out = []
    for i in which:
        d = np.linalg.norm(centres - centres[i], axis=1)
        d[i] = -1.0  # the particle itself first
        members = np.argsort(d, kind="stable")[: n_neighbors + 1]
        pts = corners[members].reshape(-1, 3)
        tri = Delaunay(pts)
        total = 0.0
        for s in tri.simplices:
            a, b, c, e = pts[s]
            six_v = abs(np.linalg.det(np.array([b - a, c - a, e - a])))
            if six_v < 1e-10 * np.ptp(pts, axis=0).max() ** 3:
                continue  # flat: no volume
            if circumradius(a, b, c, e) < alpha:
                total += six_v / 6.0
        out.append(np.asarray(particle_volume)[members].sum() / total)
    return np.array(out)


# ---------------------------------------------------------------------------------------------
# Appendix A4: tetrahedral interpolation
# ---------------------------------------------------------------------------------------------


def interpolate(points, simplices, values, query, tol=1e-12):
    """Brute force: each query point takes the linear value of the first tetrahedron holding it."""
    points = np.asarray(points, dtype=float)
    values = np.asarray(values, dtype=float)
    query = np.asarray(query, dtype=float)
    out = np.full((len(query),) + values.shape[1:], np.nan)
    done = np.zeros(len(query), dtype=bool)
    for s in simplices:
        a = points[s[0]]
        lam = np.linalg.solve((points[s[1:]] - a).T, (query - a).T).T
        bary = np.column_stack([1 - lam.sum(axis=1), lam])
        hit = (bary >= -tol).all(axis=1) & ~done
        out[hit] = np.tensordot(bary[hit], values[s], axes=1)
        done |= hit
    return out


def window_crossings(frames, width, threshold):
    """Per frame: the smallest x with >= threshold particles in [x, x + width) and the largest x
    with >= threshold in (x - width, x], by counting around every particle."""
    x_min, x_max = [], []
    for x in frames:
        x = np.asarray(x, dtype=float)
        ahead = [p for p in x if np.sum((x >= p) & (x < p + width)) >= threshold]
        behind = [p for p in x if np.sum((x > p - width) & (x <= p)) >= threshold]
        x_min.append(min(ahead) if ahead else np.nan)
        x_max.append(max(behind) if behind else np.nan)
    return np.array(x_min), np.array(x_max)


def isotonic_regression(y):
    """Least-squares non-decreasing fit by pooling adjacent violators: merge neighbouring blocks
    while a block's mean exceeds the next one's, every value replaced by its block's mean."""
    blocks = [[float(v)] for v in y]
    i = 0
    while i < len(blocks) - 1:
        if np.mean(blocks[i]) > np.mean(blocks[i + 1]):
            blocks[i:i + 2] = [blocks[i] + blocks[i + 1]]
            i = max(i - 1, 0)
        else:
            i += 1
    return np.concatenate([np.full(len(b), np.mean(b)) for b in blocks]) if blocks else np.empty(0)


def local_slope(t, y, bandwidth):
    """At each t0, numpy.polyfit of a line to the points with |t - t0| < bandwidth, weighted by
    the tricube of |t - t0| / bandwidth (polyfit's w weights residuals: sqrt of the weights);
    NaN with a single point."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    out = np.full(len(t), np.nan)
    for i, t0 in enumerate(t):
        near = np.abs(t - t0) < bandwidth
        if near.sum() >= 2:
            w = (1 - (np.abs(t[near] - t0) / bandwidth) ** 3) ** 3
            out[i] = np.polyfit(t[near] - t0, y[near], 1, w=np.sqrt(w))[0]
    return out


# ---------------------------------------------------------------------------------------------
# Deposit and energies
# ---------------------------------------------------------------------------------------------


def decelerating_fit(t, x):
    """The least-squares non-decreasing concave fit by a general constrained solver (SLSQP) over
    the fitted values themselves: chord slopes non-increasing, the last one >= 0."""
    from scipy.optimize import minimize

    t, x = np.asarray(t, float), np.asarray(x, float)

    def slopes(f):
        return np.diff(f) / np.diff(t)

    cons = [{"type": "ineq", "fun": lambda f: -np.diff(slopes(f))},   # d_j - d_{j+1} >= 0
            {"type": "ineq", "fun": lambda f: slopes(f)[-1:]}]        # d_last >= 0
    res = minimize(lambda f: np.sum((f - x) ** 2), np.full_like(x, x.mean()), jac=lambda f:
                   2 * (f - x), constraints=cons, method="SLSQP",
                   options={"ftol": 1e-14, "maxiter": 1000})
    return res.x


def main_mass(centres, radius, kept=None):
    """Largest group linked by distances <= radius: breadth-first search on the full distance
    matrix; ties go to the group holding the lowest index."""
    centres = np.asarray(centres, dtype=float)
    n = len(centres)
    kept = np.ones(n, bool) if kept is None else np.asarray(kept, bool)
    d = np.linalg.norm(centres[:, None] - centres[None], axis=-1)
    label = np.full(n, -1)
    groups = []
    for start in range(n):
        if not kept[start] or label[start] >= 0:
            continue
        label[start] = len(groups)
        todo, members = [start], [start]
        while todo:
            i = todo.pop()
            for j in np.flatnonzero((d[i] <= radius) & kept & (label < 0)):
                label[j] = len(groups)
                todo.append(j)
                members.append(j)
        groups.append(members)
    out = np.zeros(n, bool)
    if groups:
        best = max(range(len(groups)), key=lambda g: (len(groups[g]), -min(groups[g])))
        out[groups[best]] = True
    return out


def rotational_energy(inertia, angular_velocity, orientation):
    """sum over particles of 1/2 w_body . I w_body with w_body = R^T w (R body -> lab)."""
    total = 0.0
    for inert, w, q in zip(inertia, angular_velocity, orientation, strict=True):
        body = to_matrix(np.asarray(q)[None])[0].T @ np.asarray(w)
        total += 0.5 * body @ np.diag(inert) @ body
    return total


# ---------------------------------------------------------------------------------------------
# Sect. 6: the flow on the slope
# ---------------------------------------------------------------------------------------------


def velocity_gradient(position, velocity, slope_angle_deg, transition_x=0.0, margin=0.2,
                      flowing_speed=0.1, segment=0.1):
    """The slope of ``u ~ h + C(segment)``, fitted by statsmodels' OLS on a data frame of the
    flowing particles of the slope zone, one loop per particle to build it."""
    import pandas as pd
    import statsmodels.formula.api as smf

    theta = np.radians(slope_angle_deg)
    s = np.array([np.cos(theta), -np.sin(theta), 0.0])
    n = np.array([np.sin(theta), np.cos(theta), 0.0])
    rows = []
    for p, v in zip(np.asarray(position, float), np.asarray(velocity, float), strict=True):
        if p[0] < transition_x - margin and np.linalg.norm(v) > flowing_speed:
            rows.append({"u": v @ s, "h": (p - [transition_x, 0.0, 0.0]) @ n,
                         "segment": int(np.floor(-(p - [transition_x, 0.0, 0.0]) @ s
                                                 / segment))})
    frame = pd.DataFrame(rows)
    formula = "u ~ h + C(segment)" if frame.segment.nunique() > 1 else "u ~ h"
    return float(smf.ols(formula, data=frame).fit().params["h"])
