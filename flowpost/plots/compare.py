"""Fig. 10: deposit metrics across runs (the sensitivity study of Sect. 5), and seed bands: the
spread of V/V0(t), the fronts and the dissipation shares across runs of one case."""

from __future__ import annotations

import numpy as np

from flowpost.plots._style import new_figure, no_data

__all__ = ["fig_10", "fig_10_band", "fig_band", "band_series"]

_PANELS = (("runout", "$R$, deposit runout (m)"), ("width", "$W$, deposit width (m)"),
           ("travel_angle_deg", r"$\varphi_{CM}$, travel angle (deg)"),
           ("fahrboeschung_deg", r"$\varphi_{ap}$, fahrböschung (deg)"))


def _case_key(case: str):
    from flowpost.sensitivity import case_number

    try:
        return (0, float(case), case)
    except ValueError:
        k = case_number(case)
        return (1, k, case) if k is not None else (2, 0, case)


def _groups(rows, key) -> dict:
    """(case, slope rounded to 0.01 degree, or None when unknown) -> the finite values of
    ``key`` of its rows."""
    from flowpost.sensitivity import slope_of

    out: dict = {}
    for r in rows:
        try:
            v = float(r.get(key))
        except (TypeError, ValueError):
            continue
        if not np.isfinite(v):
            continue
        s = slope_of(r)
        out.setdefault((str(r["case"]), round(s, 2) if np.isfinite(s) else None), []).append(v)
    return out


def fig_10(results, fig=None):
    """Fig. 10: R, W, phi_CM and phi_ap across runs, one panel each, cases along the horizontal
    axis and one series (marker) per slope angle. Where a case has several runs on a slope (the
    seeds of a sweep), the point is their mean and the error bar +- one sample standard
    deviation (ddof = 1); the series of the slopes are then set a little apart along the axis.

    Parameters
    ----------
    results : list of dict
        Rows with ``case``, the slope (``slope_angle_deg`` as from
        :func:`flowpost.run_metrics.compare_table`, or ``slope_deg`` as in a sweep's
        ``results.json``) and the metrics; a row whose ``status`` is not ``done``, or a missing
        value, is left out. The rows are computed by the caller: this only draws them.
    fig : matplotlib.figure.Figure, optional

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> rows = [{"case": c, "slope_angle_deg": 45.0, "runout": 0.8, "width": 0.5,
    ...          "travel_angle_deg": 30.0, "fahrboeschung_deg": 35.0} for c in ("0", "1")]
    >>> len(fig_10(rows).axes)
    4
    >>> seeds = [{"case": "case0", "slope_deg": 45.0, "runout": r, "width": 0.5,
    ...           "travel_angle_deg": 30.0, "fahrboeschung_deg": 35.0} for r in (0.7, 0.9)]
    >>> bars = fig_10(seeds).axes[0].containers[0]     # the mean +- sd of the two seeds
    >>> [round(float(y), 3) for y in bars.lines[2][0].get_segments()[0][:, 1]]
    [0.659, 0.941]
    """
    fig = new_figure(fig, (11.0, 7.5))
    axes = fig.subplots(2, 2, sharex=True).ravel()
    rows = [r for r in results if r.get("status", "done") == "done"]
    if not rows:
        for ax in axes:
            no_data(ax, "no run to compare")
        return fig
    cases = sorted({str(r["case"]) for r in rows}, key=_case_key)
    where = {c: k for k, c in enumerate(cases)}
    groups = {key: _groups(rows, key) for key, _ in _PANELS}
    counts = sorted({len(v) for g in groups.values() for v in g.values()})
    seeded = bool(counts) and counts[-1] > 1
    slopes = sorted({s for g in groups.values() for _, s in g},
                    key=lambda s: (s is None, s or 0.0))
    markers = "osD^v<>ph*"
    for ax, (key, label) in zip(axes, _PANELS, strict=True):
        for n, slope in enumerate(slopes):
            mine = sorted(((case, np.asarray(v)) for (case, s), v in groups[key].items()
                           if s == slope), key=lambda x: where[x[0]])
            if not mine:
                continue
            shift = (n - (len(slopes) - 1) / 2) * 0.08 if seeded else 0.0
            x = [where[case] + shift for case, _ in mine]
            y = [float(v.mean()) for _, v in mine]
            sd = [float(v.std(ddof=1)) if len(v) > 1 else 0.0 for _, v in mine]
            name = f"slope {slope:g} deg" if slope is not None else "slope unknown"
            style = {"marker": markers[n % len(markers)], "ls": "-", "lw": 1, "label": name}
            if seeded:
                ax.errorbar(x, y, yerr=sd, capsize=3, **style)
            else:
                ax.plot(x, y, **style)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[2:]:
        ax.set_xticks(range(len(cases)), cases)
        ax.set_xlabel("case")
    axes[0].legend(fontsize=8)
    title = f"Deposit metrics of {len(rows)} runs"
    if seeded:
        title += (f", mean +- sd over the {counts[0]} seeds of each case and slope"
                  if counts[0] == counts[-1] else
                  f", mean +- sd over {counts[0]} to {counts[-1]} runs (seeds) a case and slope")
    fig.suptitle(title, fontsize=11)
    return fig


def fig_10_band(results, fig=None, limit: float | None = None):
    """How far each case moves each quantity of Fig. 10 from case 0, in units of the seed
    scatter: (case mean - case 0 mean) / pooled seed sd of the slope
    (:func:`flowpost.sensitivity.case_effects`), one panel per quantity, one marker per slope;
    the band +-1 sd shaded.

    Parameters
    ----------
    results : list of dict
        A sweep's rows (``results.json``) with case 0 and at least two seeds a cell.
    fig : matplotlib.figure.Figure, optional
    limit : float, optional
        Draw dashed lines at +-``limit`` seed sds (``flowpost compare --band`` draws Sect. 5's
        "within the seed scatter", :data:`flowpost.validation.claims_sensitivity.LITTLE_SD`).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> rows = [{"case": c, "slope_deg": 45.0, "runout": r + d, "width": 0.5 + d,
    ...          "travel_angle_deg": 30.0 + d, "fahrboeschung_deg": 35.0 + d}
    ...         for c, r in (("case0", 1.0), ("case7", 1.5)) for d in (0.0, 0.1)]
    >>> ax = fig_10_band(rows).axes[0]
    >>> [round(float(v), 3) for line in ax.lines if line.get_label() == "slope 45 deg"
    ...  for v in line.get_ydata()]                       # 0.5 m over a seed sd of 0.0707 m
    [7.071]
    """
    from flowpost.sensitivity import case_effects

    fig = new_figure(fig, (11.0, 7.5))
    axes = fig.subplots(2, 2, sharex=True).ravel()
    rows = [r for r in results if r.get("status", "done") == "done"]
    effects = [e for e in case_effects(rows) if np.isfinite(e["z"])]
    if not effects:
        for ax in axes:
            no_data(ax, "no case effect in seed units: needs case 0 and two seeds a cell")
        return fig
    cases = sorted({e["case"] for e in effects}, key=_case_key)
    where = {c: k for k, c in enumerate(cases)}
    slopes = sorted({e["slope_deg"] for e in effects})
    markers = "osD^v<>ph*"
    for ax, (key, label) in zip(axes, _PANELS, strict=True):
        ax.axhspan(-1.0, 1.0, color="0.85", lw=0, zorder=0, label="+-1 seed sd")
        for y in () if limit is None else (-limit, limit):
            ax.axhline(y, color="0.4", ls="--", lw=0.8,
                       label=f"+-{limit:g} sd (within the scatter)" if y > 0 else None)
        ax.axhline(0.0, color="0.2", lw=0.8)
        for n, slope in enumerate(slopes):
            mine = sorted((e for e in effects if e["quantity"] == key and e["slope_deg"] == slope),
                          key=lambda e: where[e["case"]])
            shift = (n - (len(slopes) - 1) / 2) * 0.1
            ax.plot([where[e["case"]] + shift for e in mine], [e["z"] for e in mine],
                    marker=markers[n % len(markers)], ls="none", label=f"slope {slope:g} deg")
        ax.set_ylabel(label.split(",")[0] + ": (case - case 0) / seed sd")
        ax.grid(alpha=0.3)
    for ax in axes[2:]:
        ax.set_xticks(range(len(cases)), cases)
        ax.set_xlabel("case")
    axes[0].legend(fontsize=7)
    fig.suptitle("Case effects against case 0, in units of the seed scatter", fontsize=11)
    return fig


# -- seed bands ---------------------------------------------------------------------------------

_SHARES = (("share_bs_tangential", "BS friction"), ("share_bs_normal", "BS normal"),
           ("share_bb_tangential", "BB friction"), ("share_bb_normal", "BB normal"))


def _on_grid(ds, name, grid) -> np.ndarray:
    """``ds[name]`` over time, linearly interpolated on ``grid`` from its finite samples; after a
    run's last finite sample its last value is held (a stopped flow stays as it is), before its
    first it is NaN."""
    t, v = ds.time.values, np.asarray(ds[name].values, dtype=np.float64)
    ok = np.isfinite(v)
    if not ok.any():
        return np.full(len(grid), np.nan)
    out = np.interp(grid, t[ok], v[ok])
    out[grid < t[ok][0]] = np.nan
    return out


def band_series(analyses, names=("volume_ratio", "x_min", "x_max")) -> dict:
    """Mean and standard deviation across runs of time series, on one time grid.

    Parameters
    ----------
    analyses : sequence of xarray.Dataset
        One analysis per run (:func:`flowpost.analyse`).
    names : sequence of str
        Time series to average.

    Returns
    -------
    dict
        ``time`` (T,) s: the frames of the longest run; for each name ``(mean, sd, n)``, (T,)
        arrays: mean, sample standard deviation (ddof = 1; NaN with one run) and the number of
        runs with a value at that time. A run that ended earlier holds its last value.

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> a = xr.Dataset({"volume_ratio": ("time", [1.0, 2.0, 3.0])}, coords={"time": [0, .1, .2]})
    >>> b = xr.Dataset({"volume_ratio": ("time", [1.0, 4.0])}, coords={"time": [0, .1]})
    >>> s = band_series([a, b], names=["volume_ratio"])
    >>> mean, sd, n = s["volume_ratio"]
    >>> mean.tolist(), n.tolist()      # b holds 4.0 at 0.2 s
    ([1.0, 3.0, 3.5], [2, 2, 2])
    """
    runs = list(analyses)
    if not runs:
        raise ValueError("analyses is empty; expected at least one analysis")
    grid = max((ds.time.values for ds in runs), key=len)
    out = {"time": np.asarray(grid, dtype=np.float64)}
    for name in names:
        stack = np.array([_on_grid(ds, name, grid) if name in ds else np.full(len(grid), np.nan)
                          for ds in runs])
        n = np.isfinite(stack).sum(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(n > 0, np.nansum(stack, axis=0) / np.maximum(n, 1), np.nan)
            dev = np.where(np.isfinite(stack), stack - mean, 0.0)
            sd = np.where(n > 1, np.sqrt((dev ** 2).sum(axis=0) / np.maximum(n - 1, 1)), np.nan)
        out[name] = (mean, sd, n)
    return out


def fig_band(analyses, fig=None, paper: bool = True):
    """Seed bands: mean +- sd across runs of (a) V/V0(t), (b) the tail and front X_min(t),
    X_max(t), (c) the final dissipation shares; each run thin in the background.

    Parameters
    ----------
    analyses : sequence of xarray.Dataset
        One analysis per run (e.g. the seeds of a sweep).
    fig : matplotlib.figure.Figure, optional
    paper : bool
        Mark the paper's values (V/V0 peak and final, the front at X = 0 at 0.64 s, the shares).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> t = np.linspace(0, 1, 11)
    >>> runs = [xr.Dataset({"volume_ratio": ("time", 1 + k * t), "x_max": ("time", t - 0.5),
    ...                     "x_min": ("time", t - 0.7), "share_bs_tangential": ((), 0.6 + k / 10)},
    ...                    coords={"time": t}) for k in (1, 2)]
    >>> len(fig_band(runs).axes)
    3
    """
    from flowpost.validation.reference import paper_value

    runs = list(analyses)
    fig = new_figure(fig, (15.0, 4.6))
    a, b, c = fig.subplots(1, 3, gridspec_kw={"width_ratios": (1.0, 1.0, 0.8)})
    s = band_series(runs)
    t = s["time"]
    n = len(runs)
    for ax, names, colours, ylabel in (
            (a, ("volume_ratio",), ("#1f4e79",), "relative volume V/V0"),
            (b, ("x_min", "x_max"), ("#2ca02c", "#c0392b"), "X (m)")):
        for name, colour in zip(names, colours, strict=True):
            for ds in runs:
                if name in ds:
                    ax.plot(ds.time.values, ds[name].values, color=colour, lw=0.5, alpha=0.35)
            mean, sd, _ = s[name]
            ax.fill_between(t, mean - sd, mean + sd, color=colour, alpha=0.25, lw=0)
            ax.plot(t, mean, color=colour, lw=2, label=f"{name}: mean +- sd of {n} runs")
        ax.set_xlabel("time t (s)")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    if paper:
        peak, when = paper_value("volume_ratio_max"), paper_value("volume_ratio_max_time")
        a.plot(when.value, peak.value, "*", color="#e67e22", ms=11, mec="k", mew=0.5,
               label=f"paper: max {peak.value:g} at {when.value:g} s")
        a.axhline(paper_value("volume_ratio_final").value, color="#e67e22", ls=":", lw=1.2,
                  label="paper: final")
        arrival = paper_value("front_arrival_time")
        b.plot(arrival.value, 0.0, "*", color="#e67e22", ms=11, mec="k", mew=0.5,
               label=f"paper: front at X = 0 at {arrival.value:g} s")
    b.axhline(0.0, color="0.5", ls="--", lw=0.8)
    a.set_title("(a) V/V0", fontsize=10, loc="left")
    b.set_title("(b) tail X_min and front X_max", fontsize=10, loc="left")
    for ax in (a, b):
        ax.legend(fontsize=7)
    x = np.arange(len(_SHARES))
    values = [[float(ds[k]) for ds in runs if k in ds and np.isfinite(float(ds[k]))]
              for k, _ in _SHARES]
    if not any(values):
        no_data(c, "no dissipation in these runs")
    else:
        mean = [np.mean(v) if v else np.nan for v in values]
        sd = [np.std(v, ddof=1) if len(v) > 1 else 0.0 for v in values]
        c.bar(x, mean, yerr=sd, capsize=4, color="#9ecae1", edgecolor="#1f4e79",
              label=f"mean +- sd of {n} runs")
        if paper:
            for k, key in ((0, "share_bs_tangential"), (2, "share_bb_tangential")):
                c.plot(k, paper_value(key).value, "*", color="#e67e22", ms=11, mec="k", mew=0.5,
                       label="paper" if k == 0 else None)
        c.set_xticks(x, [label for _, label in _SHARES])
        c.set_ylabel("share of the energy dissipated")
        c.legend(fontsize=7)
        c.grid(alpha=0.3, axis="y")
    c.set_title("(c) dissipation shares at the end", fontsize=10, loc="left")
    fig.suptitle(f"Spread across {n} runs", fontsize=11)
    return fig
