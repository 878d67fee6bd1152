"""Our numbers beside the paper's: ``flowpost validate`` (Mollon et al. 2012, Sects. 3-4).

Each value the paper states for its reference simulation (:mod:`flowpost.validation.reference`) is set beside
the same metric of an analysis (:func:`flowpost.run_metrics.report_metrics`), with the difference
and a verdict against a tolerance:

- ``pass`` / ``FAIL``: within / outside the tolerance (relative: ``|ours - paper| <= tolerance
  |paper|``; for a bound the paper gives, ``ours <= paper (1 + tolerance)``);
- ``n/a``: we have no such value (e.g. a run without energies), or the value depends on the
  release's size and the run does not have the paper's 6,300 bricks;
- ``info``: shown only (the number of bricks, the slope).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from flowpost.validation.reference import PAPER_N_PARTICLES, paper_reference

__all__ = ["ValidationRow", "validate", "format_table", "band_table", "DEFAULT_TOLERANCE",
           "VERDICTS", "BAND_METRICS"]

DEFAULT_TOLERANCE = 0.15
"""Relative tolerance of a verdict (the issue's 15 %)."""
VERDICTS = ("pass", "FAIL", "n/a", "info")
BAND_METRICS = ("volume_ratio_max", "volume_ratio_max_time", "volume_ratio_final",
                "front_arrival_time", "stop_time", "share_bs_tangential", "share_bs_normal",
                "share_bb_tangential", "share_bb_normal")
"""The headline metrics (report keys) whose spread across runs :func:`band_table` gives."""


class ValidationRow(NamedTuple):
    """One line of the validation table.

    Attributes
    ----------
    key : str
        The metrics.json key.
    description, unit, source : str
        What it is, its unit, and where the paper states it.
    paper : float
        The paper's value.
    ours : float or None
        Ours (None when not available).
    difference : float or None
        ``ours - paper``, in ``unit``.
    relative : float or None
        ``(ours - paper) / |paper|``.
    compare : str
        ``relative``, ``at_most`` or ``info``.
    tolerance : float
    verdict : str
        One of :data:`VERDICTS`.
    note : str
        Why a row is ``n/a`` ("" otherwise).
    """

    key: str
    description: str
    unit: str
    source: str
    paper: float
    ours: float | None
    difference: float | None
    relative: float | None
    compare: str
    tolerance: float
    verdict: str
    note: str

    def as_dict(self) -> dict:
        return self._asdict()


def _measured(ds) -> dict:
    from flowpost.run_metrics import report_metrics

    out = {}
    for name, value, _unit, _text in report_metrics(ds):
        if isinstance(value, int | float) and not isinstance(value, bool):
            out[name] = float(value) if math.isfinite(value) else None
    slope = ds.attrs.get("slope_angle_deg")
    if slope is not None and math.isfinite(float(slope)):
        out["slope_angle_deg"] = float(slope)
    return out


def validate(ds, tolerance: float = DEFAULT_TOLERANCE) -> list[ValidationRow]:
    """Compare an analysis with the paper's reference simulation.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`flowpost.analyse` (or :func:`flowpost.analysis.pipeline.load_analysis`).
    tolerance : float
        Relative tolerance of the verdicts (0.15: 15 %).

    Returns
    -------
    list of ValidationRow
        One per value of ``flowpost/validation/paper_reference.toml``, in its order.

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> t = np.linspace(0.0, 1.6, 41)                     # every 0.04 s
    >>> v = np.interp(t, [0, 0.64, 1.6], [1.0, 2.0, 1.4])
    >>> ds = xr.Dataset({"volume": ("time", 0.04 * v), "volume_ratio": ("time", v),
    ...                  "n_evicted": ("time", np.zeros(41, int))}, coords={"time": t},
    ...                 attrs={"run_n_particles": 6300})
    >>> rows = {r.key: r for r in validate(ds)}
    >>> r = rows["volume_ratio_max"]             # 2.0 against 1.9: +5.3 %
    >>> r.verdict, round(r.relative, 4), round(rows["volume_ratio_max_time"].ours, 6)
    ('pass', 0.0526, 0.64)
    >>> rows["share_bs_tangential"].verdict   # no energies in this dataset
    'n/a'
    """
    tolerance = float(tolerance)
    if not math.isfinite(tolerance) or tolerance < 0:
        raise ValueError(f"tolerance is {tolerance}; expected a fraction >= 0 (0.15 for 15 %)")
    ours = _measured(ds)
    n = int(ds.attrs.get("run_n_particles", 0) or 0)
    full_size = n == PAPER_N_PARTICLES
    rows = []
    for ref in paper_reference():
        value = ours.get(ref.key)
        diff = rel = None
        note = ""
        if value is not None:
            diff = value - ref.value
            rel = diff / abs(ref.value) if ref.value != 0 else None
        if ref.compare == "info":
            verdict = "info"
        elif value is None:
            verdict, note = "n/a", "not available from this run"
        elif ref.extensive and not full_size:
            verdict = "n/a"
            note = f"depends on the release's size: {n} bricks, the paper {PAPER_N_PARTICLES}"
        elif ref.compare == "at_most":
            verdict = "pass" if value <= ref.value * (1 + tolerance) else "FAIL"
        else:
            verdict = "pass" if abs(diff) <= tolerance * abs(ref.value) else "FAIL"
        rows.append(ValidationRow(ref.key, ref.description, ref.unit, ref.source, ref.value,
                                  value, diff, rel, ref.compare, tolerance, verdict, note))
    return rows


def _g(x) -> str:
    return "-" if x is None else f"{x:.4g}"


def format_table(rows) -> str:
    """The rows as a fixed-width text table (what ``flowpost validate`` prints).

    Examples
    --------
    >>> from flowpost.validation.validate import ValidationRow
    >>> r = ValidationRow("stop_time", "time motion stops", "s", "Sect. 4.1", 1.4, 1.3, -0.1,
    ...                   -0.0714, "relative", 0.15, "pass", "")
    >>> print(format_table([r]).splitlines()[2])
    stop_time                      s              1.4       1.3      -0.1    -7.1%  pass  Sect. 4.1
    """
    head = (f"{'metric':<30} {'unit':<8} {'paper':>9} {'ours':>9} {'diff':>9} {'rel':>8}  "
            f"{'verdict':<5} source")
    lines = [head, "-" * len(head)]
    for r in rows:
        rel = "-" if r.relative is None else f"{100 * r.relative:+.1f}%"
        line = (f"{r.key:<30} {r.unit:<8} {_g(r.paper):>9} {_g(r.ours):>9} {_g(r.difference):>9} "
                f"{rel:>8}  {r.verdict:<5} {r.source}")
        if r.note:
            line += f" ({r.note})"
        lines.append(line)
    return "\n".join(lines)


def band_table(analyses, labels=None) -> list[dict]:
    """Each run's headline metrics (:data:`BAND_METRICS`, from
    :func:`flowpost.run_metrics.report_metrics`) and two more rows, ``mean`` and ``sd``
    (ddof = 1) of each metric over the runs that have it. Keys: ``run`` and the metric names
    (None: missing).

    Examples
    --------
    >>> import numpy as np, xarray as xr
    >>> runs = [xr.Dataset({"volume": ("time", [1.0, v]), "volume_ratio": ("time", [1.0, v]),
    ...                     "n_evicted": ("time", [0, 0])}, coords={"time": [0.0, 1.0]})
    ...         for v in (1.2, 1.6)]
    >>> rows = band_table(runs)
    >>> [r["run"] for r in rows], rows[-2]["volume_ratio_final"]
    (['0', '1', 'mean', 'sd'], 1.4)
    >>> round(rows[-1]["volume_ratio_final"], 4)      # sqrt((0.2^2 + 0.2^2) / (2 - 1))
    0.2828
    """
    from flowpost.run_metrics import report_metrics

    runs = list(analyses)
    labels = list(labels) if labels is not None else [str(k) for k in range(len(runs))]
    rows = []
    for label, ds in zip(labels, runs, strict=True):
        got = {name: value for name, value, *_ in report_metrics(ds)}
        rows.append({"run": label, **{k: got.get(k) for k in BAND_METRICS}})
    stats = {"mean": {"run": "mean"}, "sd": {"run": "sd"}}
    for k in BAND_METRICS:
        v = np.array([r[k] for r in rows if isinstance(r[k], int | float)], dtype=np.float64)
        v = v[np.isfinite(v)]
        stats["mean"][k] = float(v.mean()) if len(v) else None
        stats["sd"][k] = float(v.std(ddof=1)) if len(v) > 1 else None
    return rows + [stats["mean"], stats["sd"]]
