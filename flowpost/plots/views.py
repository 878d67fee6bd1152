"""Fig. 4: perspective views of the flow at several times, rendered with PyVista off screen:
bricks as oriented polyhedra and spheres as spheres, coloured by speed, the substrate in grey."""

from __future__ import annotations

import contextlib

import numpy as np

from flowpost.plots._style import new_figure

__all__ = ["fig_4", "render_frame"]


def _particle_meshes(run, i: int) -> list:
    """PyVista meshes of the particles present at frame ``i``, each with ``speed`` (m/s) data:
    polyhedra as their faces, spheres as sphere glyphs scaled by their radius. Polyhedra whose
    orientation the run lacks are drawn as spheres of the same volume."""
    import pyvista as pv

    from flowpost.plots.envelope import drawn_as_spheres, particle_polygons, present_particles

    fr = run.frame(i)
    present = present_particles(fr, run.n_particles)
    speed = (np.linalg.norm(fr.velocity, axis=1) if fr.velocity is not None
             else np.zeros(run.n_particles))
    speed = np.where(np.isfinite(speed), speed, 0.0)
    as_sphere, radius = drawn_as_spheres(run)
    meshes = []
    polyhedra = np.flatnonzero(present & ~as_sphere)
    if len(polyhedra):
        polys, owner = particle_polygons(run, i, polyhedra)
        if len(polys):
            k = polys.shape[1]
            faces = np.hstack([np.full((len(polys), 1), k),
                               np.arange(len(polys) * k).reshape(-1, k)])
            mesh = pv.PolyData(polys.reshape(-1, 3), faces=faces.ravel())
            mesh.cell_data["speed"] = speed[owner]
            meshes.append(mesh)
    balls = np.flatnonzero(present & as_sphere)
    if len(balls):
        centres = pv.PolyData(fr.position[balls])
        centres.point_data["radius"] = radius[balls]
        centres.point_data["speed"] = speed[balls]
        unit = pv.Sphere(radius=1.0, theta_resolution=16, phi_resolution=10)
        glyphs = centres.glyph(geom=unit, scale="radius", orient=False)
        glyphs.set_active_scalars("speed")
        meshes.append(glyphs)
    return meshes


def _substrate_mesh(run):
    import pyvista as pv

    v = run.scene.get("substrate_vertices")
    tri = run.scene.get("substrate_triangles")
    if v is None or tri is None or len(tri) == 0:
        return None
    tri = np.asarray(tri, dtype=np.int64)
    return pv.PolyData(np.asarray(v, dtype=np.float64),
                       faces=np.hstack([np.full((len(tri), 1), 3), tri]).ravel())


@contextlib.contextmanager
def _offscreen():
    """Render off screen, with VTK's stderr logging off (VTK logs when it falls back from X to
    an off-screen context), for the duration of one render; the process-wide settings of
    PyVista and VTK are as they were afterwards."""
    import pyvista as pv

    try:
        from vtkmodules.vtkCommonCore import vtkLogger
    except ImportError:  # pragma: no cover - an older VTK without the logger
        vtkLogger = None
    was_off_screen = pv.OFF_SCREEN
    verbosity = vtkLogger.GetCurrentVerbosityCutoff() if vtkLogger is not None else None
    pv.OFF_SCREEN = True
    if vtkLogger is not None:
        vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
    try:
        yield
    finally:
        pv.OFF_SCREEN = was_off_screen
        if vtkLogger is not None:
            vtkLogger.SetStderrVerbosity(vtkLogger.ConvertToVerbosity(verbosity))


def _ground_axis(plotter, run, x_range, z: float) -> None:
    """An X axis drawn on the substrate at ``z`` (m): a black line along the substrate's profile
    over ``x_range`` (m) with a tick and a label every 0.1, 0.2 or 0.5 m, the labels anchored at
    their 3-D points (so that they sit where they measure in the perspective view) and never
    hidden."""
    import pyvista as pv

    from flowpost.deposit import substrate_height

    theta = run.scene.get("slope_angle_deg")
    theta = float(theta) if theta is not None and np.isfinite(float(theta)) else None
    xt = float(run.scene.get("transition_x", 0.0))
    lo, hi = x_range
    step = next(s for s in (0.1, 0.2, 0.5, 1.0) if (hi - lo) / s <= 6)
    ticks = np.arange(np.ceil(lo / step) * step, hi + 1e-9, step)
    xs = np.unique(np.concatenate([np.linspace(lo, hi, 60), ticks, [xt] if lo < xt < hi else []]))

    def at(x):
        x = np.atleast_1d(np.asarray(x, dtype=np.float64))
        return np.column_stack([x, substrate_height(x, theta, xt) + 0.002, np.full(len(x), z)])

    plotter.add_mesh(pv.lines_from_points(at(xs)), color="black", line_width=3)
    for x in ticks:
        a, b = at([x])[0], at([x])[0] + [0.0, 0.0, 0.03]
        plotter.add_mesh(pv.Line(a, b), color="black", line_width=3)
    labels = [f"{x:.1f}".replace("-0.0", "0.0") for x in ticks]
    labels[-1] += " m"
    points = at(ticks) + [0.0, 0.0, 0.07]
    plotter.add_point_labels(points, [f"X = {labels[0]}", *labels[1:]], font_size=30,
                             text_color="black", shape=None, show_points=False,
                             always_visible=True, justification_horizontal="center")


def render_frame(run, i: int, clim, window_size=(900, 600), camera=None,
                 ground_axis=None) -> np.ndarray:
    """(H, W, 3) uint8 image of frame ``i``: the particles present coloured by speed (m/s)
    (bricks as polyhedra, spheres as spheres) over the substrate, seen from the side and above,
    behind the release; with ``ground_axis`` (``(x0, x1, z)``, m) an X axis with ticks drawn on
    the substrate at ``z`` from ``x0`` to ``x1``."""
    import pyvista as pv

    with _offscreen():
        plotter = pv.Plotter(off_screen=True, window_size=list(window_size))
        try:
            plotter.set_background("white")
            sub = _substrate_mesh(run)
            if sub is not None:
                plotter.add_mesh(sub, color="#c8c8c8", opacity=1.0, show_edges=False)
            for mesh in _particle_meshes(run, i):
                plotter.add_mesh(mesh, scalars="speed", cmap="viridis", clim=clim,
                                 show_scalar_bar=False, lighting=True)
            if ground_axis is not None:
                _ground_axis(plotter, run, ground_axis[:2], ground_axis[2])
            if camera is not None:
                plotter.camera_position = camera
            return np.asarray(plotter.screenshot(return_img=True))
        finally:
            plotter.close()


def _extent(run, frames) -> tuple[np.ndarray, np.ndarray]:
    """The smallest and largest X, Y, Z of the particles' centres over ``frames``, m."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for i in frames:
        p = run.frame(int(i)).position
        p = p[np.all(np.isfinite(p), axis=1)]         # absent particles are NaN rows
        if len(p):
            lo, hi = np.minimum(lo, p.min(axis=0)), np.maximum(hi, p.max(axis=0))
    if not np.all(np.isfinite(lo)):                   # no particle in any of the frames
        lo, hi = np.full(3, -0.5), np.full(3, 0.5)
    return lo, hi


def _camera(run, frames):
    """One camera for every view: looking at the centre of the flow's extent, from the +Z side,
    above and ahead, far enough to hold every frame."""
    lo, hi = _extent(run, frames)
    centre = (lo + hi) / 2
    size = float(np.max(hi - lo)) + 0.2
    eye = centre + size * np.array([0.45, 0.75, 1.3])
    return [tuple(eye), tuple(centre), (0.0, 1.0, 0.0)]


def fig_4(results, run=None, frames=None, fig=None):
    """Fig. 4: perspective views of the flow at several times (default the analysis' field
    times, at most 6), the particles present coloured by speed: polyhedra (bricks) as their
    faces, spheres as spheres of their radius (and polyhedra of a run without orientations as
    spheres of their volume). Every view has the same camera and an X axis drawn on the
    substrate beside the flow (ticks every 0.1-0.5 m, labelled in m) as its scale.

    Parameters
    ----------
    results : xarray.Dataset
        From :func:`flowpost.analyse`.
    run : flowpost.io.Run, optional
        Default: the run file recorded in ``results``.
    frames : sequence of int, optional
        Frame indices to show.
    fig : matplotlib.figure.Figure, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib as mpl

    from flowpost.analysis.pipeline import default_field_frames
    from flowpost.plots.envelope import open_results_run

    run, opened = open_results_run(results, run)
    try:
        if frames is None:
            if "field_time" in results and results.sizes["field_time"]:
                ft = results.field_time.values
                frames = np.unique(np.abs(run.time[None, :] - ft[:, None]).argmin(axis=1))
            else:
                frames = default_field_frames(run.n_frames)
        # empty frames (before a LIGGGHTS insertion) have nothing to show
        frames = [int(f) for f in frames if run.particles_per_frame[int(f)] > 0][:6]
        vmax = 0.0
        for i in frames:
            v = run.frame(i).velocity
            if v is not None:
                speed = np.linalg.norm(v, axis=1)
                speed = speed[np.isfinite(speed)]     # absent particles are NaN rows
                if len(speed):
                    vmax = max(vmax, float(np.percentile(speed, 99)))
        clim = (0.0, vmax or 1.0)
        camera = _camera(run, frames)
        lo, hi = _extent(run, frames)
        axis = (float(lo[0]) - 0.05, float(hi[0]) + 0.05, float(hi[2]) + 0.05)
        images = [(run.time[i], render_frame(run, i, clim, camera=camera, ground_axis=axis))
                  for i in frames]
    finally:
        if opened:
            run.close()
    ncol = min(3, len(images))
    nrow = int(np.ceil(len(images) / ncol))
    fig = new_figure(fig, (4.4 * ncol + 1.0, 3.2 * nrow + 0.6))
    axes = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False).ravel())
    for ax, (t, img) in zip(axes, images, strict=False):
        ax.imshow(img)
        ax.set_title(f"t = {t:.2f} s", fontsize=10)
        ax.set_axis_off()
    for ax in axes[len(images):]:
        ax.set_axis_off()
    norm = mpl.colors.Normalize(*clim)
    fig.colorbar(mpl.cm.ScalarMappable(norm, mpl.colormaps["viridis"]), ax=list(axes),
                 label="particle speed (m/s)", shrink=0.7)
    return fig
