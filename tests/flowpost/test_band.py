"""Seed bands: mean +- sd across runs of V/V0(t), the fronts and the shares (`compare --band`)."""

import csv
import shutil
import sys

import numpy as np
import pytest
import xarray as xr

from flowpost.data import make_run_file
from flowpost.plots.compare import band_series, fig_band
from flowpost.validation.validate import band_table
from tests._progress import run_watched

FLOWPOST = shutil.which("flowpost")


def _ds(k, n=11, t_end=1.0):
    t = np.linspace(0.0, t_end, n)
    return xr.Dataset({"volume": ("time", 0.04 * (1 + k * t)), "volume_ratio": ("time", 1 + k * t),
                       "x_max": ("time", np.where(t > 0.3, t - 0.5 + 0.1 * k, np.nan)),
                       "x_min": ("time", t - 0.9), "n_evicted": ("time", np.zeros(n, int)),
                       "share_bs_tangential": ((), 0.5 + 0.1 * k)}, coords={"time": t})


def test_band_series_by_hand():
    # V/V0 = 1 + k t for k = 1, 2, 3: mean 1 + 2 t, sd of (t, 2t, 3t) = t
    s = band_series([_ds(1), _ds(2), _ds(3)])
    t = s["time"]
    mean, sd, n = s["volume_ratio"]
    np.testing.assert_allclose(mean, 1 + 2 * t)
    np.testing.assert_allclose(sd, t, atol=1e-12)
    assert n.tolist() == [3] * 11
    # the front is undefined until 0.3 s: no run counts there
    mean, sd, n = s["x_max"]
    assert np.all(n[t <= 0.3] == 0) and np.all(np.isnan(mean[t <= 0.3]))
    np.testing.assert_allclose(mean[t > 0.35], (t - 0.5 + 0.2)[t > 0.35])


def test_a_run_that_stopped_earlier_holds_its_last_value():
    short = _ds(1, n=6, t_end=0.5)                        # ends at 0.5 s with V/V0 = 1.5
    s = band_series([_ds(3), short])
    mean, sd, n = s["volume_ratio"]
    # at 1.0 s: (1 + 3) and the held 1.5 -> mean 2.75, sd |4 - 1.5| / sqrt(2)
    assert mean[-1] == pytest.approx(2.75)
    assert sd[-1] == pytest.approx(2.5 / np.sqrt(2))
    with pytest.raises(ValueError, match="analyses is empty"):
        band_series([])


def test_band_table_gives_each_run_and_the_spread():
    rows = band_table([_ds(1), _ds(3)], labels=["a", "b"])
    assert [r["run"] for r in rows] == ["a", "b", "mean", "sd"]
    # final V/V0: 2 and 4 -> mean 3, sd sqrt(2)
    assert rows[2]["volume_ratio_final"] == pytest.approx(3.0)
    assert rows[3]["volume_ratio_final"] == pytest.approx(np.sqrt(2))
    assert rows[2]["share_bs_tangential"] == pytest.approx(0.7)
    assert rows[2]["share_bb_tangential"] is None          # no run has it


def test_band_figure_draws_mean_and_sd():
    fig = fig_band([_ds(1), _ds(2), _ds(3)])
    a, b, c = fig.axes
    means = [ln for ln in a.lines if "mean +- sd of 3 runs" in ln.get_label()]
    assert len(means) == 1
    t = np.linspace(0, 1, 11)
    np.testing.assert_allclose(means[0].get_ydata(), 1 + 2 * t)
    # the sd band spans mean - t .. mean + t
    verts = a.collections[0].get_paths()[0].vertices
    assert verts[:, 1].max() == pytest.approx(1 + 3 * 1.0)
    bars = c.patches
    assert bars[0].get_height() == pytest.approx(0.7)     # BS friction mean


def test_cli_compare_band(tmp_path):
    runs = [make_run_file(tmp_path / f"s{k}.h5", n_frames=4, n_particles=50, seed=k)
            for k in (1, 2)]
    cmd = [FLOWPOST] if FLOWPOST else [sys.executable, "-m", "flowpost.cli"]
    out = tmp_path / "band.png"
    r = run_watched([*cmd, "compare", "--band", *map(str, runs), "-o", str(out),
                     "--workers", "1"])
    assert r.returncode == 0, r.stderr
    assert out.stat().st_size > 5000
    with open(out.with_suffix(".csv")) as f:
        rows = list(csv.DictReader(f))
    assert [row["run"] for row in rows] == [*map(str, runs), "mean", "sd"]
    # make_run_file books 60 % to BS friction in every run: mean 0.6, sd 0
    assert float(rows[2]["share_bs_tangential"]) == pytest.approx(0.6)
    assert float(rows[3]["share_bs_tangential"]) == pytest.approx(0.0, abs=1e-12)
    assert "share_bs_tangential" in r.stdout and "over 2 runs" in r.stdout
    again = run_watched([*cmd, "compare", "--band", *map(str, runs), "-o", str(out)])
    assert again.returncode == 2 and "exists; pass --force" in again.stderr
    missing = run_watched([*cmd, "compare", "--band", str(tmp_path / "no.h5"), "-o",
                           str(tmp_path / "x.png")])
    assert missing.returncode == 2 and "no.h5: no such run or analysis file" in missing.stderr
