"""Fig. 8: symmetry-plane maps of speed, angular speed and solid fraction at several times."""

from __future__ import annotations

import numpy as np
from matplotlib.ticker import MaxNLocator

from flowpost.plots._style import new_figure, no_data, substrate_profile

__all__ = ["fig_8", "MAP_FIELDS"]

MAP_FIELDS = (("speed", 1.0, "velocity magnitude (m/s)", "viridis"),
           ("angular_speed", 180.0 / np.pi, "angular velocity (deg/s)", "magma"),
           ("particle_solid_fraction", 100.0, "solid fraction (%)", "cividis"))
"""The symmetry-plane maps: (variable, factor to the unit shown, label with the unit, colour map)."""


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
    # a wide domain: one row per time, one column per field; a tall one: transposed
    wide = aspect <= 1.0
    panel_w = 4.0 if wide else float(np.clip(3.2 / aspect, 1.4, 3.2))
    panel_h = float(np.clip(panel_w * aspect, 1.0, 4.0)) if wide else 3.2
    n_rows, n_cols = (n, 3) if wide else (3, n)
    fig = new_figure(fig, (n_cols * panel_w + 2.2, min(n_rows * (panel_h + 0.45) + 1.6, 24.0)))
    grid = np.atleast_2d(fig.subplots(n_rows, n_cols, sharex=True, sharey=True, squeeze=False))

    def panel(k, field):
        return grid[k, field] if wide else grid[field, k]

    for field, (name, scale, label, cmap) in enumerate(MAP_FIELDS):
        data = results[name].values * scale if name in results else np.full((n, 1, 1), np.nan)
        finite = data[np.isfinite(data)]
        vmax = float(np.percentile(finite, 99.5)) if finite.size else 1.0
        mesh = None
        for k in range(n):
            ax = panel(k, field)
            if not np.isfinite(data[k]).any():
                no_data(ax, "no data")
                continue
            mesh = ax.pcolormesh(gx, gy, data[k], shading="nearest", cmap=cmap, vmin=0.0,
                                 vmax=vmax or 1.0)
            substrate_profile(ax, results, (gx[0], gx[-1]))
            ax.set_xlim(gx[0], gx[-1])
            ax.set_ylim(gy[0], gy[-1])
            ax.set_aspect("equal")
            ax.xaxis.set_major_locator(MaxNLocator(4))
            first_col = (field == 0) if wide else (k == 0)
            last_row = (k == n - 1) if wide else (field == 2)
            if wide and first_col:
                ax.set_ylabel(f"t = {times[k]:.2f} s\nY (m)")
            elif first_col:
                ax.set_ylabel("Y (m)")
            if not wide and field == 0:
                ax.set_title(f"t = {times[k]:.2f} s", fontsize=10)
            if last_row:
                ax.set_xlabel("X (m)")
        if wide:
            panel(0, field).set_title(label, fontsize=10)
        if mesh is not None:
            axes = grid[:, field] if wide else grid[field, :]
            fig.colorbar(mesh, ax=list(axes), label=label, location="bottom" if wide else "right",
                         shrink=0.8, aspect=30 if wide else 15)
    return fig
