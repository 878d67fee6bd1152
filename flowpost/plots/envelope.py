"""Envelope figures: the deposit's alpha envelope coloured by altitude (Fig. 6) and the steps
of the envelope construction (Fig. A2)."""

from __future__ import annotations

import numpy as np

from flowpost.plots._style import new_figure, no_data, plan_views, substrate_profile

__all__ = ["fig_6", "fig_A2", "particle_polygons", "sphere_radius", "present_particles",
           "open_results_run", "draw_projected_faces", "drawn_as_spheres"]


def open_results_run(results, run=None):
    """The run an analysis came from: ``run`` if given, else the file in ``attrs['run_path']``
    (checked against the analysis' fingerprint). Returns ``(run, opened_here)``."""
    if run is not None:
        return run, False
    from flowpost.analysis.pipeline import check_matches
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


def sphere_radius(run) -> np.ndarray:
    """(N,) radius of each particle that is a sphere (a shape of one vertex swept by a radius),
    m; NaN for the others (polyhedra)."""
    radius = np.array([float(s.sweep_radius) if len(s.vertices) == 1 and s.sweep_radius > 0
                       else np.nan for s in run.shapes])
    return radius[run.species]


def drawn_as_spheres(run) -> tuple[np.ndarray, np.ndarray]:
    """Which particles the figures draw as spheres, and their radius: ``(as_sphere, radius)``,
    (N,) bool and (N,) m. Spheres are drawn as themselves; polyhedra of a run without
    orientations (whose faces cannot be placed) as spheres of the same volume; the radius of the
    other polyhedra is that equal-volume radius too."""
    radius = sphere_radius(run)
    as_sphere = np.isfinite(radius) | (not run.has_corners)
    radius = np.where(np.isfinite(radius), radius,
                      np.cbrt(3.0 * run.particle_volume / (4.0 * np.pi)))
    return as_sphere, radius


def present_particles(frame, n: int) -> np.ndarray:
    """(N,) bool: the particles in ``frame`` (another code's run may lose or gain particles,
    whose rows are then NaN)."""
    return np.ones(n, bool) if frame.present is None else np.asarray(frame.present, bool)


def _face_table(shape) -> np.ndarray:
    """(Fc, K) vertex indices of a shape's faces, padded with -1: the recorded faces, else the
    convex hull of its vertices (a polyhedron stored without faces); empty for a sphere."""
    faces = np.asarray(shape.faces, dtype=np.int64)
    if faces.size or len(shape.vertices) < 4:
        return faces.reshape(-1, faces.shape[-1] if faces.ndim == 2 else 3)
    from scipy.spatial import ConvexHull, QhullError

    try:
        return ConvexHull(shape.vertices).simplices.astype(np.int64)
    except QhullError:  # flat or degenerate vertices: nothing to draw as faces
        return np.zeros((0, 3), np.int64)


def particle_polygons(run, i: int, which=None) -> tuple[np.ndarray, np.ndarray]:
    """Faces of the polyhedral particles at frame ``i`` as polygons in the lab frame (spheres
    have none: draw them from :func:`sphere_radius`).

    Parameters
    ----------
    run : flowpost.io.Run
    i : int
        Frame index.
    which : (M,) array_like of int, optional
        Particles to draw (default all).

    Returns
    -------
    polys : (P, K, 3) ndarray of float, m
        Each face's vertices (faces with fewer than K vertices repeat their last one).
    owner : (P,) ndarray of int
        Index of the particle each face belongs to.
    """
    n = run.n_particles
    which = np.arange(n) if which is None else np.asarray(which, dtype=np.int64)
    tables = [_face_table(shape) for shape in run.shapes]
    if not len(which) or not any(len(t) and np.any(run.species[which] == k)
                                 for k, t in enumerate(tables)):
        return np.zeros((0, 3, 3)), np.zeros(0, dtype=np.int64)
    corners = run.corners(i)
    polys, owner = [], []
    for k, faces in enumerate(tables):
        mine = which[run.species[which] == k]
        if not len(mine) or faces.size == 0:
            continue
        filled = np.where(faces >= 0, faces, faces[np.arange(len(faces)),
                                                   (faces >= 0).sum(axis=1) - 1][:, None])
        polys.append(corners[mine][:, filled].reshape(-1, filled.shape[1], 3))
        owner.append(np.repeat(mine, len(filled)))
    k = max(p.shape[1] for p in polys)
    polys = [np.concatenate([p, np.repeat(p[:, -1:], k - p.shape[1], axis=1)], axis=1)
             for p in polys]
    return np.concatenate(polys), np.concatenate(owner)


def _sphere_quads(centres, radius, n_lon: int = 8, n_lat: int = 4):
    """Latitude-longitude spheres for a 3-D plot: ``(quads, shade)``, (M * n_lon * n_lat, 4, 3)
    quadrilaterals around each centre ((M, 3) m) of each radius ((M,) m) (the polar ones are
    triangles: a repeated vertex), and a Lambert brightness in [0.4, 1] of each, lit from above
    and ahead."""
    lon = np.linspace(0.0, 2 * np.pi, n_lon + 1)
    lat = np.linspace(-np.pi / 2, np.pi / 2, n_lat + 1)
    lo, la = np.meshgrid(lon, lat, indexing="ij")
    # the unit sphere with its poles on the vertical Y axis
    unit = np.stack([np.cos(la) * np.cos(lo), np.sin(la), np.cos(la) * np.sin(lo)], -1)
    quads = np.stack([unit[:-1, :-1], unit[1:, :-1], unit[1:, 1:], unit[:-1, 1:]], axis=2)
    quads = quads.reshape(-1, 4, 3)
    normal = quads.mean(axis=1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    light = np.array([0.3, 0.8, 0.5]) / np.linalg.norm([0.3, 0.8, 0.5])
    shade = 0.4 + 0.6 * np.clip(normal @ light, 0.0, 1.0)
    out = centres[:, None, None, :] + radius[:, None, None, None] * quads
    return out.reshape(-1, 4, 3), np.tile(shade, len(centres))


def _particle_nouns(run, which) -> tuple[str, str]:
    """What to call the particles ``which`` ((M,) int) in a title, and their envelope points:
    ``("bricks", "corners of the bricks")`` for polyhedra, ``("spheres", ...)`` for spheres,
    ``("particles", ...)`` for a mix."""
    sphere = np.isfinite(sphere_radius(run)[np.asarray(which, dtype=np.int64)])
    if len(sphere) and sphere.all():
        return "spheres", "points of the spheres (centre +- radius along X, Y, Z)"
    if sphere.any():
        return "particles", "corners of the particles"
    return "bricks", "corners of the bricks"


def draw_projected_faces(ax, points, faces, i, j, depth_axis, colour_values, norm, cmap,
                         reverse=False):
    """Triangles ``faces`` ((M, 3) indices into ``points`` (P, 3), m) projected on the plane of
    axes ``i`` and ``j`` (0 X, 1 Y, 2 Z), each coloured by ``cmap(norm(colour_values))`` (the
    collection keeps ``norm``, so that panels can share it), drawn
    from far to near along ``depth_axis`` (the painter's algorithm: seen from +depth, or from
    -depth when ``reverse``)."""
    from matplotlib.collections import PolyCollection

    depth = points[faces][:, :, depth_axis].mean(axis=1)
    order = np.argsort(-depth if reverse else depth)
    polys = points[faces[order]][:, :, [i, j]]
    ax.add_collection(PolyCollection(polys, array=np.asarray(colour_values)[order], cmap=cmap,
                                     norm=norm, edgecolors="face", lw=0.2))


def fig_6(results, fig=None):
    """Fig. 6: top and side views of the final deposit's alpha envelope, coloured by altitude
    (viridis), to scale with the same X range.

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
    fig, top, side = plan_views(fig, pts, results, extra_width=1.2)
    alt = pts[faces][:, :, 1].mean(axis=1)
    cmap = mpl.colormaps["viridis"]
    norm = mpl.colors.Normalize(float(pts[:, 1].min()), float(pts[:, 1].max()) or 1e-9)
    # top view seen from +Y: highest faces last; side view seen from +Z: nearest (largest z) last
    draw_projected_faces(top, pts, faces, 0, 2, 1, alt, norm, cmap)
    draw_projected_faces(side, pts, faces, 0, 1, 2, alt, norm, cmap)
    substrate_profile(side, results, side.get_xlim())
    for ax, name in ((top, "Z (m)"), (side, "Y (m)")):
        ax.set_ylabel(name)
    side.set_xlabel("X (m)")
    top.set_title(f"Deposit envelope (alpha = {results.attrs.get('alpha', 0.05):g} m): top view",
                  fontsize=10, loc="left")
    side.set_title("side view", fontsize=10, loc="left")
    fig.colorbar(mpl.cm.ScalarMappable(norm, cmap), ax=[top, side], label="altitude Y (m)")
    return fig


def fig_A2(results, run=None, frame: int | None = None, fig=None):
    """Fig. A2: the steps of the envelope at one frame: (a) the particles kept by the eviction
    (bricks as polyhedra, spheres as spheres), (b) the cloud of their corners (a sphere's six
    points, centre +- radius along the axes), (c) the convex hull (alpha = inf), (d) the alpha
    envelope.

    Particles absent from the frame (another code's run that loses particles) are neither kept
    nor evicted, as in :func:`flowpost.analyse`.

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
    from matplotlib.colors import to_rgb
    from matplotlib.ticker import MaxNLocator
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from flowpost.fronts.eviction import evict_isolated
    from flowpost.geometry.alpha import alpha_shape

    run, opened = open_results_run(results, run)
    try:
        i = run.n_frames - 1 if frame is None else int(frame)
        fr = run.frame(i)
        # as the analysis does: absent particles are neither kept nor evicted
        present = present_particles(fr, run.n_particles)
        kept = np.zeros(run.n_particles, bool)
        if present.any():
            kept[present] = evict_isolated(fr.position[present],
                                           float(results.attrs.get("evict_radius", 0.03)))
        which = np.flatnonzero(kept)
        points = run.corners(i) if run.has_corners else fr.position[:, None, :]
        cloud = points[kept].reshape(-1, 3)
        # spheres, and polyhedra whose orientation the run lacks, are drawn as spheres (of the
        # same volume for the latter)
        as_sphere, radius = drawn_as_spheres(run)
        polys = (particle_polygons(run, i, which[~as_sphere[which]])[0] if run.has_corners
                 else np.zeros((0, 3, 3)))
        balls = which[as_sphere[which]]
        quads, shade = _sphere_quads(fr.position[balls], radius[balls])
        noun, points_noun = _particle_nouns(run, which)
        t = fr.time
    finally:
        if opened:
            run.close()
    alpha = float(results.attrs.get("alpha", 0.05))
    fig = new_figure(fig, (12.0, 9.0))
    if len(cloud) < 4:
        for k in range(4):
            no_data(fig.add_subplot(2, 2, k + 1), f"{len(which)} particles kept at t = {t:.2f} s:"
                                                  "\nno envelope")
        return fig
    hull = alpha_shape(cloud, np.inf)
    env = alpha_shape(cloud, alpha)
    lo, hi = cloud.min(axis=0), cloud.max(axis=0)
    titles = (f"(a) {noun}", f"(b) {points_noun}",
              f"(c) convex hull (alpha = inf), {hull.volume * 1e3:.3g} L",
              f"(d) alpha envelope (alpha = {alpha:g} m), {env.volume * 1e3:.3g} L")
    base = np.array(to_rgb("#d98c5f"))
    for k, title in enumerate(titles):
        ax = fig.add_subplot(2, 2, k + 1, projection="3d")
        # plot (X, Z, Y) so that the vertical Y is matplotlib's up axis
        if k == 0:
            if len(polys):
                ax.add_collection3d(Poly3DCollection(polys[..., [0, 2, 1]], facecolor=base,
                                                     edgecolor="k", linewidths=0.1))
            if len(quads):
                ax.add_collection3d(Poly3DCollection(quads[..., [0, 2, 1]],
                                                     facecolors=shade[:, None] * base,
                                                     edgecolor="none"))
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
    gone = "" if present.all() else f"; {int((~present).sum())} absent from this frame"
    fig.suptitle(f"Envelope of the flow at t = {t:.2f} s ({len(which)} {noun} kept{gone})",
                 fontsize=11)
    return fig
