"""flowpost analyse / plot / report / compare, run as a user would (in a subprocess)."""

from __future__ import annotations

import json
import sys

import pytest

from flowpost.data import make_run_file
from tests._progress import run_watched


def flowpost(*args, cwd):
    return run_watched([sys.executable, "-m", "flowpost.cli", *map(str, args)], cwd=cwd)


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    make_run_file(d / "run.h5", n_frames=4, n_particles=120, seed=2)
    make_run_file(d / "other.h5", n_frames=4, n_particles=120, seed=3)
    return d


def test_analyse_plot_report_compare(workdir):
    r = flowpost("analyse", "run.h5", "--workers", "1", "--fields", "0", cwd=workdir)
    assert r.returncode == 0, r.stderr
    assert (workdir / "run_analysis.nc").exists()
    assert "runout" in r.stdout

    # the output exists: refused, one line on stderr, exit 2
    r = flowpost("analyse", "run.h5", "--workers", "1", "--fields", "0", cwd=workdir)
    assert r.returncode == 2
    assert "--force" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = flowpost("analyse", "run.h5", "-o", "a.h5", "--workers", "1", "--fields", "0",
                 "--alpha", "0.06", cwd=workdir)
    assert r.returncode == 0, r.stderr
    import xarray as xr

    assert xr.load_dataset(workdir / "a.h5").attrs["alpha"] == 0.06

    # plot reuses run_analysis.nc (it matches the run)
    r = flowpost("plot", "run.h5", "fig7", "-o", "v.png", cwd=workdir)
    assert r.returncode == 0, r.stderr
    assert (workdir / "v.png").stat().st_size > 5000

    r = flowpost("report", "run.h5", "-o", "rep", "--analysis", "run_analysis.nc", cwd=workdir)
    assert r.returncode == 0, r.stderr
    assert (workdir / "rep" / "index.html").exists()
    metrics = json.loads((workdir / "rep" / "metrics.json").read_text())["metrics"]
    assert metrics["n_frames"]["value"] == 4

    r = flowpost("report", "other.h5", "-o", "rep2", "--analysis", "run_analysis.nc",
                 cwd=workdir)
    assert r.returncode == 2
    assert "another run" in r.stderr

    r = flowpost("compare", "run.h5", "other.h5", "-o", "cmp.png", cwd=workdir)
    assert r.returncode == 0, r.stderr
    assert (workdir / "cmp.png").exists() and (workdir / "cmp.csv").exists()
    assert r.stdout.count("synthetic") == 2


@pytest.mark.parametrize("args, message", [
    (("analyse", "missing.h5"), "no such file"),
    (("analyse", "run.h5", "-o", "out.txt"), ".nc or .h5"),
    (("analyse", "run.h5", "--alpha", "-1", "-o", "x.nc"), "alpha"),
    (("analyse", "run.h5", "--smooth", "0.03", "-o", "x.nc"), "--smooth"),
    (("analyse", "run.h5", "--smooth", "0.03,-1", "-o", "x.nc"), "--smooth"),
    (("plot", "run.h5", "fig7", "-o", "p.txt"), "expected .png"),
    (("compare", "missing.h5", "-o", "c2.png"), "no such file"),
])
def test_bad_input_exit_2(workdir, args, message):
    r = flowpost(*args, cwd=workdir)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr
