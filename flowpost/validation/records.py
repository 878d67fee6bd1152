"""What a comparison of runs needs of one run, its *record* (:func:`comparison_record`): the
headline numbers of :func:`flowpost.run_metrics.report_metrics`, a few more scalars and the
per-frame series of :data:`SERIES`. It is made from an analysis, or read back from a results
file (``examples/results/case-A.json``) that holds one (:func:`read_record`), so that a table
can be rebuilt without the run files; :func:`record_measures` gives the numbers Sect. 6's claims
compare (:mod:`flowpost.validation.claims`).
"""

from __future__ import annotations

import json
import math
import pathlib

import numpy as np

from flowpost.slope_flow import FLOW_WINDOW

__all__ = ["SERIES", "comparison_record", "read_record", "record_measures"]

SERIES = ("volume_ratio", "solid_fraction", "kinetic", "dissipated", "share_bs_so_far",
          "share_bb_so_far", "angular_speed_mean", "angular_speed_slope", "velocity_gradient",
          "n_flowing_slope")
"""Per-frame series a record keeps (units: docs/analysis.md; shares so far: the mechanism's
dissipation / all dissipation up to the frame)."""


def _listed(values) -> list:
    return [None if not math.isfinite(float(v)) else round(float(v), 7) for v in values]


def comparison_record(ds) -> dict:
    """What the comparisons need of one analysis, as plain JSON-ready values.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`flowpost.analyse`.

    Returns
    -------
    dict
        The report's metrics (keys of ``metrics.json``); ``share_left_on_slope`` (kept particles
        upslope of the break at the last frame, from the x-density); ``solid_fraction_final``;
        ``layering_correlation`` when the analysis has it; and ``series``: ``time`` (s) and each
        name of :data:`SERIES` the analysis allows, one value per frame (None: NaN).

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> t = np.array([0.0, 0.5, 1.0])
    >>> ds = xr.Dataset({"volume": ("time", [1.0, 2.0, 1.5]),
    ...                  "volume_ratio": ("time", [1.0, 2.0, 1.5]),
    ...                  "solid_fraction": ("time", [0.5, 0.25, 1 / 3]),
    ...                  "n_evicted": ("time", [0, 0, 0])}, coords={"time": t})
    >>> r = comparison_record(ds)
    >>> r["volume_ratio_max"], r["series"]["solid_fraction"], round(r["solid_fraction_final"], 4)
    (2.0, [0.5, 0.25, 0.3333333], 0.3333)
    """
    from flowpost.run_metrics import report_metrics

    out = {name: value for name, value, _unit, _text in report_metrics(ds)}
    xt = float(ds.attrs.get("transition_x", 0.0))
    if "x_density" in ds:
        last = np.asarray(ds.x_density.values[-1], dtype=np.float64)
        total = float(np.nansum(last))
        upslope = float(np.nansum(last[ds.x.values < xt]))
        out["share_left_on_slope"] = upslope / total if total > 0 else None
    if "solid_fraction" in ds:
        phi = float(ds.solid_fraction.values[-1])
        out["solid_fraction_final"] = phi if math.isfinite(phi) else None
    if "layering_correlation" in ds:
        rho = float(ds.layering_correlation)
        out["layering_correlation"] = rho if math.isfinite(rho) else None
    series = {"time": _listed(ds.time.values)}
    for name in ("volume_ratio", "solid_fraction", "kinetic", "dissipated",
                 "angular_speed_mean", "angular_speed_slope", "velocity_gradient",
                 "n_flowing_slope"):
        if name in ds:
            series[name] = _listed(ds[name].values)
    if "dissipated" in ds:
        done = np.asarray(ds.dissipated.values, dtype=np.float64)
        for share, names in (("share_bs_so_far", ("bs_tangential", "bs_normal")),
                             ("share_bb_so_far", ("bb_tangential", "bb_normal"))):
            if all(f"dissipated_{n}" in ds for n in names):
                part = sum(np.asarray(ds[f"dissipated_{n}"].values, dtype=np.float64)
                           for n in names)
                with np.errstate(divide="ignore", invalid="ignore"):
                    series[share] = _listed(np.where(done > 0, part / done, np.nan))
    out["series"] = series
    return out


def read_record(path) -> dict:
    """The record of a results file (``.json``: :func:`comparison_record`'s keys, possibly
    without ``series``) or of an analysis file (``flowpost analyse``'s ``.nc``/``.h5``).

    Raises
    ------
    FileNotFoundError, ValueError
        The file is missing, or is neither.
    """
    path = pathlib.Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such results or analysis file")
    if path.suffix == ".json":
        try:
            record = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path} is not JSON: {exc}") from None
        if not isinstance(record, dict) or "runout" not in record:
            raise ValueError(f"{path} holds no run's headline numbers (no key 'runout'); "
                             "expected a results file such as examples/results/case-A.json")
        return record
    from flowpost.analysis.files import load_analysis

    return comparison_record(load_analysis(path))


def _window_mean(series: dict, name: str, window=FLOW_WINDOW, weights=None):
    """Mean of a series over the frames in ``window`` where it is finite; with ``weights`` (the
    name of another series) each frame weighs as much as that series' value (None if it is
    missing)."""
    t, v = series.get("time"), series.get(name)
    if t is None or v is None:
        return None
    t = np.asarray(t, dtype=np.float64)
    v = np.array([np.nan if x is None else x for x in v], dtype=np.float64)
    w = np.ones_like(v)
    if weights is not None:
        if series.get(weights) is None:
            return None
        w = np.array([np.nan if x is None else x for x in series[weights]], dtype=np.float64)
    inside = ((t >= window[0] - 1e-9) & (t <= window[1] + 1e-9) & np.isfinite(v)
              & np.isfinite(w) & (w > 0))
    return float((w[inside] * v[inside]).sum() / w[inside].sum()) if inside.any() else None


def record_measures(record: dict) -> dict:
    """The numbers the claims compare, from a record (None: unknown).

    Scalars: ``runout``, ``length``, ``width``, ``height`` (m), ``volume_ratio_max``,
    ``solid_fraction_final``, ``share_left_on_slope``, ``share_bs_tangential``, ``share_bb``
    (friction and normal damping), ``layering_correlation``; means over :data:`FLOW_WINDOW`:
    ``solid_fraction_flow``, ``angular_speed_slope_flow`` (rad/s) and, each frame weighted by
    its flowing bricks (``n_flowing_slope``), ``velocity_gradient_flow`` (1/s); curves:
    ``kinetic`` and ``dissipated`` as ``(time, values)``.

    Examples
    --------
    >>> m = record_measures({"runout": 0.8, "share_bb_tangential": 0.5, "share_bb_normal": 0.2,
    ...                      "series": {"time": [0.3, 0.5, 1.0], "solid_fraction": [1, .4, .2]}})
    >>> m["runout"], round(m["share_bb"], 6), round(m["solid_fraction_flow"], 6), m["height"]
    (0.8, 0.7, 0.3, None)
    """
    def scalar(key):
        v = record.get(key)
        return float(v) if isinstance(v, int | float) and math.isfinite(v) else None

    series = record.get("series") or {}
    out = {k: scalar(k) for k in ("runout", "length", "width", "height", "volume_ratio_max",
                                  "solid_fraction_final", "share_left_on_slope",
                                  "share_bs_tangential", "layering_correlation")}
    bb = [scalar("share_bb_tangential"), scalar("share_bb_normal")]
    out["share_bb"] = None if None in bb else bb[0] + bb[1]
    if out["solid_fraction_final"] is None and series.get("solid_fraction"):
        last = series["solid_fraction"][-1]
        out["solid_fraction_final"] = None if last is None else float(last)
    for name in ("solid_fraction", "angular_speed_slope"):
        out[f"{name}_flow"] = _window_mean(series, name)
    # weighted by the frame's flowing bricks: a frame with a few dozen still moving reads a
    # gradient of tens of 1/s (case A at 1.2 s: 36 bricks, 38.7 /s) and would move a plain mean
    out["velocity_gradient_flow"] = _window_mean(series, "velocity_gradient",
                                                 weights="n_flowing_slope")
    for name in ("kinetic", "dissipated"):
        if series.get(name) and series.get("time"):
            out[name] = (np.asarray(series["time"], dtype=np.float64),
                         np.array([np.nan if x is None else x for x in series[name]],
                                  dtype=np.float64))
        else:
            out[name] = None
    return out
