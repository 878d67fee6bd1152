"""Kinematics figures: the deposit contour and front velocity (Fig. 5), the relative volume V/V0
(Fig. 7) and the x-density surfaces with the tail and front (Fig. A1)."""

from __future__ import annotations

import numpy as np

from flowpost.plots._style import new_figure, no_data, substrate_profile

__all__ = ["fig_5", "fig_7", "fig_A1", "read_contour_csv"]


def read_contour_csv(path) -> dict:
    """A measured deposit contour from a CSV with a header row naming columns among ``x``, ``y``,
    ``z`` (m): the top view uses (x, z), the side view (x, y). Rows of one view may leave the other
    view's column empty.

    Returns
    -------
    dict of (M,) ndarray of float, m, keyed by column name.
    """
    import csv

    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path} has no rows; expected a header x,y,z and contour points in m")
    cols = {}
    for name in ("x", "y", "z"):
        if name in rows[0]:
            cols[name] = np.array([float(r[name]) if r[name] not in ("", None) else np.nan
                                   for r in rows])
    if "x" not in cols or len(cols) < 2:
        raise ValueError(f"{path} has columns {list(rows[0])}; expected x and y and/or z")
    return cols


def _silhouette(ax, points, faces, i, j, colour):
    from matplotlib.collections import PolyCollection

    polys = points[faces][:, :, [i, j]]
    ax.add_collection(PolyCollection(polys, facecolors=colour, edgecolors=colour, lw=0.3))


def fig_5(results, measured=None, fig=None):
    """Fig. 5: (a) top and side views of the deposit contour, with an optional measured contour;
    (b) front velocity against front position on the horizontal plane
    (:func:`flowpost.fronts.front.front_on_plane` of ``x_max_raw``: non-decreasing in X, never negative).

    The two views of (a) are drawn to scale with the same X range. Panel (b) draws the
    decelerating fit, the concave piecewise-linear fit of the front's x(t) (the front never
    moves back nor speeds up; docs/algorithms.md): its velocity is a staircase that only steps
    down, the paper's stages; the local slope of x(t) beside it shows what it smooths over.

    Parameters
    ----------
    results : xarray.Dataset
        From :func:`flowpost.analyse`.
    measured : dict or path-like, optional
        A measured contour (:func:`read_contour_csv`).
    fig : matplotlib.figure.Figure, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    from flowpost.plots._style import plan_ranges, plan_views

    if measured is not None and not isinstance(measured, dict):
        measured = read_contour_csv(measured)
    pts = results.deposit_surface_points.values if "deposit_surface_points" in results else None
    faces = results.deposit_surface_faces.values if pts is not None else None
    has_deposit = pts is not None and len(faces) > 0
    extra = None
    if has_deposit and measured is not None:
        m = len(measured["x"])
        extra = np.column_stack([measured["x"]] + [measured.get(k, np.full(m, np.nan))
                                                   for k in ("y", "z")])
    # the views fill their column (6.2 in): the figure as tall as they need
    height = 5.5
    if has_deposit:
        x, z, y = plan_ranges(pts, results, extra)
        span = x[1] - x[0]
        height = float(np.clip(6.2 * (max(z[1] - z[0], 0.12 * span)
                                      + max(y[1] - y[0], 0.12 * span)) / span + 1.5, 4.5, 9.0))
    fig = new_figure(fig, (11.0, height))
    grid = fig.add_gridspec(1, 2, width_ratios=(1.3, 1.0))
    if not has_deposit:
        sub = grid[0, 0].subgridspec(2, 1)
        top, side = fig.add_subplot(sub[0]), fig.add_subplot(sub[1])
        no_data(top, "no deposit envelope")
        no_data(side, "no deposit envelope")
    else:
        _, top, side = plan_views(fig, pts, results, extra=extra, grid=grid[0, 0])
        _silhouette(top, pts, faces, 0, 2, "#4a7ab5")
        _silhouette(side, pts, faces, 0, 1, "#4a7ab5")
        substrate_profile(side, results, side.get_xlim())
        if measured is not None:
            for ax, key in ((top, "z"), (side, "y")):
                if key in measured:
                    ax.plot(measured["x"], measured[key], "k--", lw=1.5, label="measured")
                    ax.legend(loc="upper left", fontsize=8)
        top.set_title("(a) deposit, top view (simulated: filled)", fontsize=10, loc="left")
        side.set_title("side view", fontsize=10, loc="left")
    top.set_ylabel("Z (m)")
    side.set_ylabel("Y (m)")
    side.set_xlabel("X (m)")

    vel = fig.add_subplot(grid[0, 1])          # the third axes, after the two views
    _front_velocity(vel, results)
    vel.set_xlabel("front position on the horizontal plane, X (m)")
    vel.set_ylabel("front velocity (m/s)")
    vel.set_title("(b) front velocity", fontsize=10, loc="left")
    vel.grid(alpha=0.3)
    return fig


def _front_velocity(ax, results) -> None:
    """Panel (b): :func:`flowpost.fronts.front.front_on_plane` of the per-frame front, from its arrival
    on the plane to the stop (:func:`flowpost.energy.stop_time`; the last frame when the
    results have no kinetic energies or the run ends in motion), as the report's metrics and
    ``examples/results/reference.json``'s ``front_on_plane`` give it."""
    from flowpost.energy import KINETIC_NAMES, stop_time
    from flowpost.fronts.front import PLANE_BANDWIDTH, front_on_plane

    t = results.time.values
    if "x_max_raw" not in results or len(t) < 2:
        no_data(ax, "no front velocity\n(fewer than two frames)" if len(t) < 2 else
                "no front (no kept particle)")
        return
    # the default half-width, or two frame intervals where frames are sparser than that
    bandwidth = max(PLANE_BANDWIDTH, 2.0 * float(np.median(np.diff(t))))
    stop = stop_time(results) if all(k in results for k in KINETIC_NAMES) else None
    curve = front_on_plane(t, results.x_max_raw.values,
                           float(results.attrs.get("transition_x", 0.0)), stop_time=stop,
                           bandwidth=bandwidth)
    drawn = np.isfinite(curve.velocity.values)
    if not len(curve.time):
        no_data(ax, "the front never reached the horizontal plane")
    elif drawn.sum() < 2:
        no_data(ax, "the front reached the horizontal plane\nin fewer than two frames")
    else:
        # the decelerating fit (the front never moves back nor speeds up: the paper's stages),
        # and the local slope beside it, which shows the surges that fit smooths over
        ax.plot(curve.x_decelerating.values, curve.velocity_decelerating.values, "o-", ms=3,
                color="#c0392b", label="decelerating fit: concave piecewise-linear x(t)")
        ax.plot(curve.x.values[drawn], curve.velocity.values[drawn], "-", lw=0.8,
                color="0.55", label=f"local slope of x(t) over +-{bandwidth:.2g} s")
        ax.set_xlim(left=0.0)
        ax.set_ylim(bottom=0.0)
        ax.legend(fontsize=8)


def fig_7(results, ax=None, paper: bool = True):
    """Fig. 7: relative volume V/V0 of the alpha envelope over time.

    The legend stands right of the panel, clear of the curve and of the line of the front's
    arrival at the slope change.

    Parameters
    ----------
    results : xarray.Dataset
    ax : matplotlib.axes.Axes, optional
    paper : bool
        Mark the paper's values (Sect. 4.1): a star at the peak (0.64 s, 1.9) and a dotted line
        at the final 1.4. They are the paper's run of 6,300 bricks: the legend says so, and
        how many this run has when they differ (``attrs["run_n_particles"]``).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> t = np.linspace(0, 1.4, 15)
    >>> v = 0.04 * (1 + 0.9 * np.sin(np.pi * t / 1.4))
    >>> ds = xr.Dataset({"volume": ("time", v), "volume_ratio": ("time", v / v[0])},
    ...                 coords={"time": t}, attrs={"run_n_particles": 600})
    >>> fig = fig_7(ds)
    >>> len(fig.axes), fig.axes[0].get_legend().get_title().get_text().splitlines()
    (1, ["the paper's marks: its run of 6,300 bricks", '(this run: 600)'])
    """
    if ax is None:
        fig = new_figure(None, (8.6, 4.0))
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    t, r = results.time.values, results.volume_ratio.values
    ax.plot(t, r, "-", color="#1f4e79", lw=1.8, marker="o" if len(t) < 30 else None, ms=3,
            label="V/V0 of this run")
    if np.isfinite(r).any():
        k = int(np.nanargmax(r))
        ax.plot(t[k], r[k], "o", color="#c0392b", ms=6, label=f"max {r[k]:.2f} at t = {t[k]:.2f} s")
        ax.plot(t[-1], r[-1], "s", color="#1f4e79", ms=5, label=f"final {r[-1]:.2f}")
        ax.set_ylim(0.0, max(1.05 * float(np.nanmax(r)), 1.1))
    xt = float(results.attrs.get("transition_x", 0.0))
    if "x_max" in results:
        reached = np.flatnonzero(results.x_max.values >= xt)
        if len(reached):
            ax.axvline(t[reached[0]], color="0.5", ls="--", lw=1)
            ax.text(t[reached[0]], 0.03, " front at the slope change", transform=ax.get_xaxis_transform(),
                    fontsize=8, color="0.35")
    ax.axhline(1.0, color="0.7", lw=0.8)
    title = None
    if paper:
        from flowpost.validation.reference import PAPER_N_PARTICLES, paper_value

        peak, when = paper_value("volume_ratio_max"), paper_value("volume_ratio_max_time")
        final = paper_value("volume_ratio_final")
        ax.plot(when.value, peak.value, "*", color="#e67e22", ms=11, mec="k", mew=0.5,
                label=f"paper: max {peak.value:g} at t = {when.value:g} s")
        ax.axhline(final.value, color="#e67e22", ls=":", lw=1.2,
                   label=f"paper: final {final.value:g}")
        top = max(ax.get_ylim()[1], 1.05 * peak.value)
        ax.set_ylim(0.0, top)
        n = int(results.attrs.get("run_n_particles", 0) or 0)
        title = f"the paper's marks: its run of {PAPER_N_PARTICLES:,} bricks"
        if n and n != PAPER_N_PARTICLES:
            title += f"\n(this run: {n:,})"
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, title=title,
              title_fontsize=8, alignment="left")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("relative volume V/V0")
    v0 = float(results.volume[0]) * 1e3
    ax.set_title(f"Envelope volume (alpha = {results.attrs.get('alpha', 0.05):g} m, "
                 f"V0 = {v0:.3g} L)", fontsize=10)
    ax.grid(alpha=0.3)
    return fig


def fig_A1(results, fig=None, time=None):
    """Fig. A1: (a) the x-density at one time with the threshold, (b) the raw x-density in
    (X, t), (c) the smoothed one with the threshold contour (red), X_min(t) and X_max(t) (white)
    and their unsmoothed per-frame values (orange dots).

    Parameters
    ----------
    results : xarray.Dataset
    fig : matplotlib.figure.Figure, optional
    time : float, s, optional
        Time of panel (a) (default the middle frame).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = new_figure(fig, (13.0, 4.5))
    axes = fig.subplots(1, 3)
    if "x_density" not in results:
        for ax in axes:
            no_data(ax, "no x-density (no kept particle)")
        return fig
    d, s = results.x_density, results.x_density_smooth
    x, t = results.x.values, results.time.values
    thr = float(results.attrs.get("threshold", 5.0))
    k = len(t) // 2 if time is None else int(np.abs(t - time).argmin())
    a = axes[0]
    a.bar(x, d.values[k], width=float(results.attrs.get("bin_width", np.diff(x[:2])[0]
                                                        if len(x) > 1 else 0.01)),
          color="#7f8c8d", label="raw")
    a.plot(x, s.values[k], color="#c0392b", lw=1.5, label="smoothed")
    a.axhline(thr, color="k", ls="--", lw=1, label=f"threshold {thr:g}")
    a.set_xlabel("X (m)")
    a.set_ylabel("particles per segment")
    a.set_title(f"(a) x-density at t = {t[k]:.2f} s", fontsize=10, loc="left")
    a.legend(fontsize=8)
    vmax = float(np.nanmax(d.values)) or 1.0
    for ax, data, title in ((axes[1], d.values, "(b) raw x-density"),
                            (axes[2], s.values, "(c) smoothed, X_min(t) and X_max(t)")):
        if len(t) > 1:
            mesh = ax.pcolormesh(x, t, data, shading="nearest", cmap="viridis", vmin=0,
                                 vmax=vmax)
        else:
            mesh = ax.imshow(data, aspect="auto", cmap="viridis", vmin=0, vmax=vmax,
                             extent=(x[0], x[-1], t[0] - 0.5, t[0] + 0.5), origin="lower")
        fig.colorbar(mesh, ax=ax, label="particles per segment")
        ax.set_xlabel("X (m)")
        ax.set_ylabel("time t (s)")
        ax.set_title(title, fontsize=10, loc="left")
    c = axes[2]
    if len(t) > 1 and np.nanmax(s.values) > thr:
        c.contour(x, t, s.values, levels=[thr], colors="r", linewidths=0.8)
    if "x_max_raw" in results:
        # the per-frame values beside the smoothed curves show what the time smoothing did
        c.plot(results.x_min_raw, t, ".", color="#f39c12", ms=2.5, label="per frame")
        c.plot(results.x_max_raw, t, ".", color="#f39c12", ms=2.5)
    c.plot(results.x_min, t, "w-", lw=1.6, label="X_min (tail)")
    c.plot(results.x_max, t, "w--", lw=1.6, label="X_max (front)")
    bw = results.x_density_smooth.attrs.get("lowess_bandwidth")
    if bw is not None and len(bw) == 2:
        c.set_title(f"(c) smoothed (+-{float(bw[0]):.3g} m, +-{float(bw[1]):.3g} s), "
                    "X_min(t), X_max(t)", fontsize=10, loc="left")
    c.legend(fontsize=8, loc="upper left", facecolor="0.3", labelcolor="w")
    return fig
