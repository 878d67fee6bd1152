"""The particles of a run seen from the side (+Z), projected on the X-Y plane: bricks as their
faces turned to +Z, spheres as discs of their radius, nearest last; the frames that hold
particles, the box they fill and the substrate under them.

Drawn by the side views of Sect. 6's figures (:mod:`flowpost.plots.runs`, Figs. 11 and 13).
Lengths are in m.
"""

from __future__ import annotations

import numpy as np

from flowpost.plots._style import substrate_profile

__all__ = ["draw_side_view", "frame_limits", "particle_frame_span", "side_extent",
           "substrate_lines"]


def particle_frame_span(run) -> tuple[int, int] | None:
    """``(first, last)``: the first and last frames in which at least one particle is present
    (not the empty frames before a LIGGGHTS insertion, nor an H5MD frame whose rows are all
    NaN); None when there is none."""
    full = np.flatnonzero(run.particles_per_frame > 0)

    def has_particles(i):
        return bool(np.all(np.isfinite(run.frame(int(i)).position), axis=1).any())

    first = next((int(i) for i in full if has_particles(i)), None)
    if first is None:
        return None
    last = next(int(i) for i in full[::-1] if i <= first or has_particles(i))
    return first, last



def _side_shapes(run, i):
    """The particles present at frame ``i`` seen from +Z: polyhedra as their faces turned to +Z
    (``polys`` (P, K, 2) m, ``owner`` (P,), ``depth`` (P,) m) and spheres as discs (``discs``:
    centres (M, 2) m, radii (M,) m, owners (M,), depths (M,) m)."""
    from flowpost.plots.envelope import drawn_as_spheres, particle_polygons, present_particles

    fr = run.frame(i)
    present = present_particles(fr, run.n_particles) & np.all(np.isfinite(fr.position), axis=1)
    as_sphere, radius = drawn_as_spheres(run)
    polyhedra = np.flatnonzero(present & ~as_sphere)
    polys = np.zeros((0, 3, 2))
    owner = np.zeros(0, np.int64)
    depth = np.zeros(0)
    if len(polyhedra):
        faces, who = particle_polygons(run, i, polyhedra)
        if len(faces):
            normal = np.cross(faces[:, 1] - faces[:, 0], faces[:, 2] - faces[:, 0])
            outward = np.einsum("ij,ij->i", normal, faces.mean(axis=1) - fr.position[who])
            normal *= np.where(outward < 0, -1.0, 1.0)[:, None]
            size = np.linalg.norm(normal, axis=1)
            front = normal[:, 2] > 1e-6 * np.maximum(size, 1e-300)
            polys, owner = faces[front][:, :, :2], who[front]
            depth = faces[front][:, :, 2].mean(axis=1)
    balls = np.flatnonzero(present & as_sphere)
    discs = (fr.position[balls, :2], radius[balls], balls, fr.position[balls, 2])
    return polys, owner, depth, discs


def draw_side_view(ax, run, i: int, colours, edgecolor="none", lw: float = 0.0) -> int:
    """The particles present at frame ``i`` seen from the +Z side, projected on the X-Y plane,
    nearest last (bricks as their faces, spheres as discs of their radius).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    run : flowpost.io.Run
    i : int
        Frame index.
    colours : (N, 4) array_like of float
        RGBA colour of each particle.
    edgecolor : colour, optional
        Colour of the outlines (default none).
    lw : float
        Outline width, points.

    Returns
    -------
    int
        The number of particles drawn.
    """
    from matplotlib.collections import EllipseCollection, PolyCollection

    colours = np.asarray(colours, dtype=np.float64)
    polys, owner, depth, (xy, radius, balls, ball_depth) = _side_shapes(run, i)
    if len(polys):
        order = np.argsort(depth, kind="stable")
        ax.add_collection(PolyCollection(polys[order], facecolors=colours[owner[order]],
                                         edgecolors=edgecolor, linewidths=lw))
    if len(balls):
        order = np.argsort(ball_depth, kind="stable")
        ax.add_collection(EllipseCollection(2 * radius[order], 2 * radius[order],
                                            np.zeros(len(order)), units="xy",
                                            offsets=xy[order], offset_transform=ax.transData,
                                            facecolors=colours[balls[order]],
                                            edgecolors=edgecolor, linewidths=lw))
    return len(np.unique(owner)) + len(balls)


def side_extent(run, frames, margin: float = 0.02):
    """(lo, hi), (2,) m: the X-Y box of the particles present in ``frames``, with a margin."""
    lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
    for i in frames:
        p = run.frame(int(i)).position[:, :2]
        p = p[np.all(np.isfinite(p), axis=1)]
        if len(p):
            lo, hi = np.minimum(lo, p.min(axis=0)), np.maximum(hi, p.max(axis=0))
    if not np.all(np.isfinite(lo)):
        return np.array([-0.5, 0.0]), np.array([0.5, 0.5])
    return lo - margin, hi + margin


def substrate_lines(ax, results, relief, x_range) -> None:
    """The idealised substrate, and the relief's section at z = 0 over it."""
    substrate_profile(ax, results, x_range)
    if not relief.planar:
        ax.plot(relief.x, relief.y, color="0.25", lw=0.8, zorder=0)


def frame_limits(ax, lo, hi) -> None:
    """The axes set to the box ``lo``, ``hi`` ((2,) m, X-Y), at equal scale."""
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")
