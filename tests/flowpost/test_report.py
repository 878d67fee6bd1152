"""The report: figures, metrics, index.html; reuse of an analysis; refusals."""

from __future__ import annotations

import csv
import json

import pytest

from flowpost.analysis.pipeline import analyse, save_analysis
from flowpost.data import make_run_file
from flowpost.report import ANALYSIS_NAME, write_report


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    base = tmp_path_factory.mktemp("rep")
    run = make_run_file(base / "run.h5", n_frames=5, n_particles=150, seed=11)
    # fields are left out to keep the test short: the analysis is handed in
    ds = analyse(run, workers=1, field_times=[], progress=False)
    index = write_report(run, base / "out", analysis=ds, progress=False)
    return run, ds, index


def test_report_files(report):
    run, ds, index = report
    out = index.parent
    for name in ("fig4", "fig5", "fig6", "fig7", "fig8", "fig9", "figA1", "figA2"):
        png = out / f"{name}.png"
        assert png.exists() and png.stat().st_size > 5000, name
    page = index.read_text()
    assert "<img src='fig7.png'" in page
    # the scenario is shown
    assert "synthetic run written by flowpost.data.make_run_file" in page
    assert "could not be drawn" not in page
    metrics = json.loads((out / "metrics.json").read_text())["metrics"]
    assert metrics["runout"]["value"] == pytest.approx(float(ds.runout))
    assert metrics["runout"]["unit"] == "m"
    assert metrics["share_bs_tangential"]["value"] == pytest.approx(0.6)
    with open(out / "metrics.csv") as f:
        rows = {r["name"]: r for r in csv.DictReader(f)}
    assert float(rows["volume_ratio_max"]["value"]) == pytest.approx(float(ds.volume_ratio.max()))


def test_existing_report_refused_unless_force(report):
    run, ds, index = report
    with pytest.raises(FileExistsError, match="--force"):
        write_report(run, index.parent, analysis=ds, progress=False)
    assert write_report(run, index.parent, analysis=ds, progress=False, force=True) == index


def test_analysis_of_another_run_refused(tmp_path, report):
    _, ds, _ = report
    other = make_run_file(tmp_path / "other.h5", n_frames=5, n_particles=150, seed=12)
    with pytest.raises(ValueError, match="another run"):
        write_report(other, tmp_path / "o", analysis=ds, progress=False)
    saved = save_analysis(ds, tmp_path / "a.nc")
    with pytest.raises(ValueError, match="another run"):
        write_report(other, tmp_path / "o2", analysis=saved, progress=False)
    # a stale analysis.nc of another run in the report folder is refused too
    (tmp_path / "o3").mkdir()
    save_analysis(ds, tmp_path / "o3" / ANALYSIS_NAME)
    with pytest.raises(ValueError, match="another run"):
        write_report(other, tmp_path / "o3", progress=False)


def test_cached_analysis_is_reused(tmp_path, report):
    run, ds, _ = report
    out = tmp_path / "cached"
    out.mkdir()
    save_analysis(ds, out / ANALYSIS_NAME)
    before = (out / ANALYSIS_NAME).stat().st_mtime_ns
    index = write_report(run, out, progress=False)
    assert (out / ANALYSIS_NAME).stat().st_mtime_ns == before
    assert "Analysis reused" in index.read_text()


def test_run_without_energies(tmp_path):
    run = make_run_file(tmp_path / "noe.h5", n_frames=3, n_particles=100, energy=False)
    ds = analyse(run, workers=1, field_times=[], progress=False)
    index = write_report(run, tmp_path / "r", analysis=ds, progress=False)
    metrics = json.loads((index.parent / "metrics.json").read_text())["metrics"]
    assert metrics["share_bs_tangential"]["value"] is None
    assert metrics["energy_source"]["value"] == "recomputed"
    assert (index.parent / "fig9.png").exists()
