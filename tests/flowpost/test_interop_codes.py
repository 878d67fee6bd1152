"""Each code's real output through the command line, as a user of that code runs it:
``flowpost info`` gives the frame and particle counts that a plain reading of the files gives,
``flowpost analyse`` writes its analysis, and the report renders for Yade, MercuryDPM and
Rockable (docs/interop.md, "Codes x formats").

The counts are read here without flowpost: file names, XML attributes, legacy headers, row
counts, the header lines of MercuryDPM's blocks, Rockable's ``Particles N`` and ``nDriven``.
"""

from __future__ import annotations

import pathlib
import re
import shutil
import sys

import pytest

from tests._progress import run_watched

CORPUS = pathlib.Path(__file__).parents[1] / "data" / "other-codes"
FLOWPOST = shutil.which("flowpost")


def _flowpost(*args, cwd=None):
    cmd = [FLOWPOST] if FLOWPOST else [sys.executable, "-m", "flowpost.cli"]
    return run_watched([*cmd, *map(str, args)], cwd=cwd)


def _rows(text):
    return {line[:12].strip(): line[12:] for line in text.splitlines() if line[:12].strip()}


# -- counts by a plain reading of the files --------------------------------------------------


def _vtu_points(path):
    return int(re.search(r'NumberOfPoints="(\d+)"', path.read_text()).group(1))


def _yade_recorder():
    files = sorted((CORPUS / "yade-vtkrecorder" / "default").glob("*spheres.*.vtu"))
    return len(files), max(_vtu_points(f) for f in files)


def _yade_exporter():
    files = sorted((CORPUS / "yade-vtkexporter").glob("*-spheres-*.vtk"))
    points = [int(re.search(r"^POINTS (\d+)", f.read_text(errors="replace"), re.M).group(1))
              for f in files]
    return len(files), max(points)


def _mercury_data():
    """Blocks of a 3-D .data file: a header of 8 numbers, then as many rows as its first."""
    lines = (CORPUS / "mercurydpm-periodic3d"
             / "TimeDependentPeriodicBoundary3DSelfTest.data").read_text().splitlines()
    k, blocks, n = 0, 0, 0
    while k < len(lines):
        head = lines[k].split()
        assert len(head) == 8, lines[k]
        n = int(head[0])
        blocks += 1
        k += 1 + n
    return blocks, n


def _mercury_vtu():
    files = sorted((CORPUS / "mercurydpm-vtu").glob("*Particle_*.vtu"))
    return len(files), max(_vtu_points(f) for f in files)


def _chrono():
    files = sorted((CORPUS / "chrono-spheres" / "full").glob("*.csv"))
    rows = [len(f.read_text().strip().splitlines()) - 1 for f in files]
    assert len(set(rows)) == 1
    return len(files), rows[0]


def _rockable():
    confs = sorted((CORPUS / "rockable-50-prisms").glob("conf*"))
    text = confs[0].read_text()
    n = int(re.search(r"^Particles (\d+)", text, re.M).group(1))
    driven = int(re.search(r"^nDriven (\d+)", text, re.M).group(1))
    return len(confs), n - driven


def _liggghts_post():
    files = sorted((CORPUS / "liggghts-post" / "post").glob("dump*.liggghts"))
    ids = set()
    for f in files:
        lines = f.read_text().splitlines()
        at = next(k for k, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS"))
        col = lines[at].split()[2:].index("id")
        ids |= {int(float(ln.split()[col])) for ln in lines[at + 1:] if ln.strip()}
    return len(files), len(ids)


# (name, what to pass, options, counts, whether the report is rendered)
CODES = [
    ("yade-vtkrecorder", "yade-vtkrecorder/default", ["--dt", "1e-5", "--axes", "x,z,y",
                                                      "--density", "2600"], _yade_recorder, True),
    ("yade-vtkexporter", "yade-vtkexporter", ["--frame-interval", "0.01", "--axes", "x,z,y",
                                              "--density", "2600"], _yade_exporter, False),
    ("mercurydpm-data", "mercurydpm-periodic3d", ["--density", "2000"], _mercury_data, True),
    ("mercurydpm-vtu", "mercurydpm-vtu", ["--density", "2000"], _mercury_vtu, False),
    ("chrono-csv", "chrono-spheres/full", ["--frame-interval", "0.01", "--density", "2600"],
     _chrono, False),
    ("rockable", "rockable-50-prisms", ["--axes", "x,z,-y", "--evict-radius", "0.5",
                                        "--alpha", "0.5"], _rockable, True),
    ("liggghts-post", "liggghts-post", [], _liggghts_post, False),
]


@pytest.mark.parametrize(("name", "where", "options", "counts", "report"), CODES,
                         ids=[c[0] for c in CODES])
def test_info_analyse_and_report_on_each_codes_output(tmp_path, name, where, options, counts,
                                                      report):
    frames, particles = counts()
    reading = [o for o in options if o not in ("--evict-radius", "--alpha", "0.5")]
    info = _flowpost("info", CORPUS / where, *reading)
    assert info.returncode == 0, info.stderr
    rows = _rows(info.stdout)
    assert rows["frames"].split()[0] == str(frames), info.stdout
    assert rows["particles"].split()[0] == str(particles), info.stdout
    out = tmp_path / f"{name}.nc"
    done = _flowpost("analyse", CORPUS / where, *options, "-o", out, "--workers", "1")
    assert done.returncode == 0, done.stderr
    assert out.is_file() and f"{frames} frames" in done.stdout, done.stdout
    if report:
        page = _flowpost("report", CORPUS / where, *reading, "--analysis", out,
                         "-o", tmp_path / "report", "--workers", "1")
        assert page.returncode == 0, page.stderr
        html = (tmp_path / "report" / "index.html").read_text()
        pngs = sorted((tmp_path / "report").glob("*.png"))
        assert len(pngs) >= 3 and all(p.stat().st_size > 1000 for p in pngs)
        assert all(p.name in html for p in pngs)
