"""Fig. 9: energy transfers over time and the dissipation per X segment."""

from __future__ import annotations

import numpy as np

from flowpost.energy import MECHANISM_LABELS
from flowpost.plots._style import (
    KINETIC_LABELS,
    MECHANISM_COLOURS,
    MECHANISMS,
    new_figure,
    no_data,
)

__all__ = ["fig_9", "draw_energies", "draw_segment_dissipation", "has_energies"]


def _paper_shares(ax, results) -> None:
    """The paper's dissipation shares (Sect. 4.2, Fig. 9a) beside ours, as a text box; a share
    of collisions above the paper's bound is flagged (a red box and a note)."""
    from flowpost.validation.reference import paper_value

    lines = ["shares of the energy dissipated", "(fractions of 1): paper / this run"]
    above = False
    for key, label in (("share_bs_tangential", "BS friction"), ("share_bb_tangential", "BB friction"),
                       ("share_collisions", "collisions (BS + BB normal)")):
        ref = paper_value(key)
        if key == "share_collisions":
            parts = [results[k] for k in ("share_bs_normal", "share_bb_normal") if k in results]
            ours = float(sum(parts)) if len(parts) == 2 else np.nan
            paper = f"<= {ref.value:.3f}"
            above = bool(np.isfinite(ours) and ours > ref.value)
        else:
            ours = float(results[key]) if key in results else np.nan
            paper = f"{ref.value:.3f}"
        mine = f"{ours:.3f}" if np.isfinite(ours) else "n/a"
        lines.append(f"{label}: {paper} / {mine}")
    if above:
        lines.append("collisions ABOVE the paper's bound")
    colour = "#c0392b" if above else "#e67e22"
    ax.text(1.01, 0.0, "\n".join(lines), transform=ax.transAxes, ha="left", va="bottom",
            fontsize=7, color="#a00000" if above else "k",
            bbox={"boxstyle": "round", "fc": "white", "ec": colour, "alpha": 0.9,
                  "lw": 1.6 if above else 1.0})


def fig_9(results, fig=None, paper: bool = True):
    """Fig. 9: (a) potential energy (m g Y, zero at Y = 0: the horizontal plane), kinetic
    energies (X, Y, Z, rotation) and the four cumulative dissipations over time; (b) cumulative
    dissipation per X segment by mechanism at the end, over the segments that hold 1 % of the
    largest one's or more (what lies beyond is said in the panel).

    A run without energies gets panels that say so; one without dissipation (energies recomputed
    from the velocities) shows the potential and kinetic energies only.

    Parameters
    ----------
    results : xarray.Dataset
        From :func:`flowpost.analyse`.
    fig : matplotlib.figure.Figure, optional
    paper : bool
        Show the paper's dissipation shares (Sect. 4.2: brick-substrate friction 0.662,
        brick-brick friction 0.242, collisions at most 0.096; fractions of the energy
        dissipated) beside this run's in panel (a), a share of collisions above that bound
        flagged in red.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> t = np.linspace(0, 1, 5)
    >>> ds = xr.Dataset({"potential": ("time", 10 - 10 * t), "kinetic_x": ("time", 5 * t),
    ...                  "dissipated_bs_tangential": ("time", 5 * t)}, coords={"time": t},
    ...                 attrs={"energy_source": "file"})
    >>> fig = fig_9(ds)   # panel (b) says the run has no dissipation per segment
    >>> len(fig.axes), len(fig.axes[0].lines)
    (2, 3)
    """
    fig = new_figure(fig, (14.0, 4.8))
    a, b = fig.subplots(1, 2, gridspec_kw={"width_ratios": (1.0, 0.9)})
    draw_energies(a, results, paper=paper)
    draw_segment_dissipation(b, results)
    return fig


_KINETIC_STYLES = {"kinetic_x": "-", "kinetic_y": "--", "kinetic_z": ":", "kinetic_rotation": "-."}


def has_energies(results) -> bool:
    """Whether an analysis has energies to draw (the potential or a kinetic energy)."""
    return "potential" in results or "kinetic_x" in results


def draw_energies(ax, results, paper: bool = False, legend: bool = True,
                  title: str = "(a) energies") -> None:
    """Panel (a) of Fig. 9 on ``ax``: the potential energy, the kinetic energies (X, Y, Z,
    rotation), the four cumulative dissipations and the elastic energy against time, J; a
    :func:`no_data` panel for a run without energies.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    results : xarray.Dataset
        From :func:`flowpost.analyse`.
    paper : bool
        The paper's dissipation shares beside this run's, in a box right of the panel.
    legend : bool
        A legend right of the panel.
    title : str
        The panel's title (a note follows when the energies were recomputed).
    """
    t = results.time.values
    if not has_energies(results):
        no_data(ax, "this run file has no energies\n(and no velocities to recompute them)")
        return
    if "potential" in results:
        ax.plot(t, results.potential, color="k", lw=2,
                label="potential m g Y\n(zero at Y = 0, the horizontal plane)")
    for name, label in KINETIC_LABELS.items():
        if name in results and np.isfinite(results[name].values).any():
            ax.plot(t, results[name], _KINETIC_STYLES[name], color="#2ca02c", lw=1.5,
                    label=label)
    for m in MECHANISMS:
        name = f"dissipated_{m}"
        if name in results:
            ax.plot(t, results[name], color=MECHANISM_COLOURS[m], lw=1.5,
                    label=f"dissipated: {MECHANISM_LABELS[m]}")
    if "elastic" in results and float(np.abs(results.elastic).max()) > 0:
        ax.plot(t, results.elastic, color="0.6", lw=1, label="elastic")
    source = results.attrs.get("energy_source", "none")
    note = {"file": "", "recomputed": " (recomputed from velocities; no dissipation "
                                      "recorded)"}.get(source, "")
    if paper and any(str(name).startswith("dissipated_") for name in results.data_vars):
        _paper_shares(ax, results)
    ax.set_title(title + note, fontsize=10, loc="left")
    if legend:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("energy (J)")
    ax.grid(alpha=0.3)


def draw_segment_dissipation(ax, results, legend: bool = True,
                             title: str = "(b) dissipation per X segment, end of the flow") -> None:
    """Panel (b) of Fig. 9 on ``ax``: the cumulative dissipation by mechanism in each X segment
    at the end of the flow, stacked bars, J; a :func:`no_data` panel for a run without it.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    results : xarray.Dataset
        From :func:`flowpost.analyse` (``segment_dissipation``, ``segment_edge``).
    legend : bool
    title : str
    """
    if "segment_dissipation" not in results:
        no_data(ax, "no dissipation per segment in this run file")
        return
    seg = results.segment_dissipation
    edges = results.segment_edge.values
    widths = np.diff(edges)
    left = edges[:-1]
    bottom = np.zeros(len(left))
    mechs = [str(m) for m in seg.mechanism.values]
    for m in MECHANISMS:
        if m not in mechs:
            continue
        val = seg.sel(mechanism=m).values
        ax.bar(left, val, width=widths, bottom=bottom, align="edge",
               color=MECHANISM_COLOURS[m], edgecolor="white", lw=0.3,
               label=MECHANISM_LABELS[m])
        bottom = bottom + val
    # the axis spans the segments where something happens: 1 % of the largest segment's
    # dissipation or more; what lies beyond is said
    used = np.flatnonzero(bottom >= 0.01 * bottom.max()) if bottom.max() > 0 else []
    if len(used):
        first, last = used[0], used[-1]
        ax.set_xlim(edges[first] - widths[first], edges[last + 1] + widths[last])
        outside = 1.0 - bottom[first:last + 1].sum() / bottom.sum()
        if outside > 0:
            ax.text(0.99, 0.98, f"{100 * outside:.2g} % of the dissipation lies in segments\n"
                    "outside this range (each < 1 % of the largest)", transform=ax.transAxes,
                    ha="right", va="top", fontsize=7, color="0.35")
    ax.axvline(float(results.attrs.get("transition_x", 0.0)), color="0.4", ls="--", lw=1)
    ax.set_xlabel(f"X (m), segments of {float(np.median(widths)):.2g} m")
    ax.set_ylabel("cumulative dissipation (J)")
    ax.set_title(title, fontsize=10, loc="left")
    if legend:
        ax.legend(fontsize=7)
    ax.grid(alpha=0.3, axis="y")
