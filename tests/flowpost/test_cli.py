"""The command line, run as a user runs it: a real `flowpost` process."""

import re
import shutil
import sys

import pytest

from flowpost.data import make_run_file
from tests._progress import run_watched

FLOWPOST = shutil.which("flowpost")


def _run(*args, check=False):
    cmd = [FLOWPOST] if FLOWPOST else [sys.executable, "-m", "flowpost.cli"]
    return run_watched([*cmd, *map(str, args)], check=check)


def test_info_prints_the_counts(tmp_path):
    path = make_run_file(tmp_path / "run.h5", n_frames=7, n_particles=33, dt=0.02)
    out = _run("info", path, check=True).stdout
    assert re.search(r"^frames\s+7 \(t = 0 \.\. 0\.12 s, every 0\.02 s", out, re.M)
    assert re.search(r"^particles\s+33 ", out, re.M)
    assert re.search(r"^schema\s+flowpost 1\.0, H5MD 1\.1", out, re.M)
    assert "brick_substrate: kn 1e+05 N/m, en2 0.53, kt 4.2e+04 N/m, mu 0.46" in out
    assert "kinetic_rotation" in out and "dissipated_bb_tangential" in out
    assert re.search(r"^file\s+.*run\.h5 \([0-9.]+ KiB\)", out, re.M)


@pytest.mark.parametrize("content, message", [
    (None, "no such file"),
    ("not a run\n", "is neither an HDF5 run file nor a LAMMPS"),
])
def test_bad_input_is_one_line_and_status_2(tmp_path, content, message):
    path = tmp_path / "x.h5"
    if content is not None:
        path.write_text(content)
    r = _run("info", path)
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and str(path) in lines[0]
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize("where", ["before", "after"])
def test_debug_shows_the_traceback(tmp_path, where):
    missing = tmp_path / "missing.h5"
    args = ("--debug", "info", missing) if where == "before" else ("info", missing, "--debug")
    r = _run(*args)
    assert r.returncode != 0 and "Traceback" in r.stderr and "RunFileError" in r.stderr


def test_info_imports_nothing_heavy(tmp_path):
    path = make_run_file(tmp_path / "run.h5", n_frames=2, n_particles=3)
    code = ("import sys, flowpost.cli as c; c.main(['info', sys.argv[1]]); "
            "heavy = [m for m in ('numba', 'pyvista', 'vtk', 'flowpost.engine', 'xarray', 'matplotlib', "
            "'dask') if m in sys.modules]; print('HEAVY', heavy)")
    r = run_watched([sys.executable, "-c", code, str(path)], check=True)
    assert "HEAVY []" in r.stdout


def test_help_lists_commands():
    r = _run("--help", check=True)
    assert "info" in r.stdout
    assert _run().returncode == 2
