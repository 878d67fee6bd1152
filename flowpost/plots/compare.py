"""Fig. 10: deposit metrics across runs (the sensitivity study of Sect. 5)."""

from __future__ import annotations

import math
import pathlib

import numpy as np

from flowpost.plots._style import new_figure, no_data

__all__ = ["fig_10", "run_summary", "compare_table"]

_PANELS = (("runout", "$R$, deposit runout (m)"), ("width", "$W$, deposit width (m)"),
           ("travel_angle_deg", r"$\varphi_{CM}$, travel angle (deg)"),
           ("fahrboeschung_deg", r"$\varphi_{ap}$, fahrböschung (deg)"))


def _case_name(scenario: dict, fallback: str) -> str:
    """The case of a run: ``case`` (or ``sweep.case``, ``name``) from its scenario."""
    for keys in (("case",), ("sweep", "case"), ("study", "case"), ("name",)):
        node = scenario
        for k in keys:
            node = node.get(k) if isinstance(node, dict) else None
        if node is not None and not isinstance(node, dict):
            return str(node)
    return fallback


def run_summary(run, radius: float = 0.03) -> dict:
    """The row of one run in the comparison: ``case`` (from the scenario), ``slope_angle_deg``
    (from the scene), ``path`` and the :class:`flowpost.DepositMetrics` fields."""
    from flowpost.deposit import run_deposit_metrics

    metrics = run_deposit_metrics(run, radius=radius)
    try:
        scenario = run.scenario_dict
    except ValueError:
        scenario = {}
    return {"path": str(run.path), "case": _case_name(scenario, pathlib.Path(run.path).stem),
            "slope_angle_deg": float(run.scene.get("slope_angle_deg", math.nan)),
            **metrics.as_dict()}


def compare_table(paths, radius: float = 0.03) -> list[dict]:
    """:func:`run_summary` of every run file in ``paths``."""
    from flowpost.io import open_run

    rows = []
    for p in paths:
        with open_run(p) as run:
            rows.append(run_summary(run, radius))
    return rows


def _case_key(case: str):
    try:
        return (0, float(case), case)
    except ValueError:
        return (1, 0.0, case)


def fig_10(results, fig=None):
    """Fig. 10: R, W, phi_CM and phi_ap across runs, one panel each, cases along the horizontal
    axis and one series per slope angle.

    Parameters
    ----------
    results : list of dict
        Rows from :func:`compare_table` (keys ``case``, ``slope_angle_deg`` and the metrics).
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
    """
    fig = new_figure(fig, (11.0, 7.5))
    axes = fig.subplots(2, 2, sharex=True).ravel()
    rows = list(results)
    if not rows:
        for ax in axes:
            no_data(ax, "no run to compare")
        return fig
    cases = sorted({str(r["case"]) for r in rows}, key=_case_key)
    where = {c: k for k, c in enumerate(cases)}
    slopes = sorted({float(r["slope_angle_deg"]) for r in rows},
                    key=lambda s: (math.isnan(s), s))
    markers = "osD^v<>ph*"
    for ax, (key, label) in zip(axes, _PANELS, strict=True):
        for n, slope in enumerate(slopes):
            mine = [r for r in rows if (float(r["slope_angle_deg"]) == slope or
                                        (math.isnan(slope) and
                                         math.isnan(float(r["slope_angle_deg"]))))]
            mine.sort(key=lambda r: where[str(r["case"])])
            x = [where[str(r["case"])] for r in mine]
            y = [r[key] for r in mine]
            name = f"slope {slope:g} deg" if np.isfinite(slope) else "slope unknown"
            ax.plot(x, y, marker=markers[n % len(markers)], ls="-", lw=1, label=name)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[2:]:
        ax.set_xticks(range(len(cases)), cases)
        ax.set_xlabel("case")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Deposit metrics of {len(rows)} runs", fontsize=11)
    return fig
