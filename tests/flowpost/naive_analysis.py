"""Slow, obviously correct twins of the analysis helpers (deposit main mass, energies)."""

from __future__ import annotations

import numpy as np

from flowpost.quaternion import to_matrix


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
