"""Shared look of the figures: sizes, labels, colours, and the "no data" panel."""

from __future__ import annotations

import numpy as np

from flowpost.deposit import substrate_height
from flowpost.energy import MECHANISM_LABELS

#: the dissipation mechanisms, in the order of the figures
MECHANISMS = tuple(MECHANISM_LABELS)
MECHANISM_COLOURS = {"bs_tangential": "#1f77b4", "bs_normal": "#9ecae1",
                     "bb_tangential": "#d62728", "bb_normal": "#fc9272"}
KINETIC_LABELS = {"kinetic_x": "kinetic X", "kinetic_y": "kinetic Y", "kinetic_z": "kinetic Z",
                  "kinetic_rotation": "kinetic rotation"}
DPI = 150


def new_figure(fig=None, figsize=(8.0, 5.0)):
    """``fig`` cleared, or a new Figure (without pyplot's global state, so that it is garbage
    collected and works without a display)."""
    from matplotlib.figure import Figure

    if fig is None:
        return Figure(figsize=figsize, layout="constrained")
    fig.clear()
    return fig


def no_data(ax, text: str) -> None:
    """Write ``text`` in an otherwise empty panel (a figure whose data the run lacks)."""
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=11,
            wrap=True, color="0.3")
    ax.set_xticks([])
    ax.set_yticks([])


def substrate_profile(ax, results, x_range) -> None:
    """The substrate in the symmetry plane: the slope y = (x_t - x) tan(theta) for x < x_t, the
    plane y = 0 beyond (DESIGN.md §3)."""
    theta = float(results.attrs.get("slope_angle_deg", np.nan))
    xt = float(results.attrs.get("transition_x", 0.0))
    lo, hi = x_range
    xs = np.array([lo, min(max(xt, lo), hi), hi])
    ys = substrate_height(xs, theta if np.isfinite(theta) else None, xt)
    ax.plot(xs, ys, color="0.25", lw=1.2, zorder=0, label="substrate")


def plan_views(fig, points, width: float = 10.0, extra_width: float = 0.0):
    """A top view (X, Z) above a side view (X, Y), to scale, sized to the extents of ``points``
    ((P, 3) m). Returns ``(fig, top_ax, side_ax)``."""
    span = np.ptp(points, axis=0) + 0.02
    ratios = (max(span[2], 0.15 * span[0]), max(span[1], 0.15 * span[0]))
    height = float(np.clip(width * sum(ratios) / span[0] + 1.2, 3.5, 9.0))
    fig = new_figure(fig, (width + extra_width, height))
    top, side = fig.subplots(2, 1, gridspec_kw={"height_ratios": ratios})
    return fig, top, side


def to_scale(ax, x_range) -> None:
    """Equal scales on both axes, the limits widened around the data and ``x_range`` to fill the
    panel."""
    y = ax.dataLim.y0
    ax.update_datalim([[x_range[0], y], [x_range[1], y]])
    ax.autoscale_view()
    ax.set_aspect("equal", adjustable="datalim")
