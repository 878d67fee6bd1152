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
    plane y = 0 beyond (docs/architecture.md, "Frame of reference and units")."""
    theta = float(results.attrs.get("slope_angle_deg", np.nan))
    xt = float(results.attrs.get("transition_x", 0.0))
    lo, hi = x_range
    xs = np.array([lo, min(max(xt, lo), hi), hi])
    ys = substrate_height(xs, theta if np.isfinite(theta) else None, xt)
    ax.plot(xs, ys, color="0.25", lw=1.2, zorder=0, label="substrate")


def plan_ranges(points, results, extra=None) -> tuple[tuple, tuple, tuple]:
    """The X, Z and Y ranges (m) of a top view (X, Z) and a side view (X, Y) of ``points``
    ((P, 3) m) and of the ``extra`` points ((Q, 3), NaN where a view lacks a coordinate: a
    measured contour), with a margin; the side view's Y range holds the substrate line under the
    X range too (:func:`substrate_profile`)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if extra is not None:
        pts = np.concatenate([pts, np.asarray(extra, dtype=np.float64).reshape(-1, 3)])
    lo, hi = np.nanmin(pts, axis=0), np.nanmax(pts, axis=0)
    pad = 0.05 * float(np.nanmax(hi - lo)) + 0.005
    x = (float(lo[0] - pad), float(hi[0] + pad))
    z = (float(lo[2] - pad), float(hi[2] + pad))
    theta = float(results.attrs.get("slope_angle_deg", np.nan))
    ys = [lo[1], hi[1]]
    if np.isfinite(theta):
        ys += list(substrate_height(list(x), theta, float(results.attrs.get("transition_x", 0.0))))
    y = (float(min(ys) - pad), float(max(ys) + pad))
    return x, z, y


def plan_views(fig, points, results, width: float = 10.0, extra_width: float = 0.0, extra=None,
               grid=None):
    """A top view (X, Z) above a side view (X, Y), both to scale (equal X and Y scales) with the
    same X range, sized to :func:`plan_ranges` of ``points`` ((P, 3) m) and ``extra``. With
    ``grid``, a (2, 1) part of a GridSpec, the views are drawn there in ``fig``; else in a new
    figure (or ``fig`` cleared) ``width + extra_width`` inches wide. Returns
    ``(fig, top_ax, side_ax)``."""
    x, z, y = plan_ranges(points, results, extra)
    span = x[1] - x[0]
    # each row as tall as its view at the column's width: both views then fill the width
    ratios = (max(z[1] - z[0], 0.12 * span), max(y[1] - y[0], 0.12 * span))
    if grid is None:
        height = float(np.clip(width * sum(ratios) / span + 1.4, 3.5, 9.0))
        # views that would be taller than 9 in at this width: a narrower figure, not margins
        width = min(width, (height - 1.4) * span / sum(ratios) + 1.0)
        fig = new_figure(fig, (width + extra_width, height))
        top, side = fig.subplots(2, 1, gridspec_kw={"height_ratios": ratios})
    else:
        sub = grid.subgridspec(2, 1, height_ratios=ratios)
        top, side = fig.add_subplot(sub[0]), fig.add_subplot(sub[1])
    for ax, (lo, hi) in ((top, z), (side, y)):
        ax.set_xlim(*x)
        ax.set_ylim(lo, hi)
        ax.set_aspect("equal", adjustable="box")
    return fig, top, side
