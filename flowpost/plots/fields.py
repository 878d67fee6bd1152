"""Fig. 8: symmetry-plane maps of speed, angular speed and solid fraction at several times."""

from __future__ import annotations

import numpy as np

from flowpost.plots._style import new_figure, no_data, substrate_profile

__all__ = ["fig_8"]

_PANELS = (("speed", 1.0, "velocity magnitude (m/s)", "viridis"),
           ("angular_speed", 180.0 / np.pi, "angular velocity (deg/s)", "magma"),
           ("particle_solid_fraction", 100.0, "solid fraction (%)", "cividis"))


def fig_8(results, fig=None):
    """Fig. 8: maps on the plane z = 0 of the velocity magnitude (m/s), the angular velocity
    magnitude (deg/s) and the solid fraction (%) at the analysis' field times; one row per time,
    one colour scale per column.

    Parameters
    ----------
    results : xarray.Dataset
    fig : matplotlib.figure.Figure, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    if "field_time" not in results or results.sizes.get("field_time", 0) == 0:
        fig = new_figure(fig, (6.0, 3.0))
        no_data(fig.add_subplot(), "no symmetry-plane maps in this analysis (field_times empty)")
        return fig
    times = results.field_time.values
    gx, gy = results.map_x.values, results.map_y.values
    n = len(times)
    aspect = (gy[-1] - gy[0] + 1e-9) / (gx[-1] - gx[0] + 1e-9)
    fig = new_figure(fig, (13.0, min(2.0 + n * 4.2 * aspect + 0.4 * n, 22.0)))
    axes = np.atleast_2d(fig.subplots(n, 3, sharex=True, sharey=True, squeeze=False))
    for col, (name, scale, label, cmap) in enumerate(_PANELS):
        data = results[name].values * scale if name in results else np.full((n, 1, 1), np.nan)
        finite = data[np.isfinite(data)]
        vmin = 0.0
        vmax = float(np.percentile(finite, 99.5)) if finite.size else 1.0
        if name == "particle_solid_fraction":
            vmax = max(vmax, 1e-9)
        mesh = None
        for row in range(n):
            ax = axes[row, col]
            if not np.isfinite(data[row]).any():
                no_data(ax, "no data")
                continue
            mesh = ax.pcolormesh(gx, gy, data[row], shading="nearest", cmap=cmap, vmin=vmin,
                                 vmax=vmax or 1.0)
            substrate_profile(ax, results, (gx[0], gx[-1]))
            ax.set_xlim(gx[0], gx[-1])
            ax.set_ylim(gy[0], gy[-1])
            ax.set_aspect("equal")
            if col == 0:
                ax.set_ylabel(f"t = {times[row]:.2f} s\nY (m)")
            if row == n - 1:
                ax.set_xlabel("X (m)")
        axes[0, col].set_title(label, fontsize=10)
        if mesh is not None:
            fig.colorbar(mesh, ax=axes[:, col], label=label, location="bottom", shrink=0.8,
                         aspect=30)
    return fig
