"""Envelope figures: the deposit's alpha envelope coloured by altitude (Fig. 6) and the steps
of the envelope construction (Fig. A2)."""

from __future__ import annotations

import numpy as np

from flowpost.plots._style import new_figure, no_data, plan_views, substrate_profile, to_scale

__all__ = ["fig_6", "fig_A2", "particle_polygons", "open_results_run"]


def open_results_run(results, run=None):
    """The run an analysis came from: ``run`` if given, else the file in ``attrs['run_path']``
    (checked against the analysis' fingerprint). Returns ``(run, opened_here)``."""
    if run is not None:
        return run, False
    from flowpost.analysis import check_matches
    from flowpost.io import open_run

    path = results.attrs.get("run_path")
    if not path:
        raise ValueError("this figure needs the run file; pass run= (the analysis records none)")
    opened = open_run(path)
    try:
        check_matches(results, opened)
    except ValueError:
        opened.close()
        raise
    return opened, True


def particle_polygons(run, i: int, which=None) -> tuple[np.ndarray, np.ndarray]:
    """Faces of the particles at frame ``i`` as polygons in the lab frame.

    Returns
    -------
    polys : (P, K, 3) ndarray of float, m
        Each face's vertices (faces with fewer than K vertices repeat their last one).
    owner : (P,) ndarray of int
        Index of the particle each face belongs to.
    """
    corners = run.corners(i)
    n = run.n_particles
    which = np.arange(n) if which is None else np.asarray(which)
    polys, owner = [], []
    for k, shape in enumerate(run.shapes):
        mine = which[run.species[which] == k]
        faces = np.asarray(shape.faces, dtype=np.int64)
        if not len(mine) or faces.size == 0:
            continue
        filled = np.where(faces >= 0, faces, faces[np.arange(len(faces)),
                                                   (faces >= 0).sum(axis=1) - 1][:, None])
        polys.append(corners[mine][:, filled].reshape(-1, filled.shape[1], 3))
        owner.append(np.repeat(mine, len(filled)))
    if not polys:
        return np.zeros((0, 3, 3)), np.zeros(0, dtype=np.int64)
    k = max(p.shape[1] for p in polys)
    polys = [np.concatenate([p, np.repeat(p[:, -1:], k - p.shape[1], axis=1)], axis=1)
             for p in polys]
    return np.concatenate(polys), np.concatenate(owner)


def _projected(ax, points, faces, i, j, depth_axis, colour_values, norm, cmap, reverse=False):
    """Painter's algorithm: faces drawn from far to near along ``depth_axis``."""
    from matplotlib.collections import PolyCollection

    depth = points[faces][:, :, depth_axis].mean(axis=1)
    order = np.argsort(-depth if reverse else depth)
    polys = points[faces[order]][:, :, [i, j]]
    values = colour_values[order]
    colours = cmap(norm(values))
    ax.add_collection(PolyCollection(polys, facecolors=colours, edgecolors=colours, lw=0.2))


def fig_6(results, fig=None):
    """Fig. 6: top and side views of the final deposit's alpha envelope, coloured by altitude.

    Parameters
    ----------
    results : xarray.Dataset
        From :func:`flowpost.analyse` (``deposit_surface_points`` and ``_faces``).
    fig : matplotlib.figure.Figure, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib as mpl

    if "deposit_surface_points" not in results or results.sizes.get("surface_face", 0) == 0:
        fig = new_figure(fig, (10.0, 6.0))
        top, side = fig.subplots(2, 1)
        no_data(top, "no deposit envelope")
        no_data(side, "no deposit envelope")
        return fig
    pts = results.deposit_surface_points.values
    faces = results.deposit_surface_faces.values
    fig, top, side = plan_views(fig, pts, extra_width=1.2)
    alt = pts[faces][:, :, 1].mean(axis=1)
    cmap = mpl.colormaps["jet"]
    norm = mpl.colors.Normalize(float(pts[:, 1].min()), float(pts[:, 1].max()) or 1e-9)
    # top view seen from +Y: highest faces last; side view seen from +Z: nearest (largest z) last
    _projected(top, pts, faces, 0, 2, 1, alt, norm, cmap)
    _projected(side, pts, faces, 0, 1, 2, alt, norm, cmap)
    lo, hi = pts[:, 0].min(), pts[:, 0].max()
    pad = 0.05 * (hi - lo + 1e-9)
    substrate_profile(side, results, (lo - pad, hi + pad))
    for ax, name in ((top, "Z (m)"), (side, "Y (m)")):
        to_scale(ax, (lo - pad, hi + pad))
        ax.set_ylabel(name)
    side.set_xlabel("X (m)")
    top.set_title(f"Deposit envelope (alpha = {results.attrs.get('alpha', 0.05):g} m): top view",
                  fontsize=10, loc="left")
    side.set_title("side view", fontsize=10, loc="left")
    fig.colorbar(mpl.cm.ScalarMappable(norm, cmap), ax=[top, side], label="altitude Y (m)")
    return fig


def fig_A2(results, run=None, frame: int | None = None, fig=None):
    """Fig. A2: the steps of the envelope at one frame: (a) the bricks, (b) the cloud of their
    corners, (c) the convex hull (alpha = inf), (d) the alpha envelope.

    Parameters
    ----------
    results : xarray.Dataset
        From :func:`flowpost.analyse` (for alpha, the eviction radius and the run).
    run : flowpost.io.Run, optional
        Default: the run file recorded in ``results``.
    frame : int, optional
        Frame index (default the last: the deposit).
    fig : matplotlib.figure.Figure, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.ticker import MaxNLocator
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from flowpost.alpha import alpha_shape
    from flowpost.eviction import evict_isolated

    run, opened = open_results_run(results, run)
    try:
        i = run.n_frames - 1 if frame is None else int(frame)
        fr = run.frame(i)
        kept = evict_isolated(fr.position, float(results.attrs.get("evict_radius", 0.03)))
        corners = run.corners(i)[kept]
        polys, _ = particle_polygons(run, i, np.flatnonzero(kept))
        t = fr.time
    finally:
        if opened:
            run.close()
    cloud = corners.reshape(-1, 3)
    alpha = float(results.attrs.get("alpha", 0.05))
    hull = alpha_shape(cloud, np.inf)
    env = alpha_shape(cloud, alpha)
    fig = new_figure(fig, (12.0, 9.0))
    lo, hi = cloud.min(axis=0), cloud.max(axis=0)
    titles = ("(a) bricks", "(b) corners of the bricks", "(c) convex hull (alpha = inf), "
              f"{hull.volume * 1e3:.3g} L", f"(d) alpha envelope (alpha = {alpha:g} m), "
              f"{env.volume * 1e3:.3g} L")
    for k, title in enumerate(titles):
        ax = fig.add_subplot(2, 2, k + 1, projection="3d")
        # plot (X, Z, Y) so that the vertical Y is matplotlib's up axis
        if k == 0:
            ax.add_collection3d(Poly3DCollection(polys[..., [0, 2, 1]], facecolor="#d98c5f",
                                                 edgecolor="k", linewidths=0.1))
        elif k == 1:
            ax.scatter(cloud[:, 0], cloud[:, 2], cloud[:, 1], s=0.3, color="#1f4e79",
                       depthshade=False)
        else:
            shape = hull if k == 2 else env
            tri = shape.points[shape.boundary_faces][..., [0, 2, 1]]
            ax.add_collection3d(Poly3DCollection(tri, facecolor="#7fb3d5" if k == 2 else "#f0b27a",
                                                 edgecolor="0.3", linewidths=0.05, alpha=0.9))
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[2], hi[2])
        ax.set_zlim(lo[1], hi[1])
        ax.set_box_aspect((hi[0] - lo[0], hi[2] - lo[2], hi[1] - lo[1]))
        ax.set_xlabel("X (m)", fontsize=8)
        ax.set_ylabel("Z (m)", fontsize=8)
        ax.set_zlabel("Y (m)", fontsize=8)
        ax.tick_params(labelsize=7)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(MaxNLocator(4))
        ax.view_init(elev=25, azim=-60)
        ax.set_title(title, fontsize=10)
    fig.suptitle(f"Envelope of the flow at t = {t:.2f} s ({len(corners)} bricks kept)",
                 fontsize=11)
    return fig
