"""The metrics of a run as numbers: the table of an analysis and the deposit row of a run file.

:func:`report_metrics` is the table of an analysis (:func:`flowpost.analyse`): the deposit's
extents and angles, the envelope's volumes, the fronts, when the motion stops and the shares of
the dissipation, with their units (SI; shares are fractions of 1) and descriptions. A report
writes it (``metrics.json``, ``metrics.csv``; :mod:`flowpost.report` renders it),
:mod:`flowpost.validation.validate` and :mod:`flowpost.validation.claims` compare it with the
paper's values. :func:`compare_table` gives the rows of Fig. 10 (``flowpost compare``): the
deposit metrics of each run file (:func:`flowpost.deposit.run_deposit_metrics`) with its case and
slope angle, which :func:`flowpost.plots.fig_10` draws.

Like the other run metrics, this module stands below the pipeline, the figures, the report and
the verdicts: it imports none of them (``tests/test_imports.py``).
"""

from __future__ import annotations

import math
import pathlib

import numpy as np

from flowpost.energy import (
    KINETIC_NAMES,
    MECHANISM_LABELS,
    MECHANISM_WORDS,
    STOP_FRACTION,
    balance_residual,
    stop_time,
)

__all__ = ["report_metrics", "front_arrival_time", "share_away_from_break", "AWAY_FROM_BREAK",
           "run_summary", "compare_table"]


def _scalar(ds, name):
    if name not in ds:
        return None
    v = float(ds[name].values)
    return v if math.isfinite(v) else None


AWAY_FROM_BREAK = 0.2
"""Segments centred farther than this from the break in slope are "away" from it, m (the
paper's first stage on the horizontal plane ends at X = 0.2 m, Sect. 3.3 [24])."""


def front_arrival_time(ds) -> float:
    """When the front X_max(t) first reaches the break in slope ``attrs["transition_x"]``, s,
    interpolated linearly between the frames around the crossing; the first frame's time when it
    starts there, NaN when it never gets there.

    Examples
    --------
    >>> import xarray as xr
    >>> ds = xr.Dataset({"x_max": ("time", [-0.3, -0.1, 0.1])}, coords={"time": [0.5, 0.6, 0.7]})
    >>> round(front_arrival_time(ds), 12)
    0.65
    """
    t, x = ds.time.values, ds.x_max.values - float(ds.attrs.get("transition_x", 0.0))
    reached = np.flatnonzero(np.isfinite(x) & (x >= 0))
    if not len(reached):
        return math.nan
    k = int(reached[0])
    if k == 0 or not np.isfinite(x[k - 1]):
        return float(t[k])
    return float(t[k - 1] + (t[k] - t[k - 1]) * (0 - x[k - 1]) / (x[k] - x[k - 1]))


def share_away_from_break(ds, distance: float = AWAY_FROM_BREAK) -> float | None:
    """Brick-substrate friction's share of the dissipation summed over the X segments whose
    centres lie farther than ``distance`` (m) from the break in slope (Fig. 9b; the paper:
    "around 90 %"); None without the dissipation per segment or without dissipation there.

    Examples
    --------
    >>> import xarray as xr
    >>> seg = xr.DataArray([[9.0, 1.0, 0, 0], [1.0, 9.0, 0, 0], [3.0, 1.0, 0, 0]],
    ...                    dims=("segment", "mechanism"), coords={"segment": [-0.55, 0.05, 0.45],
    ...                    "mechanism": ["bs_tangential", "bb_tangential", "bs_normal", "bb_normal"]})
    >>> share_away_from_break(xr.Dataset({"segment_dissipation": seg}))   # (9 + 3) / (10 + 4)
    0.8571428571428571
    """
    if "segment_dissipation" not in ds:
        return None
    seg = ds.segment_dissipation
    away = np.abs(seg.segment.values - float(ds.attrs.get("transition_x", 0.0))) > distance
    mechs = [str(m) for m in seg.mechanism.values]
    if "bs_tangential" not in mechs or not away.any():
        return None
    values = np.asarray(seg.values, dtype=np.float64)[away]
    total = float(values.sum())
    if not total > 0:
        return None
    return float(values[:, mechs.index("bs_tangential")].sum() / total)


def report_metrics(ds) -> list[tuple[str, float | int | str | None, str, str]]:
    """The metrics table of an analysis (:func:`flowpost.analyse`), one row per metric:
    ``(name, value, unit, description)``, the value None where the analysis lacks it; what a
    report's ``metrics.json`` and ``metrics.csv`` hold, and what ``flowpost validate`` and the
    claims set beside the paper's values."""
    rows = []

    def add(name, value, unit, text):
        if isinstance(value, float) and not math.isfinite(value):
            value = None
        rows.append((name, value, unit, text))

    add("n_frames", int(ds.sizes["time"]), "1", "frames analysed")
    n_all = int(ds.attrs.get("run_n_particles", 0))
    add("n_particles", n_all, "1", "particles in the run, all of them")
    if "n_kept" in ds:
        add("n_kept_final", int(ds.n_kept[-1]), "1",
            "particles the eviction keeps at the last frame: those with another centre within "
            "the eviction radius (Appendix A1); the envelope and the fronts are theirs")
    add("duration", float(ds.time[-1] - ds.time[0]), "s", "time span of the frames")
    for name, unit, text in (
            ("runout", "m", "R, from the break in slope to the deposit's farthest point (its "
                            "particles' corners) at the last frame"),
            ("length", "m", "L, deposit length along X"),
            ("width", "m", "W, deposit width along Z"),
            ("height", "m", "H, deposit height above the substrate"),
            ("x_cm", "m", "X_CM, X of the deposit's centre of mass"),
            ("travel_angle_deg", "degree", "phi_CM, travel angle of the centre of mass"),
            ("fahrboeschung_deg", "degree", "phi_ap, fahrboeschung"),
            ("n_deposit", "1", "particles in the deposit: the largest group of kept particles "
                               "linked by centre distances within the eviction radius at the "
                               "last frame (smaller groups that left the flow are not in it); "
                               "R, L, W, H and X_CM are its")):
        value = _scalar(ds, name)
        add(name, int(value) if name == "n_deposit" and value is not None else value, unit, text)
    ratio = ds.volume_ratio.values
    if np.isfinite(ratio).any():
        k = int(np.nanargmax(ratio))
        add("volume_initial", float(ds.volume[0]), "m^3", "V0, envelope volume at the first frame")
        add("volume_ratio_max", float(ratio[k]), "1", "largest V/V0")
        add("volume_ratio_max_time", float(ds.time[k]), "s", "time of the largest V/V0")
        add("volume_ratio_final", float(ratio[-1]), "1", "V/V0 at the last frame")
    add("volume_final", float(ds.volume[-1]), "m^3", "envelope volume at the last frame")
    if "volume_ratio_nominal" in ds:
        nominal = ds.volume_ratio_nominal.values
        source = ds.volume_nominal.attrs.get("source", "")
        add("volume_nominal", float(ds.volume_nominal), "m^3",
            f"Vn, nominal volume of the release ({source})")
        if np.isfinite(nominal).any():
            add("volume_ratio_nominal_max", float(np.nanmax(nominal)), "1", "largest V/Vn")
            add("volume_ratio_nominal_final", float(nominal[-1]), "1", "V/Vn at the last frame")
    xt = float(ds.attrs.get("transition_x", 0.0))
    if "x_max" in ds:
        add("front_arrival_time", front_arrival_time(ds), "s",
            "when the front X_max reaches the break in slope (interpolated between frames)")
        add("front_final_x", float(ds.x_max[-1]) - xt, "m",
            "front X_max at the last frame, from the break in slope: where the smoothed "
            "x-density of the kept centres falls below the threshold (Appendix A), so behind "
            "the deposit's farthest corner (runout)")
    if "v_front" in ds and np.isfinite(ds.v_front.values).any():
        add("front_velocity_max", float(np.nanmax(ds.v_front.values)), "m/s",
            "largest front velocity")
    if all(k in ds for k in KINETIC_NAMES):
        add("stop_time", stop_time(ds), "s",
            f"from when the kinetic energy stays below {STOP_FRACTION:g} of its peak")
    add("n_evicted_final", int(ds.n_evicted[-1]), "1",
        "particles evicted as isolated at the last frame: those present and not kept "
        "(n_particles - n_kept_final when every particle is present)")
    share = "share of the energy dissipated (a fraction of 1)"
    for key, text in MECHANISM_LABELS.items():
        add(f"share_{key}", _scalar(ds, f"share_{key}"), "1", f"{share}: {text}")
    paper = {f"share_{key}" for key in MECHANISM_LABELS}
    for name in ds.data_vars:
        # A further wall class's shares (e.g. the release box's walls, class "box").
        if (str(name).startswith("share_") and str(name).endswith(("_normal", "_tangential"))
                and name not in paper):
            cls, mech = str(name)[len("share_"):].rsplit("_", 1)
            text = MECHANISM_WORDS[mech]
            add(str(name), _scalar(ds, name), "1", f"{share}: {cls} walls, {text}")
    bs_n, bb_n = _scalar(ds, "share_bs_normal"), _scalar(ds, "share_bb_normal")
    add("share_collisions", None if bs_n is None or bb_n is None else bs_n + bb_n, "1",
        f"{share}: brick-substrate and brick-brick normal damping")
    add("share_bs_tangential_away", share_away_from_break(ds), "1",
        f"brick-substrate friction's share (a fraction of 1) of the dissipation in segments "
        f"centred more than {AWAY_FROM_BREAK:g} m from the break in slope")
    add("dissipated_final", _scalar(ds, "dissipated_final"), "J", "energy dissipated in all")
    released = (float(ds.potential[0] - ds.potential[-1]) if "potential" in ds else math.nan)
    dissipated = _scalar(ds, "dissipated_final")
    add("dissipated_fraction",
        dissipated / released if dissipated is not None and released > 0 else None, "1",
        "energy dissipated / potential energy released")
    if "potential" in ds:
        add("energy_residual", balance_residual(ds), "1",
            "largest |E(t) - E(0)| / energy released")
    add("energy_source", ds.attrs.get("energy_source", "none"), "", "where the energies come from")
    return rows


# -- the deposit row of a run file (Fig. 10, flowpost compare) ------------------------------------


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
    """The row of one open run in the comparison (Fig. 10): ``case`` (from the scenario, or for
    a run of a sweep from the ``sweep.json`` beside it, with its ``seed`` and ``base``),
    ``slope_angle_deg`` (from the scene), ``path`` and the :class:`flowpost.DepositMetrics`
    fields, the deposit linked within ``radius`` (m)."""
    from flowpost.deposit import run_deposit_metrics
    from flowpost.sensitivity import identity_from_sweep

    metrics = run_deposit_metrics(run, radius=radius)
    try:
        scenario = run.scenario_dict
    except ValueError:
        scenario = {}
    row = {"path": str(run.path), "case": _case_name(scenario, pathlib.Path(run.path).stem),
           "slope_angle_deg": float(run.scene.get("slope_angle_deg", math.nan)),
           **metrics.as_dict()}
    ident = identity_from_sweep(run.path)
    if ident.get("case") is not None:
        row.update(case=ident["case"], base=ident.get("base"), seed=ident.get("seed"))
    return row


def compare_table(paths, radius: float = 0.03) -> list[dict]:
    """:func:`run_summary` of every run file in ``paths`` (``radius`` in m): the rows that
    :func:`flowpost.plots.fig_10` draws."""
    from flowpost.io import open_run

    rows = []
    for p in paths:
        with open_run(p) as run:
            rows.append(run_summary(run, radius))
    return rows
