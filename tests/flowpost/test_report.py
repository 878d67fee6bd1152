"""The report: figures, metrics, index.html; reuse of an analysis; refusals."""

from __future__ import annotations

import csv
import json

import pytest

from flowpost.analysis.pipeline import analyse, save_analysis
from flowpost.data import make_run_file
from flowpost.report import ANALYSIS_NAME, summary_rows, write_report
from flowpost.run_metrics import report_metrics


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
    with pytest.raises(FileExistsError, match="pass force=True to overwrite it"):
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


def test_page_opens_with_a_summary_then_figures_then_the_table(report):
    run, ds, index = report
    page = index.read_text()
    at = [page.index(f"<h2>{h}</h2>") for h in ("Summary", "Figures", "Metrics", "Run")]
    assert at == sorted(at)
    assert page.index("<img src='fig4.png'") < at[2]
    # a synthetic run is none of the paper's scenarios: no paper column
    assert "paper (Mollon et al. 2012)" not in page
    # the units, stated once for the page, its figures and files
    assert "fractions of 1" in page and "rad/s" in page
    # the Run block wraps its long lines rather than scrolling sideways
    assert "<pre class='wrap'>" in page and "pre.wrap{white-space:pre-wrap" in page


def test_counts_and_fronts_are_explained(report):
    run, ds, index = report
    metrics = json.loads((index.parent / "metrics.json").read_text())["metrics"]
    n_all, n_kept = metrics["n_particles"]["value"], metrics["n_kept_final"]["value"]
    n_evicted, n_deposit = metrics["n_evicted_final"]["value"], metrics["n_deposit"]["value"]
    assert n_all == 150 and n_kept == int(ds.n_kept[-1])
    # the three counts nest: every particle >= the kept ones >= the deposit
    assert n_kept + n_evicted == n_all and n_deposit <= n_kept
    assert "eviction" in metrics["n_kept_final"]["description"]
    assert "largest group" in metrics["n_deposit"]["description"]
    assert "farthest" in metrics["runout"]["description"]
    assert "x-density" in metrics["front_final_x"]["description"]
    page = index.read_text()
    legend = page[page.index("<h2>Metrics</h2>"):page.index("<table", page.index("<h2>Metrics"))]
    for count in (n_all, n_kept, n_deposit):
        assert f"({count:,})" in legend
    assert "fraction of 1" in metrics["share_bs_tangential"]["description"]


def test_a_reference_run_sets_the_papers_numbers_beside_its_own(tmp_path):
    run = make_run_file(tmp_path / "ref.h5", n_frames=5, n_particles=150, seed=11,
                        name="reference-small")
    ds = analyse(run, workers=1, field_times=[], progress=False)
    index = write_report(run, tmp_path / "r", analysis=ds, progress=False)
    page = index.read_text()
    assert "paper (Mollon et al. 2012)" in page
    rows = {r[0]: r for r in summary_rows(ds, report_metrics(ds))}
    # Sect. 4.2: 66.2 % brick-substrate friction, collisions at most 9.6 %, 6,300 bricks
    assert rows["share_bs_tangential"][3] == "0.662"
    assert rows["share_collisions"][3] == "<= 0.096"
    assert rows["n_particles"][2:4] == ("150", "6,300")
    # the synthetic run books 20 % of its loss as normal damping (15 + 5 %): above the bound
    assert rows["share_collisions"][2] == "0.2 (above the paper's bound)"
    # a volume depends on the release's size: the paper's is named with its brick count
    assert rows["volume_final"][3] == "57 (at 6,300 particles)"


def _cli(*args, **kw):
    import shutil
    import sys

    from tests._progress import run_watched

    exe = shutil.which("flowpost")
    cmd = [exe] if exe else [sys.executable, "-m", "flowpost.cli"]
    return run_watched([*cmd, *map(str, args)], **kw)


def test_a_truncated_analysis_is_one_line_naming_it(tmp_path, report):
    run, ds, _ = report
    whole = save_analysis(ds, tmp_path / "a.nc")
    cut = tmp_path / "cut.nc"
    data = whole.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    r = _cli("report", run, "--analysis", cut, "-o", tmp_path / "rep")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(cut) in lines[0] and "is truncated" in lines[0]
    assert "HDF error" not in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "rep" / "index.html").exists()
