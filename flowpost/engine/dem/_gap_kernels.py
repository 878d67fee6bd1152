"""Numba kernel of the step's skip test: a lower bound on the distance between the swept bricks
of each listed body pair.

The step loop (``_system_kernels.advance``) computes these bounds at each list build, on the
poses the Verlet list was built from, and skips the narrow phase of a pair while its bound
exceeds how far its two bodies have moved since (docs/engine.md, "Pairs that cannot touch
yet"). It depends on nothing but the pair list and the bricks' boxes, so it stands alone, apart
from the contact law.
"""

from __future__ import annotations

import math

from numba import njit, prange

from ._config import JIT_PARALLEL

__all__ = ["pair_gaps"]


@njit(**JIT_PARALLEL)
def pair_gaps(pairs, pos, rot, species, half, rad, gap):
    """Lower bound, m, on the distance between the swept bricks of each pair (``gap (P,)``).

    The separation of the two boxes grown by their sweep radii (which contain the swept
    bricks) along the six face normals: for a unit axis ``L`` the distance between two convex
    bodies is at least the gap between their projections, ``|t . L| - r_A(L) - r_B(L)``. The
    box radii use ``|M| + 1e-12`` as the separating-axis test of ``box_box`` does, which only
    lowers the bound. Zero or negative when the grown boxes overlap along every face normal.
    """
    for p in prange(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        si = species[i]
        sj = species[j]
        d0 = pos[i, 0] - pos[j, 0]
        d1 = pos[i, 1] - pos[j, 1]
        d2 = pos[i, 2] - pos[j, 2]
        eA0 = half[si, 0] + rad[si]
        eA1 = half[si, 1] + rad[si]
        eA2 = half[si, 2] + rad[si]
        eB0 = half[sj, 0] + rad[sj]
        eB1 = half[sj, 1] + rad[sj]
        eB2 = half[sj, 2] + rad[sj]
        best = -math.inf
        # B's face normals (columns of RB): |t_k| - eB_k - sum_c |M_kc| eA_c.
        for k in range(3):
            tk = rot[j, 0, k] * d0 + rot[j, 1, k] * d1 + rot[j, 2, k] * d2
            ra = 0.0
            for c in range(3):
                mkc = (rot[j, 0, k] * rot[i, 0, c] + rot[j, 1, k] * rot[i, 1, c]
                       + rot[j, 2, k] * rot[i, 2, c])
                ra += (abs(mkc) + 1e-12) * (eA0 if c == 0 else eA1 if c == 1 else eA2)
            g = abs(tk) - (eB0 if k == 0 else eB1 if k == 1 else eB2) - ra
            if g > best:
                best = g
        # A's face normals (columns of RA).
        for c in range(3):
            tc = rot[i, 0, c] * d0 + rot[i, 1, c] * d1 + rot[i, 2, c] * d2
            rb = 0.0
            for k in range(3):
                mkc = (rot[j, 0, k] * rot[i, 0, c] + rot[j, 1, k] * rot[i, 1, c]
                       + rot[j, 2, k] * rot[i, 2, c])
                rb += (abs(mkc) + 1e-12) * (eB0 if k == 0 else eB1 if k == 1 else eB2)
            g = abs(tc) - (eA0 if c == 0 else eA1 if c == 1 else eA2) - rb
            if g > best:
                best = g
        gap[p] = best
