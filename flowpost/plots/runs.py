"""Sect. 6's figures of the particles, the deposits and the substrate of several runs (Mollon et
al. 2012, Figs. 11-13): the macro-roughness and side views of a flow (Fig. 11), the final
deposit envelopes side by side (Fig. 12) and the release's layering in the deposit (Fig. 13).

Each ``fig_1x(results, ...)`` takes a list of analyses (:func:`flowpost.analyse`, one per run)
and draws them side by side, labelled by :func:`run_labels`. Figures 11 and 13 also read the run
files the analyses record (or take open runs). A run without the data a panel needs gets a panel
that says so. The figures of the flows (Figs. 14-16) are in :mod:`flowpost.plots.flows`.

The side views of the particles are drawn by :mod:`flowpost.plots.side_view`.
"""

from __future__ import annotations

import contextlib
import math
import pathlib
import tomllib

import numpy as np

from flowpost.plots._style import new_figure, no_data, substrate_profile
from flowpost.plots.side_view import (
    draw_side_view,
    frame_limits,
    particle_frame_span,
    side_extent,
    substrate_lines,
)

__all__ = ["fig_11", "fig_12", "fig_13", "run_labels", "as_analyses", "draw_side_view",
           "particle_frame_span", "layer_greys"]


def as_analyses(results) -> list:
    """``results`` as a list of analyses (one Dataset is a list of one); refuses an empty one."""
    import xarray as xr

    runs = [results] if isinstance(results, xr.Dataset) else list(results)
    if not runs:
        raise ValueError("results is empty; expected one or more analyses")
    for k, ds in enumerate(runs):
        if not isinstance(ds, xr.Dataset):
            raise ValueError(f"results[{k}] is a {type(ds).__name__}; expected an analysis (the "
                             "xarray.Dataset of flowpost.analyse)")
    return runs


def _scenario_name(ds):
    text = str(ds.attrs.get("scenario", "") or "")
    if not text.strip():
        return None
    try:
        name = tomllib.loads(text).get("name")
    except tomllib.TOMLDecodeError:
        return None
    return str(name) if name not in (None, "") else None


def run_labels(results, labels=None) -> list[str]:
    """The label of each analysis in a comparison figure.

    ``labels`` if given (one per analysis), else each run's scenario ``name`` (the TOML in
    ``attrs["scenario"]``), else the stem of its run file (``attrs["run_path"]``), else
    ``run k``. Labels that repeat get their run file's stem, or their position, added.

    Examples
    --------
    >>> import xarray as xr
    >>> a = xr.Dataset(attrs={"scenario": 'name = "case-A"', "run_path": "/r/a.h5"})
    >>> b = xr.Dataset(attrs={"scenario": "", "run_path": "/r/b.h5"})
    >>> run_labels([a, b]), run_labels([a, a])
    (['case-A', 'b'], ['case-A (1)', 'case-A (2)'])
    """
    runs = as_analyses(results)
    if labels is not None:
        labels = [str(v) for v in labels]
        if len(labels) != len(runs):
            raise ValueError(f"labels has {len(labels)} names for {len(runs)} analyses; expected "
                             "one per analysis")
        return labels
    stems = [pathlib.Path(str(ds.attrs["run_path"])).stem if ds.attrs.get("run_path") else None
             for ds in runs]
    out = [_scenario_name(ds) or stem or f"run {k + 1}"
           for k, (ds, stem) in enumerate(zip(runs, stems, strict=True))]
    base = list(out)
    for name in set(base):
        same = [k for k, b in enumerate(base) if b == name]
        if len(same) < 2:
            continue
        tags = [stems[k] for k in same]
        by_stem = all(tags) and len(set(tags)) == len(tags) and name not in tags
        for k in same:
            out[k] = f"{name} ({stems[k] if by_stem else k + 1})"
    return out


@contextlib.contextmanager
def _runs_of(results, runs):
    """The run of each analysis: ``runs[k]`` when given (not None), else the file its attrs
    record (opened here and closed on exit)."""
    from flowpost.plots.envelope import open_results_run

    runs = [None] * len(results) if runs is None else list(runs)
    if len(runs) != len(results):
        raise ValueError(f"runs has {len(runs)} runs for {len(results)} analyses; expected one "
                         "per analysis (None: the run file the analysis records)")
    opened = []
    try:
        out = []
        for ds, run in zip(results, runs, strict=True):
            run, mine = open_results_run(ds, run)
            if mine:
                opened.append(run)
            out.append(run)
        yield out
    finally:
        for run in opened:
            run.close()



# -- Fig. 11 -------------------------------------------------------------------------------------


def _relief_panel(ax, results, relief) -> None:
    """Fig. 11a: the relief in slope coordinates, zoomed on about three wavelengths, with its
    amplitude and wavelength as dimension arrows."""
    s, h, amp, lam = relief.s, relief.h, relief.amplitude, relief.wavelength
    mid = float(np.median(s))
    span = 3.0 * lam if np.isfinite(lam) else float(np.ptp(s))
    lo, hi = (mid - span / 2, mid + span / 2) if np.isfinite(lam) else (s.min(), s.max())
    win = (s >= lo) & (s <= hi)
    ss, hh = s[win], h[win]
    base = min(0.0, float(hh.min())) - 0.25 * amp
    ax.fill_between(ss, base, hh, color="0.8", lw=0)
    ax.plot(ss, hh, color="0.2", lw=1.2, label="substrate (section at z = 0)")
    ax.axhline(0.0, color="0.5", ls="--", lw=0.8, label="mean slope plane")
    arrow = {"arrowstyle": "<->", "color": "#c0392b", "lw": 1.0, "shrinkA": 0, "shrinkB": 0}
    top, bottom = float(h.max()), float(h.min())
    text = f"amplitude {1e3 * amp:.3g} mm (peak to trough)"
    if np.isfinite(lam):
        text += f"\nwavelength {1e3 * lam:.3g} mm"
        first = (ss >= mid - lam) & (ss <= mid)
        p1 = float(ss[first][np.argmax(hh[first])]) if first.any() else mid - lam / 2
        p2 = p1 + lam
        level = top + 0.3 * amp
        ax.annotate("", xy=(p2, level), xytext=(p1, level), arrowprops=arrow)
        for p in (p1, p2):
            ax.plot([p, p], [top, level + 0.1 * amp], color="#c0392b", lw=0.5)
        ax.text((p1 + p2) / 2, level + 0.05 * amp, f"{1e3 * lam:.3g} mm", ha="center",
                va="bottom", fontsize=8, color="#c0392b")
        between = (ss > p1) & (ss < p2)
        trough = float(ss[between][np.argmin(hh[between])]) if between.any() else p1 + lam / 2
    else:
        trough = float(ss[np.argmin(hh)])
    ax.annotate("", xy=(trough, top), xytext=(trough, bottom), arrowprops=arrow)
    ax.plot([trough - 0.1 * (hi - lo), trough + 0.02 * (hi - lo)], [top, top], color="#c0392b",
            lw=0.5)
    ax.text(trough + 0.01 * (hi - lo), (top + bottom) / 2, f" {1e3 * amp:.3g} mm", ha="left",
            va="center", fontsize=8, color="#c0392b")
    ax.set_xlim(lo, hi)
    ax.set_ylim(base, top + 0.6 * amp)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("distance along the slope s (m), downslope, 0 at the break in slope")
    ax.set_ylabel("height above the\nmean slope plane (m)")
    theta = float(results.attrs.get("slope_angle_deg", np.nan))
    slope = f"{theta:g} deg slope" if np.isfinite(theta) else "substrate"
    ax.set_title(f"(a) macro-roughness of the {slope} in the plane z = 0: {text}".replace(
        "\n", ", "), fontsize=10, loc="left")
    ax.legend(fontsize=7, loc="lower right")


def fig_11(results, run=None, times=None, fig=None, labels=None):
    """Fig. 11: (a) the substrate's relief in the plane of symmetry with the amplitude (peak to
    trough) and wavelength of its undulations (:func:`flowpost.substrate.substrate_relief`), or
    the planar slope; (b) side views of the flow at several times, the particles coloured by
    speed. One run: the first analysis of ``results``.

    Parameters
    ----------
    results : xarray.Dataset or list of xarray.Dataset
        Analyses (:func:`flowpost.analyse`); only the first is drawn.
    run : flowpost.io.Run, optional
        Its run (default: the file its attrs record).
    times : sequence of float, s, optional
        Times of the side views (each the nearest frame with particles); default 6 frames evenly
        spaced from the first frame with particles to the last.
    fig : matplotlib.figure.Figure, optional
    labels : sequence of str, optional
        Labels of the analyses (the first names the run; default :func:`run_labels`).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib as mpl

    from flowpost.analysis.pipeline import default_field_frames
    from flowpost.plots.envelope import open_results_run
    from flowpost.substrate import run_substrate_relief

    analyses = as_analyses(results)
    ds, label = analyses[0], run_labels(analyses, labels)[0]
    run, opened = open_results_run(ds, run)
    try:
        relief = run_substrate_relief(run)
        span = particle_frame_span(run)
        index = np.arange(run.n_frames)
        full = (np.zeros(0, np.int64) if span is None else np.flatnonzero(
            (run.particles_per_frame > 0) & (index >= span[0]) & (index <= span[1])))
        if not len(full):
            frames = []
        elif times is None:
            frames = full[default_field_frames(len(full))]
        else:
            t = np.atleast_1d(np.asarray(times, dtype=np.float64))
            frames = np.unique(full[np.abs(run.time[full][None, :] - t[:, None]).argmin(axis=1)])
        frames = [int(i) for i in frames]
        vmax = 0.0
        for i in frames:
            v = run.frame(i).velocity
            if v is not None and np.isfinite(v).any():
                vmax = max(vmax, float(np.nanpercentile(np.linalg.norm(v, axis=1), 99)))
        cmap = mpl.colormaps["viridis"]
        norm = mpl.colors.Normalize(0.0, vmax or 1.0)
        ncol = min(3, max(len(frames), 1))
        nrow = max(int(math.ceil(len(frames) / ncol)), 1)
        lo, hi = side_extent(run, frames)
        aspect = float(np.clip((hi[1] - lo[1]) / (hi[0] - lo[0]), 0.2, 2.0))
        panel_w = 4.4
        fig = new_figure(fig, (panel_w * ncol + 1.2, 3.0 + nrow * (panel_w * aspect + 0.5)))
        grid = fig.add_gridspec(1 + nrow, ncol, height_ratios=[2.6, *[panel_w * aspect] * nrow])
        a = fig.add_subplot(grid[0, :])
        theta = float(ds.attrs.get("slope_angle_deg", np.nan))
        scene = run.scene or {}
        if not relief.planar:
            _relief_panel(a, ds, relief)
        elif np.isfinite(theta) or scene.get("substrate_vertices") is not None:
            substrate_profile(a, ds, (lo[0], hi[0]))
            a.set_aspect("equal", adjustable="datalim")
            a.set_xlabel("X (m)")
            a.set_ylabel("Y (m)")
            what = f"planar slope (theta = {theta:g} deg)" if np.isfinite(theta) else "planar"
            a.set_title(f"(a) substrate in the plane z = 0: {what}, no undulations", fontsize=10,
                        loc="left")
        else:
            no_data(a, "(a) the run records no substrate (no slope angle, no mesh)")
        axes = []
        for k, i in enumerate(frames):
            ax = fig.add_subplot(grid[1 + k // ncol, k % ncol])
            axes.append(ax)
            fr = run.frame(i)
            speed = (np.linalg.norm(fr.velocity, axis=1) if fr.velocity is not None
                     else np.zeros(run.n_particles))
            colours = (cmap(norm(np.nan_to_num(speed))) if vmax > 0
                       else np.tile(mpl.colors.to_rgba("#d98c5f"), (run.n_particles, 1)))
            n = draw_side_view(ax, run, i, colours)
            substrate_lines(ax, ds, relief, (lo[0], hi[0]))
            frame_limits(ax, lo, hi)
            ax.set_title(f"t = {run.time[i]:.2f} s ({n} particles)", fontsize=9)
            ax.tick_params(labelsize=7)
            if k % ncol == 0:
                ax.set_ylabel("Y (m)")
            if k // ncol == nrow - 1:
                ax.set_xlabel("X (m)")
        if not frames:
            no_data(fig.add_subplot(grid[1, :]), "(b) no frame with particles")
        elif vmax > 0:
            fig.colorbar(mpl.cm.ScalarMappable(norm, cmap), ax=axes, label="particle speed (m/s)",
                         shrink=0.8)
        fig.suptitle(f"{label}: the substrate and side views of the flow (b, seen from +Z)",
                     fontsize=11)
    finally:
        if opened:
            run.close()
    return fig


# -- Fig. 12 -------------------------------------------------------------------------------------


def fig_12(results, labels=None, fig=None):
    """Fig. 12: top (X-Z) and side (X-Y) views of the final deposit envelopes of several runs,
    one pair of rows per run, coloured by altitude Y (viridis) on each run's own scale (its
    colour bar beside it: a deposit high on the slope does not turn a low one uniformly dark),
    to scale with common limits, the idealised substrate on the side views.

    Parameters
    ----------
    results : list of xarray.Dataset
        Analyses (``deposit_surface_points``, ``deposit_surface_faces``).
    labels : sequence of str, optional
        One per analysis (default :func:`run_labels`).
    fig : matplotlib.figure.Figure, optional

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> pts = np.array([[0, 0, 0], [0.2, 0, 0], [0, 0.1, 0], [0, 0, 0.2]], float)
    >>> env = xr.Dataset({"deposit_surface_points": (("surface_point", "xyz"), pts),
    ...                   "deposit_surface_faces": (("surface_face", "corner"),
    ...                                             [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]])})
    >>> fig = fig_12([env, env.isel(surface_face=slice(0, 0))], labels=["A", "B"])
    >>> len(fig.axes)          # two views per run and a colour bar per run with an envelope
    5
    """
    import matplotlib as mpl

    from flowpost.plots.envelope import draw_projected_faces

    runs = as_analyses(results)
    names = run_labels(runs, labels)
    has = [("deposit_surface_points" in ds and "deposit_surface_faces" in ds
            and ds.sizes.get("surface_face", 0) > 0) for ds in runs]
    clouds = [ds.deposit_surface_points.values for ds, ok in zip(runs, has, strict=True) if ok]
    if clouds:
        allp = np.concatenate(clouds)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
    else:
        lo, hi = np.zeros(3), np.ones(3)
    span = hi - lo + 0.02
    top_h, side_h = max(span[2], 0.15 * span[0]), max(span[1], 0.15 * span[0])
    width = 10.0
    height = float(np.clip(width * len(runs) * (top_h + side_h) / span[0] + 1.0 * len(runs),
                           4.0, 24.0))
    fig = new_figure(fig, (width + 1.4, height))
    axes = fig.subplots(2 * len(runs), 1, squeeze=False,
                        gridspec_kw={"height_ratios": [top_h, side_h] * len(runs)})[:, 0]
    cmap = mpl.colormaps["viridis"]
    pad = 0.05 * (hi[0] - lo[0] + 1e-9)
    x_range = (lo[0] - pad, hi[0] + pad)
    for k, (ds, name, ok) in enumerate(zip(runs, names, has, strict=True)):
        top, side = axes[2 * k], axes[2 * k + 1]
        if not ok:
            no_data(top, f"{name}: no deposit envelope in this analysis")
            no_data(side, f"{name}: no deposit envelope")
            continue
        pts = ds.deposit_surface_points.values
        faces = ds.deposit_surface_faces.values
        alt = pts[faces][:, :, 1].mean(axis=1)
        y0, y1 = float(pts[:, 1].min()), float(pts[:, 1].max())
        norm = mpl.colors.Normalize(y0, y1 if y1 > y0 else y0 + 1e-9)
        # top view seen from +Y: highest faces last; side view seen from +Z: nearest last
        draw_projected_faces(top, pts, faces, 0, 2, 1, alt, norm, cmap)
        draw_projected_faces(side, pts, faces, 0, 1, 2, alt, norm, cmap)
        substrate_profile(side, ds, x_range)
        for ax, axis, label in ((top, 2, "Z (m)"), (side, 1, "Y (m)")):
            # the same limits for every run, so that the views compare to scale
            margin = 0.05 * (hi[axis] - lo[axis]) + 0.005
            ax.set_xlim(*x_range)
            ax.set_ylim(lo[axis] - margin, hi[axis] + margin)
            ax.set_aspect("equal", adjustable="box")
            ax.set_ylabel(label)
        top.set_title(f"{name}: deposit envelope, top view", fontsize=10, loc="left")
        side.set_title(f"{name}: side view", fontsize=10, loc="left")
        fig.colorbar(mpl.cm.ScalarMappable(norm, cmap), ax=[top, side], shrink=0.9,
                     label=f"{name}: altitude Y (m)")
    axes[-1].set_xlabel("X (m)")
    return fig


# -- Fig. 13 -------------------------------------------------------------------------------------


def layer_greys(n_layers: int) -> np.ndarray:
    """(n_layers, 4) RGBA grey levels of the layers, black (0, bottom) to white (top)."""
    g = np.linspace(0.0, 1.0, n_layers) if n_layers > 1 else np.array([0.5])
    return np.column_stack([g, g, g, np.ones_like(g)])


def fig_13(results, runs=None, labels=None, n_layers: int = 8, fig=None):
    """Fig. 13: the particles of the release (the first frame with particles) and of the final
    deposit (the last), seen from the side, each coloured by its initial layer
    (:func:`flowpost.layering.initial_layers`: equal-thickness layers of the height above the
    substrate at release) in grey levels from black (bottom) to white (top), with a thin outline;
    one row per run. The deposit's title gives Spearman's rank correlation of the initial and
    final heights (:func:`flowpost.layering.layering_correlation`).

    Parameters
    ----------
    results : list of xarray.Dataset
        Analyses, one per run.
    runs : list of flowpost.io.Run or None, optional
        The run of each analysis (None entries, or None: the file its attrs record).
    labels : sequence of str, optional
    n_layers : int
        Number of layers (grey levels).
    fig : matplotlib.figure.Figure, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib as mpl

    from flowpost.layering import initial_layers, layering_correlation, scene_slope
    from flowpost.substrate import run_substrate_relief

    analyses = as_analyses(results)
    names = run_labels(analyses, labels)
    greys = layer_greys(int(n_layers))
    with _runs_of(analyses, runs) as opened:
        plan = [particle_frame_span(run) for run in opened]
        boxes = [[side_extent(run, [p[c]]) for run, p in zip(opened, plan, strict=True) if p]
                 for c in (0, 1)]
        limits = [(np.min([b[0] for b in col], axis=0), np.max([b[1] for b in col], axis=0))
                  if col else (np.array([-0.5, 0.0]), np.array([0.5, 0.5])) for col in boxes]
        widths = [float(hi[0] - lo[0]) for lo, hi in limits]
        # A release is a box a tenth the deposit's length: give its column at least a third of
        # the deposit's width (its panel then leaves room for its title), and the row the
        # height the deposit's panel needs at equal scales.
        widths = [max(w, max(widths) / 3.0) for w in widths]
        share = widths[1] / sum(widths)
        aspect = float((limits[1][1][1] - limits[1][0][1]) / (limits[1][1][0] - limits[1][0][0]))
        row_h = float(np.clip(11.0 * share * aspect, 1.2, 5.0)) + 0.9
        fig = new_figure(fig, (12.0, row_h * len(analyses) + 1.2))
        axes = fig.subplots(len(analyses), 2, squeeze=False,
                            gridspec_kw={"width_ratios": widths})
        for k, (ds, run, name, p) in enumerate(zip(analyses, opened, names, plan, strict=True)):
            if p is None:
                for ax in axes[k]:
                    no_data(ax, f"{name}: no frame with particles")
                continue
            layers = initial_layers(run, int(n_layers))
            colours = greys[np.clip(layers, 0, len(greys) - 1)]
            rho = layering_correlation(run, frame=p[1])
            relief = run_substrate_relief(run)
            for c, (ax, i) in enumerate(zip(axes[k], p, strict=True)):
                draw_side_view(ax, run, i, colours, edgecolor="0.45", lw=0.15)
                lo, hi = limits[c]
                substrate_lines(ax, ds, relief, (lo[0], hi[0]))
                frame_limits(ax, lo, hi)
                what = "release" if c == 0 else "deposit"
                if c == 0 and not np.isfinite(scene_slope(run)[0]):
                    what += " (heights: Y, the run records no slope)"
                note = f", Spearman rho = {rho:.2f}" if c == 1 and np.isfinite(rho) else ""
                sep = "\n" if c == 0 else " "      # the release's panel is the narrow one
                ax.set_title(f"{name}:{sep}{what}, t = {run.time[i]:.2f} s{note}", fontsize=9,
                             loc="left")
                ax.set_ylabel("Y (m)")
                ax.tick_params(labelsize=7)
        for ax in axes[-1]:
            ax.set_xlabel("X (m)")
    cmap = mpl.colors.ListedColormap(greys)
    norm = mpl.colors.BoundaryNorm(np.arange(len(greys) + 1) - 0.5, len(greys))
    bar = fig.colorbar(mpl.cm.ScalarMappable(norm, cmap), ax=list(axes.ravel()), shrink=0.8,
                       ticks=np.arange(len(greys)),
                       label=f"initial layer (height above the substrate at release; 0 bottom, "
                             f"{len(greys) - 1} top)")
    bar.outline.set_edgecolor("0.45")
    fig.suptitle("Particle arrangement: the release's layers in the deposit", fontsize=11)
    return fig
