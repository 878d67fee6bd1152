"""Fig. 8: symmetry-plane maps of speed, angular speed and solid fraction at several times, each
time cropped to the flow."""

from __future__ import annotations

import numpy as np
from matplotlib.ticker import MaxNLocator

from flowpost.plots._style import new_figure, no_data, substrate_profile

__all__ = ["fig_8", "MAP_FIELDS", "flow_box"]

MAP_FIELDS = (("speed", 1.0, "velocity magnitude (m/s)", "viridis"),
              ("angular_speed", 1.0, "angular velocity (rad/s)", "magma"),
              ("particle_solid_fraction", 1.0, "solid fraction (fraction of 1)", "cividis"))
"""The symmetry-plane maps: (variable, factor to the unit shown, label with the unit, colour map).
The units are the analysis' own (SI: rad/s, fractions of 1), as in every output of flowpost; the
paper's Fig. 8 shows degree/s (1 rad/s = 57.3 degree/s) and % (0.55 = 55 %)."""

#: the widest and the tallest a panel may be drawn, height / width (the crop's own aspect between)
_ASPECT_RANGE = (0.22, 1.1)


def flow_box(results, k: int, names=None) -> tuple[float, float, float, float] | None:
    """``(x0, x1, y0, y1)``, m: the cells of map ``k`` that hold a value of any of the maps
    ``names`` (default those of :data:`MAP_FIELDS`), widened down to the substrate below them
    (so that the slope line shows under the flow) and by a margin; None when no cell holds one.

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> gx, gy = np.arange(0.0, 1.0, 0.01), np.arange(0.0, 0.5, 0.01)
    >>> m = np.full((1, len(gy), len(gx)), np.nan)
    >>> m[0, 10:13, 40:60] = 1.0                      # y 0.10-0.12, x 0.40-0.59
    >>> ds = xr.Dataset({"speed": (("field_time", "map_y", "map_x"), m)},
    ...                 coords={"map_x": gx, "map_y": gy}, attrs={"slope_angle_deg": 45.0})
    >>> [round(v, 3) for v in flow_box(ds, 0)]        # down to the plane y = 0, 0.02 m margin
    [0.375, 0.615, -0.02, 0.145]
    """
    from flowpost.deposit import substrate_height

    names = [f[0] for f in MAP_FIELDS] if names is None else list(names)
    gx, gy = results.map_x.values, results.map_y.values
    filled = np.zeros((len(gy), len(gx)), bool)
    for name in names:
        if name in results:
            filled |= np.isfinite(results[name].values[k])
    if not filled.any():
        return None
    dx = float(np.median(np.diff(gx))) if len(gx) > 1 else 0.01
    dy = float(np.median(np.diff(gy))) if len(gy) > 1 else dx
    cols, rows = np.flatnonzero(filled.any(axis=0)), np.flatnonzero(filled.any(axis=1))
    x0, x1 = gx[cols[0]] - dx / 2, gx[cols[-1]] + dx / 2
    y0, y1 = gy[rows[0]] - dy / 2, gy[rows[-1]] + dy / 2
    theta = float(results.attrs.get("slope_angle_deg", np.nan))
    if np.isfinite(theta):
        # the substrate falls along +X: its lowest point under the flow is below its front
        floor = substrate_height([x1], theta, float(results.attrs.get("transition_x", 0.0)))[0]
        y0 = min(y0, float(floor))
    margin = max(2 * dx, 0.04 * max(x1 - x0, y1 - y0))
    return float(x0 - margin), float(x1 + margin), float(y0 - margin), float(y1 + margin)


def _widened(box, ratio: float) -> tuple[float, float, float, float]:
    """``box`` (x0, x1, y0, y1) widened about its centre along X or Y to height / width =
    ``ratio``."""
    x0, x1, y0, y1 = box
    w, h = x1 - x0, y1 - y0
    if h < ratio * w:
        grow = (ratio * w - h) / 2
        return x0, x1, y0 - grow, y1 + grow
    grow = (h / ratio - w) / 2
    return x0 - grow, x1 + grow, y0, y1


def fig_8(results, fig=None):
    """Fig. 8: maps on the plane z = 0 of the velocity magnitude (m/s), the angular velocity
    magnitude (rad/s) and the solid fraction (a fraction of 1) at the analysis' field times; one
    row per time, one colour scale per column.

    Each row is cropped to the flow at its time (:func:`flow_box`: the cells with a value, down
    to the substrate line below them) and drawn to scale (equal X and Y scales), so that a
    flowing layer a few centimetres thick is not lost in a panel sized for the whole path; the
    rows' heights follow their crops.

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
    boxes = [flow_box(results, k) or (gx[0], gx[-1], gy[0], gy[-1]) for k in range(n)]
    ratios = [float(np.clip((b[3] - b[2]) / max(b[1] - b[0], 1e-9), *_ASPECT_RANGE))
              for b in boxes]
    # a crop flatter or taller than its panel may be is widened about its centre to the panel
    boxes = [_widened(b, r) for b, r in zip(boxes, ratios, strict=True)]
    # panels 3.6 in wide, narrower when the rows would not fit in 22 in; the figure as tall as
    # the panels at that width, their tick labels, the titles and the colour bars
    per_row, extra = 0.4, 1.6
    width = float(np.clip((22.0 - extra - per_row * n) / sum(ratios), 1.8, 3.6))
    fig = new_figure(fig, (3 * width + 1.2, sum(ratios) * width + per_row * n + extra))
    # the colour bars in a row of their own: the layout then makes room for their labels
    grid = fig.add_gridspec(n + 1, 3, height_ratios=[*ratios, 0.07])
    axes = np.array([[fig.add_subplot(grid[k, f]) for f in range(3)] for k in range(n)])
    bars = [fig.add_subplot(grid[n, f]) for f in range(3)]

    for field, (name, scale, label, cmap) in enumerate(MAP_FIELDS):
        data = results[name].values * scale if name in results else np.full((n, 1, 1), np.nan)
        finite = data[np.isfinite(data)]
        vmax = float(np.percentile(finite, 99.5)) if finite.size else 1.0
        mesh = None
        for k in range(n):
            ax = axes[k, field]
            if field == 0:
                ax.set_ylabel(f"t = {times[k]:.2f} s\nY (m)")
            if not np.isfinite(data[k]).any():
                no_data(ax, "no data")
                continue
            x0, x1, y0, y1 = boxes[k]
            mesh = ax.pcolormesh(gx, gy, data[k], shading="nearest", cmap=cmap, vmin=0.0,
                                 vmax=vmax or 1.0)
            substrate_profile(ax, results, (x0, x1))
            ax.set_xlim(x0, x1)
            ax.set_ylim(y0, y1)
            ax.set_aspect("equal", adjustable="box")          # to scale
            ax.xaxis.set_major_locator(MaxNLocator(4))
            ax.yaxis.set_major_locator(MaxNLocator(4))
            ax.tick_params(labelsize=8)
            if k == n - 1:
                ax.set_xlabel("X (m)")
        axes[0, field].set_title(label, fontsize=10)
        if mesh is not None:
            fig.colorbar(mesh, cax=bars[field], label=label, orientation="horizontal")
        else:
            bars[field].set_axis_off()
    return fig
