"""Sect. 6's figures of the flows of several runs (Mollon et al. 2012, Figs. 14-16): the overall
solid fraction against time (Fig. 14), the symmetry-plane maps side by side (Fig. 15) and the
energies and dissipation of each run (Fig. 16).

Each ``fig_1x(results, labels=None, ...)`` takes a list of analyses (:func:`flowpost.analyse`,
one per run), labelled by :func:`flowpost.plots.runs.run_labels`. A run without the data a panel
needs (another code's run: no energies, no dissipation per segment, no maps) gets a panel that
says so.
"""

from __future__ import annotations

import numpy as np

from flowpost.plots._style import new_figure, no_data, substrate_profile
from flowpost.plots.runs import as_analyses, run_labels
from flowpost.slope_flow import FLOW_WINDOW

__all__ = ["fig_14", "fig_15", "fig_16", "FLOW_WINDOW", "nearest_field_times"]

_COLOURS = ("#1f4e79", "#c0392b", "#2ca02c", "#8e44ad", "#e67e22", "#17becf", "#7f7f7f")


def fig_14(results, labels=None, fig=None):
    """Fig. 14: the overall solid fraction of the granular mass (particle volume / envelope
    volume, ``solid_fraction``) against time, one line per run, the paper's time window of the
    flow on the slope (:data:`FLOW_WINDOW`, 0.4-1.8 s) shaded.

    Parameters
    ----------
    results : list of xarray.Dataset
    labels : sequence of str, optional
        One per analysis (default :func:`flowpost.plots.runs.run_labels`).
    fig : matplotlib.figure.Figure, optional

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> t = np.linspace(0, 2, 21)
    >>> runs = [xr.Dataset({"solid_fraction": ("time", 0.55 - k * 0.05 * np.sin(t))},
    ...                    coords={"time": t}) for k in (0, 1)]
    >>> fig = fig_14(runs, labels=["reference", "B"])
    >>> [line.get_label() for line in fig.axes[0].lines]
    ['reference', 'B']
    """
    runs = as_analyses(results)
    names = run_labels(runs, labels)
    fig = new_figure(fig, (9.0, 4.8))
    ax = fig.subplots()
    drawn = 0
    missing = []
    for k, (ds, name) in enumerate(zip(runs, names, strict=True)):
        phi = ds.solid_fraction.values if "solid_fraction" in ds else np.full(1, np.nan)
        if not np.isfinite(phi).any():
            missing.append(name)
            continue
        ax.plot(ds.time.values, phi, color=_COLOURS[k % len(_COLOURS)], lw=1.6, label=name)
        drawn += 1
    if not drawn:
        no_data(ax, "no solid fraction in these analyses (no envelope volume)")
        return fig
    ax.axvspan(*FLOW_WINDOW, color="#f5deb3", alpha=0.5, lw=0, zorder=0,
               label=f"t = {FLOW_WINDOW[0]:g}-{FLOW_WINDOW[1]:g} s: flow on the slope (paper [39])")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("overall solid fraction\n(particle volume / envelope volume)")
    ax.grid(alpha=0.3)
    note = f" (no solid fraction: {', '.join(missing)})" if missing else ""
    ax.set_title("Overall solid fraction of the granular mass" + note, fontsize=10, loc="left")
    ax.legend(fontsize=8)
    return fig


def nearest_field_times(results, times=None, count: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """The map times of a comparison and, for each run, the index of its nearest map.

    Parameters
    ----------
    results : list of xarray.Dataset
    times : sequence of float, s, optional
        Default: the field times of the first analysis that has maps, at most ``count`` of them
        evenly chosen.
    count : int

    Returns
    -------
    times : (T,) ndarray of float, s
    index : (T, R) ndarray of int
        ``field_time`` index of each run nearest each time; -1 for a run without maps.

    Examples
    --------
    >>> import xarray as xr
    >>> a = xr.Dataset(coords={"field_time": [0.0, 0.5, 1.0]})
    >>> b = xr.Dataset(coords={"field_time": [0.1, 0.9]})
    >>> t, k = nearest_field_times([a, b, xr.Dataset()])
    >>> t.tolist(), k.tolist()
    ([0.0, 0.5, 1.0], [[0, 0, -1], [1, 0, -1], [2, 1, -1]])
    """
    runs = as_analyses(results)
    have = [ds.field_time.values if "field_time" in ds.coords and ds.sizes.get("field_time", 0)
            else None for ds in runs]
    if times is None:
        first = next((ft for ft in have if ft is not None), np.zeros(0))
        pick = np.unique(np.round(np.linspace(0, len(first) - 1, count)).astype(int)) \
            if len(first) > count else np.arange(len(first))
        times = first[pick]
    times = np.atleast_1d(np.asarray(times, dtype=np.float64))
    index = np.full((len(times), len(runs)), -1, dtype=np.int64)
    for r, ft in enumerate(have):
        if ft is not None:
            index[:, r] = np.abs(ft[None, :] - times[:, None]).argmin(axis=1)
    return times, index


def fig_15(results, labels=None, times=None, fig=None):
    """Fig. 15: the symmetry-plane maps (velocity magnitude, angular velocity magnitude, solid
    fraction; :data:`flowpost.plots.fields.MAP_FIELDS`) of several runs side by side at the same
    times: one row per time, the columns grouped by field with one column per run in each group.

    Each run shows its map nearest each time (:func:`nearest_field_times`), whose time the
    panel's title gives; each field has one colour scale across the runs (0 to the 99.5th
    percentile of all the maps shown), with one colour bar.

    Parameters
    ----------
    results : list of xarray.Dataset
    labels : sequence of str, optional
    times : sequence of float, s, optional
        Default: the field times of the first analysis with maps, at most 4.
    fig : matplotlib.figure.Figure, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib as mpl
    from matplotlib.ticker import MaxNLocator

    from flowpost.plots.fields import MAP_FIELDS

    runs = as_analyses(results)
    names = run_labels(runs, labels)
    times, index = nearest_field_times(runs, times)
    if not len(times):
        fig = new_figure(fig, (7.0, 3.0))
        no_data(fig.add_subplot(), "no symmetry-plane maps in these analyses (field_times empty)")
        return fig
    with_maps = [r for r in range(len(runs)) if index[0, r] >= 0]
    lo = np.min([[runs[r].map_x.values[0], runs[r].map_y.values[0]] for r in with_maps], axis=0)
    hi = np.max([[runs[r].map_x.values[-1], runs[r].map_y.values[-1]] for r in with_maps], axis=0)
    aspect = float(np.clip((hi[1] - lo[1] + 1e-9) / (hi[0] - lo[0] + 1e-9), 0.15, 2.0))
    n_runs, n_rows = len(runs), len(times)
    n_cols = len(MAP_FIELDS) * n_runs
    panel_w = float(np.clip(16.0 / n_cols, 1.6, 3.4))
    fig = new_figure(fig, (n_cols * panel_w + 0.6,
                           min(n_rows * (panel_w * aspect + 0.55) + 1.8, 24.0)))
    grid = fig.subplots(n_rows, n_cols, squeeze=False)
    for f, (name, scale, label, cmap) in enumerate(MAP_FIELDS):
        shown = [runs[r][name].values[index[t, r]] * scale for t in range(n_rows)
                 for r in with_maps if name in runs[r]]
        finite = np.concatenate([m[np.isfinite(m)] for m in shown]) if shown else np.zeros(0)
        vmax = float(np.percentile(finite, 99.5)) if finite.size else 1.0
        norm = mpl.colors.Normalize(0.0, vmax or 1.0)
        for r, (ds, run_name) in enumerate(zip(runs, names, strict=True)):
            col = f * n_runs + r
            for t in range(n_rows):
                ax = grid[t, col]
                k = index[t, r]
                head = f"{label.split(' (')[0]}\n{run_name}, " if t == 0 else f"{run_name}, "
                if k < 0 or name not in ds:
                    no_data(ax, "no maps in this analysis" if k < 0 else f"no {name}")
                    ax.set_title(f"{head}no maps" if t == 0 else run_name, fontsize=8)
                    continue
                data = ds[name].values[k] * scale
                actual = float(ds.field_time.values[k])
                ax.set_title(f"{head}t = {actual:.2f} s", fontsize=8)
                if not np.isfinite(data).any():
                    no_data(ax, f"no data at t = {actual:.2f} s")
                    continue
                ax.pcolormesh(ds.map_x.values, ds.map_y.values, data, shading="nearest",
                              cmap=cmap, norm=norm)
                substrate_profile(ax, ds, (lo[0], hi[0]))
                ax.set_xlim(lo[0], hi[0])
                ax.set_ylim(lo[1], hi[1])
                ax.set_aspect("equal")
                ax.xaxis.set_major_locator(MaxNLocator(3))
                ax.tick_params(labelsize=6)
                if col == 0:
                    ax.set_ylabel("Y (m)", fontsize=8)
                if t == n_rows - 1:
                    ax.set_xlabel("X (m)", fontsize=8)
        group = list(grid[:, f * n_runs:(f + 1) * n_runs].ravel())
        fig.colorbar(mpl.cm.ScalarMappable(norm, cmap), ax=group, label=label,
                     location="bottom", shrink=0.8, aspect=30)
    fig.suptitle("Maps in the plane of symmetry z = 0 of " + ", ".join(names), fontsize=11)
    return fig


def _same_y(axes) -> None:
    """One vertical range over ``axes``: the union of their data, with a margin."""
    spans = [ax.dataLim.intervaly for ax in axes]
    spans = [v for v in spans if np.all(np.isfinite(v))]
    if not spans:
        return
    lo, hi = min(v[0] for v in spans), max(v[1] for v in spans)
    pad = 0.05 * (hi - lo) if hi > lo else 1.0
    for ax in axes:
        ax.set_ylim(lo - pad, hi + pad)


def fig_16(results, labels=None, fig=None):
    """Fig. 16: the energy transfers of several runs, one column per run: (a) the potential
    energy, the kinetic energies along X, Y, Z and in rotation and the four cumulative
    dissipations (brick-substrate and brick-brick, friction and normal damping) against time;
    (b) the cumulative dissipation by mechanism per X segment at the end of the flow. Each row
    has one vertical scale across the runs (the panels of Fig. 9,
    :func:`flowpost.plots.energy.draw_energies` and
    :func:`~flowpost.plots.energy.draw_segment_dissipation`).

    Parameters
    ----------
    results : list of xarray.Dataset
    labels : sequence of str, optional
    fig : matplotlib.figure.Figure, optional

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> t = np.linspace(0, 1, 5)
    >>> a = xr.Dataset({"potential": ("time", 10 - 10 * t), "kinetic_x": ("time", 5 * t)},
    ...                coords={"time": t})
    >>> fig = fig_16([a, xr.Dataset(coords={"time": t})], labels=["A", "other code"])
    >>> len(fig.axes)
    4
    """
    from flowpost.plots.energy import draw_energies, draw_segment_dissipation, has_energies

    runs = as_analyses(results)
    names = run_labels(runs, labels)
    n = len(runs)
    fig = new_figure(fig, (4.6 * n + 2.6, 8.4))
    grid = fig.subplots(2, n, squeeze=False)
    with_energy = [k for k in range(n) if has_energies(runs[k])]
    with_segments = [k for k in range(n) if "segment_dissipation" in runs[k]]
    for k, (ds, name) in enumerate(zip(runs, names, strict=True)):
        # one legend per row, on its last panel with data
        draw_energies(grid[0, k], ds, paper=False, legend=with_energy[-1:] == [k],
                      title=f"(a) {name}: energies")
        draw_segment_dissipation(grid[1, k], ds, legend=with_segments[-1:] == [k],
                                 title=f"(b) {name}: dissipation per X segment, at the end")
    _same_y([grid[0, k] for k in with_energy])
    segs = [grid[1, k] for k in with_segments]
    if segs:
        top = max(ax.dataLim.y1 for ax in segs)
        lo = min(ax.get_xlim()[0] for ax in segs)
        hi = max(ax.get_xlim()[1] for ax in segs)
        for ax in segs:
            ax.set_ylim(0.0, 1.05 * top if top > 0 else 1.0)
            ax.set_xlim(lo, hi)
    fig.suptitle("Energy transfers of " + ", ".join(names), fontsize=11)
    return fig
