"""Fig. 10 with the seeds' error bars and the case-effect band (flowpost.plots.compare,
``flowpost compare RESULTS.json [--band]``), and a sweep's rows (flowpost.sensitivity): on
hand-made rows whose means and sds are known."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from flowpost import plots, run_metrics, sensitivity
from flowpost.data import make_run_file
from flowpost.plots.compare import fig_10_band

from .test_claims_sensitivity import study_rows
from .test_plots import assert_not_blank

# (case, slope) -> runout of its seeds; the other panels get runout + 1, x 10, x 20
VALUES = {("case0", 37.5): [1.0, 1.2, 1.4], ("case0", 45.0): [2.0, 2.5, 3.0],
          ("case1", 37.5): [0.0, 0.0, 2.0, 2.0], ("case1", 45.0): [1.5],
          ("case2", 37.5): [0.7, 0.8, 1.2], ("case2", 45.0): [1.1, 1.3, 1.2]}
PANEL = {"runout": lambda v: v, "width": lambda v: v + 1.0,
         "travel_angle_deg": lambda v: 10 * v, "fahrboeschung_deg": lambda v: 20 * v}


def _rows():
    rows = [{"case": case, "slope_deg": slope, "seed": k, "status": "done",
             **{q: f(v) for q, f in PANEL.items()}}
            for (case, slope), values in VALUES.items() for k, v in enumerate(values)]
    rows.append({"case": "case2", "slope_deg": 45.0, "seed": 9, "status": "failed",
                 "runout": None})            # a failed run: left out
    return rows


def _bars(ax):
    """label -> (x of the points, y of the points, half-lengths of the error bars)."""
    out = {}
    for c in ax.containers:
        line, _caps, (bars,) = c.lines
        half = [(seg[1, 1] - seg[0, 1]) / 2 for seg in bars.get_segments()]
        out[c.get_label()] = (np.asarray(line.get_xdata(), dtype=float),
                              np.asarray(line.get_ydata(), dtype=float), np.asarray(half))
    return out


def test_fig10_draws_the_seed_mean_and_sd_of_each_cell():
    fig = plots.fig_10(_rows())
    assert len(fig.axes) == 4
    for ax, f in zip(fig.axes, PANEL.values(), strict=True):
        bars = _bars(ax)
        assert set(bars) == {"slope 37.5 deg", "slope 45 deg"}
        for slope in (37.5, 45.0):
            x, y, half = bars[f"slope {slope:g} deg"]
            values = [np.array([f(v) for v in VALUES[(c, slope)]]) for c in
                      ("case0", "case1", "case2")]
            np.testing.assert_allclose(y, [v.mean() for v in values])
            # the bar is +- the sample sd (ddof 1) of the cell's seeds; 0 for a single run
            np.testing.assert_allclose(half, [v.std(ddof=1) if len(v) > 1 else 0.0
                                              for v in values], atol=1e-12)
            # cases in order, the two slopes set a little apart
            assert np.all(np.diff(x) == pytest.approx(1.0))
        assert bars["slope 37.5 deg"][0][0] < bars["slope 45 deg"][0][0] < 0.5
    _, _, half = _bars(fig.axes[0])["slope 45 deg"]
    assert half[0] == pytest.approx(0.5) and half[1] == 0.0          # hand values
    assert "mean +- sd" in fig._suptitle.get_text()
    assert_not_blank(fig)


def test_fig10_band_plots_each_case_effect_in_seed_sds():
    rows = study_rows()
    fig = fig_10_band(rows)
    effects = sensitivity.case_effects(rows)
    for ax, q in zip(fig.axes, sensitivity.FIG10_QUANTITIES, strict=True):
        for slope in (37.5, 45.0, 65.0):
            (line,) = [ln for ln in ax.lines if ln.get_label() == f"slope {slope:g} deg"]
            want = [e["z"] for e in effects if e["quantity"] == q and e["slope_deg"] == slope]
            np.testing.assert_allclose(line.get_ydata(), want)
            assert len(want) == 8                                   # cases 1 .. 8
    # case 7's runout: 0.30 m over a seed sd of 0.01 m
    (line,) = [ln for ln in fig.axes[0].lines if ln.get_label() == "slope 45 deg"]
    assert line.get_ydata()[6] == pytest.approx(30.0)
    assert_not_blank(fig)


def test_compare_on_a_sweep_s_results_writes_fig10_and_the_band(tmp_path, capsys):
    from flowpost.cli import main

    results = tmp_path / "results.json"
    results.write_text(json.dumps({"name": "s", "rows": _rows()}))
    out = tmp_path / "fig10.png"
    assert main(["compare", str(results), "-o", str(out)]) == 0
    assert out.exists() and "18 rows, 17 done" in capsys.readouterr().out
    with open(out.with_suffix(".csv")) as f:
        cells = {(r["case"], float(r["slope_deg"])): r for r in csv.DictReader(f)}
    assert set(cells) == set(VALUES)
    c = cells[("case0", 45.0)]
    assert int(c["n"]) == 3 and float(c["runout_mean"]) == pytest.approx(2.5)
    assert float(c["runout_sd"]) == pytest.approx(0.5)
    assert cells[("case1", 45.0)]["runout_sd"] == ""                # one run: no sd
    # the folder of the sweep does as well as its results file; --band: the case effects
    band = tmp_path / "band.png"
    assert main(["compare", str(tmp_path), "--band", "-o", str(band)]) == 0
    text = capsys.readouterr().out
    assert "z (sd)" in text
    with open(band.with_suffix(".csv")) as f:
        effects = list(csv.DictReader(f))
    # case 2 at 45 deg: (1.2 - 2.5) over the pooled sd of the 45 deg cells (case 0 and 2)
    pooled = np.sqrt((2 * 0.5 ** 2 + 2 * 0.1 ** 2) / 4)
    (e,) = [e for e in effects if e["quantity"] == "runout" and e["case"] == "case2"
            and float(e["slope_deg"]) == 45.0]
    assert float(e["seed_sd"]) == pytest.approx(pooled)
    assert float(e["z"]) == pytest.approx((1.2 - 2.5) / pooled)
    assert main(["compare", str(results), "-o", str(out)]) == 2       # exists: --force


def test_compare_groups_the_seeds_of_a_sweep_s_run_files(tmp_path):
    """Run files of a sweep: the case and seed come from the sweep.json beside them."""
    paths, runs = [], {}
    for seed in range(3):
        name = f"case0-seed{seed}"
        paths.append(make_run_file(tmp_path / f"{name}.h5", n_frames=3, n_particles=40,
                                   seed=seed))
        runs[name] = {"name": name, "case": "case0", "base": "", "seed": seed,
                      "output": f"{name}.h5"}
    (tmp_path / "sweep.json").write_text(json.dumps({"name": "s", "runs": runs}))
    rows = run_metrics.compare_table(paths, radius=0.1)
    assert [(r["case"], r["seed"]) for r in rows] == [("case0", 0), ("case0", 1), ("case0", 2)]
    _, y, half = _bars(plots.fig_10(rows).axes[0])["slope 45 deg"]
    runout = np.array([r["runout"] for r in rows])
    assert y[0] == pytest.approx(runout.mean()) and half[0] == pytest.approx(runout.std(ddof=1))
    assert half[0] > 0


def test_run_row_is_the_run_s_metrics_and_shares(tmp_path):
    import flowpost
    from flowpost.deposit import run_deposit_metrics

    path = make_run_file(tmp_path / "r.h5", n_frames=4, n_particles=60)
    row = sensitivity.run_row(path, radius=0.1)
    with flowpost.open_run(path) as run:
        metrics = run_deposit_metrics(run, radius=0.1).as_dict()
    assert {k: row[k] for k in metrics} == pytest.approx(metrics)
    # the synthetic run books 60/20/15/5 % BS friction/BB friction/BS normal/BB normal
    assert [row[k] for k in sensitivity.SHARE_KEYS] == pytest.approx([0.6, 0.15, 0.2, 0.05])
    assert row["slope_deg"] == 45.0 and row["n_frames"] == 4 and row["engine_version"]
    json.dumps(row, allow_nan=False)                                # None, never NaN


def test_read_rows_says_what_is_wrong(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such results file"):
        sensitivity.read_rows(tmp_path / "gone.json")
    bad = tmp_path / "bad.json"
    for text, match in (("{not json", "is not JSON"), ('{"rows": []}', "holds no rows"),
                        ('[{"case": "case0"}]', "row 0 .* has no slope_deg"),
                        ('[{"slope_deg": 45}]', "has no case")):
        bad.write_text(text)
        with pytest.raises(ValueError, match=match):
            sensitivity.read_rows(bad)
    bad.write_text(json.dumps([{"case": "case0", "slope_deg": 45.0, "runout": 1.0}]))
    assert sensitivity.read_rows(bad)[0]["runout"] == 1.0


# --- the four readings of R and W (docs/validation.md, "Section 5") --------------------------

L_B, H_B, W_B = 0.031, 0.008, 0.015      # a brick: 31 mm along X, 8 mm up, 15 mm along Z


def _deposit_run(path, x_t=0.1, jitter=0.0):
    """A deposit at rest on the plane (two identical frames), transition line at ``x_t``:

    - block A, 12 x 6 bricks, centres 0.025 m apart along X and 0.02 m along Z (linked at 0.03);
    - satellite S, 3 bricks in a row along Z (0.02 m apart) 0.04 m ahead of A's last column:
      linked to A at 0.05 m but not at 0.03 m, too few for the front's threshold (5 a segment);
    - group B, 2 x 2 bricks, 0.3 m ahead of A: more than 2 alpha = 0.1 m from every other
      corner, so in no main mass and a region of the envelope of its own;
    - one lone brick 0.5 m behind: evicted (no centre within 0.03 m).

    ``jitter`` (m): a normal scatter of the centres, for points in general position.
    """
    from flowpost.io import RunWriter, box_shape

    xa = x_t + 0.2 + 0.025 * np.arange(12)
    za = 0.02 * np.arange(6)
    a = [(x, z) for x in xa for z in za]
    s = [(xa[-1] + 0.04, z) for z in (0.0, 0.02, 0.04)]
    b = [(xa[-1] + 0.3 + dx, dz) for dx in (0.0, 0.025) for dz in (0.0, 0.02)]
    lone = [(xa[0] - 0.5, 0.0)]
    xz = np.array(a + s + b + lone)
    pos = np.column_stack([xz[:, 0], np.full(len(xz), H_B / 2), xz[:, 1]])
    pos += np.random.default_rng(1).normal(0.0, jitter, pos.shape)
    n = len(pos)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    scenario = "[time]\ndt = 5e-06\nt_max = 3.0\n"
    with RunWriter(path, [box_shape(L_B, H_B, W_B)], np.zeros(n, int), np.full(n, 0.006),
                   parameters={"scene": {"slope_angle_deg": 45.0, "transition_x": x_t}},
                   scenario_toml=scenario, energy_names=()) as w:
        for k in range(2):
            w.append_frame(k, 0.01 * k, pos, q, np.zeros((n, 3)), np.zeros((n, 3)))
    return path, xa[-1], za[-1], x_t


def _naive_envelope_region(points, alpha):
    """Largest region by volume of the naive alpha tetrahedra (a loop over scipy's Delaunay),
    regions joined through shared faces by a union-find over a dict of faces."""
    from .naive import alpha_tetrahedra

    tets = alpha_tetrahedra(points, alpha)
    parent = list(range(len(tets)))

    def find(i):
        while parent[i] != i:
            i = parent[i]
        return i

    seen = {}
    for t, tet in enumerate(tets):
        for drop in range(4):
            face = tuple(sorted(np.delete(tet, drop)))
            if face in seen:
                parent[find(t)] = find(seen[face])
            else:
                seen[face] = t
    vol = {}
    for t, tet in enumerate(tets):
        a, b, c, d = points[tet]
        vol[find(t)] = vol.get(find(t), 0.0) + abs(np.linalg.det(np.array([b - a, c - a,
                                                                           d - a]))) / 6
    best = max(vol, key=vol.get)
    return np.unique(tets[[find(t) == best for t in range(len(tets))]])


def test_the_four_readings_of_r_and_w_on_a_deposit_of_known_groups(tmp_path):
    path, x_last, z_last, x_t = _deposit_run(tmp_path / "d.h5")
    row = sensitivity.run_row(path)
    # a: the main mass at 0.03 m is block A; R to its farthest corner, W its corners along Z
    assert row["n_deposit"] == 72
    assert row["runout"] == pytest.approx(x_last + L_B / 2 - x_t)
    assert row["width"] == pytest.approx(z_last + W_B)
    # b: at 0.05 m the satellite joins, 0.04 m further
    assert row["n_deposit_main05"] == 75
    assert row["runout_main05"] == pytest.approx(x_last + 0.04 + L_B / 2 - x_t)
    assert row["width_main05"] == pytest.approx(z_last + W_B)
    # c: all but the lone brick kept; the front is A's last column (6 centres a segment; S has
    # 3, B 2), on centres; along Z the rows of A hold 12 or more, so Z_max is A's last row
    assert row["n_front"] == 79
    assert row["runout_front"] == pytest.approx(x_last - x_t)
    assert row["width_front"] == pytest.approx(z_last)
    # d: A and S are one region of the envelope (9 mm apart), B another, smaller one
    assert row["n_envelope"] == 75
    assert row["runout_envelope"] == pytest.approx(x_last + 0.04 + L_B / 2 - x_t)
    assert row["width_envelope"] == pytest.approx(z_last + W_B)
    # the scale of the row: the scenario's dt and t_max
    assert row["dt"] == 5e-6 and row["t_max"] == 3.0 and row["n_particles"] == 80
    json.dumps(row, allow_nan=False)


def test_the_envelope_reading_is_the_naive_largest_region(tmp_path):
    import flowpost

    # scattered by 0.2 mm (the groups' gaps are 5 mm or more): general position, so that
    # scipy's Delaunay has no flat tetrahedra to leave out
    path, *_ = _deposit_run(tmp_path / "d.h5", jitter=2e-4)
    with flowpost.open_run(path) as run:
        got = sensitivity.deposit_readings(run)
        corners = run.corners(-1)[:-1]                 # the lone brick (last) is evicted
        x_t = float(run.scene["transition_x"])
    pts = corners.reshape(-1, 3)
    region = _naive_envelope_region(pts, sensitivity.READING_ALPHA)
    assert got["runout_envelope"] == pytest.approx(pts[region, 0].max() - x_t)
    assert got["width_envelope"] == pytest.approx(np.ptp(pts[region, 2]))
    assert got["n_envelope"] == len(np.unique(region // 8)) == 75


def test_reading_keys_by_name_or_letter():
    assert sensitivity.reading_keys("a") == ("main03", "runout", "width", "n_deposit")
    assert sensitivity.reading_keys("Envelope")[0] == "envelope"
    assert [sensitivity.reading_keys(k)[0] for k in "abcd"] == list(sensitivity.READINGS)
    with pytest.raises(ValueError, match="reading is 'e'; expected one of a .main03."):
        sensitivity.reading_keys("e")
