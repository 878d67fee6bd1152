"""The corpus of other codes' files (tests/data/other-codes/): each is regenerated exactly by its
script, `flowpost info` says what a hand reading of the file says, and one analysed quantity
matches a value derived by hand, in SI."""

import importlib.util
import pathlib
import shutil
import sys

import h5py
import numpy as np

from flowpost.analysis.pipeline import analyse, from_first_particles
from flowpost.io import open_run
from tests._progress import run_watched

CORPUS = pathlib.Path(__file__).parents[1] / "data" / "other-codes"
FLOWPOST = shutil.which("flowpost")
AMU = 1e-3 / 6.02214076e23          # kg, one g/mol


def _info(*args):
    cmd = [FLOWPOST] if FLOWPOST else [sys.executable, "-m", "flowpost.cli"]
    r = run_watched([*cmd, "info", *map(str, args)])
    assert r.returncode == 0, r.stderr
    return r.stdout


def _rows(text):
    """`info` rows as {key: text} (continuation rows, with an empty key, are left out)."""
    return {line[:12].strip(): line[12:] for line in text.splitlines() if line[:12].strip()}


def test_the_script_regenerates_the_text_files_exactly(tmp_path):
    spec = importlib.util.spec_from_file_location("make_corpus", CORPUS / "make_corpus.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main(tmp_path)
    for name in ("liggghts-chute/dump.chute", "liggghts-chute/log.liggghts",
                 "lammps-real/dump.argon"):
        assert (tmp_path / name).read_bytes() == (CORPUS / name).read_bytes(), name
    with h5py.File(tmp_path / "h5md-nm-ps/trajectory.h5md") as a, \
            h5py.File(CORPUS / "h5md-nm-ps/trajectory.h5md") as b:
        for where in ("particles/trajectory/position/value", "particles/trajectory/velocity/value",
                      "particles/trajectory/position/time"):
            np.testing.assert_array_equal(a[where][()], b[where][()])
            assert a[where].attrs.get("unit") == b[where].attrs.get("unit")


def test_liggghts_chute(tmp_path):
    """27 spheres, r = 2 mm, 2500 kg/m^3 (mass in the dump), vx = 0.5 m/s; timestep 1e-5 s from
    log.liggghts; the first frame (before insertion) is empty."""
    path = CORPUS / "liggghts-chute" / "dump.chute"
    rows = _rows(_info(path))
    # frames every 1000 steps x 1e-5 s = 0.01 s, steps 0 .. 3000
    assert rows["frames"] == "4 (t = 0 .. 0.03 s, every 0.01 s; steps 0 .. 3000)"
    assert rows["time"] == "from timestep x 1e-05 s (timestep 1e-05 in log.liggghts)"
    assert rows["empty"] == "1 frame with no particles (0); analyses skip it"
    # 27 x 2500 x 4/3 pi (0.002)^3 = 27 x 8.3776e-5 kg = 2.262e-3 kg
    assert rows["particles"] == "27 (total mass 0.002262 kg)"
    assert rows["schema"].startswith("LAMMPS/LIGGGHTS text dump, columns id type type x y z")
    assert "units" not in rows                       # units si: nothing converted
    with open_run(path) as run:
        ds = analyse(run, workers=1, field_times=[], bin_width=0.005, evict_radius=0.01)
    # kinetic energy along x: 27 x 1/2 x m x 0.5^2, m = 2500 x 4/3 pi 0.002^3
    m = 2500 * 4 / 3 * np.pi * 0.002**3
    np.testing.assert_allclose(ds.kinetic_x.values[1:], 27 * 0.5 * m * 0.25, rtol=1e-9)
    assert np.isnan(ds.kinetic_x.values[0]) and np.isnan(ds.volume.values[0])
    # alpha 0.05 m >> the cloud: the envelope is the convex hull of each sphere's six axis points,
    # the Minkowski sum of the lattice's cube (a = 10 mm) and an octahedron (r = 2 mm):
    # a^3 + 6 a^2 r + 6 a r^2 + 4/3 r^3 (cube, faces pushed out, edges, corners)
    a, r = 0.01, 0.002
    np.testing.assert_allclose(ds.volume.values[1:], a**3 + 6 * a**2 * r + 6 * a * r**2
                               + 4 / 3 * r**3, rtol=1e-9)
    # the lattice moves rigidly: its envelope keeps its volume, V0 from the first full frame
    np.testing.assert_allclose(ds.volume_ratio.values[1:], 1.0, rtol=1e-9)
    # figures start at the first frame with particles
    trimmed = from_first_particles(ds)
    np.testing.assert_allclose(trimmed.time.values, [0.01, 0.02, 0.03])


def test_lammps_units_real(tmp_path):
    """Two argon atoms (39.948 g/mol) at vx = 0.002 Å/fs, ITEM: TIME in fs, positions in Å."""
    path = CORPUS / "lammps-real" / "dump.argon"
    rows = _rows(_info(path, "--radius", "1.7e-10"))
    assert rows["units"] == "LAMMPS units real (from the dump's ITEM: UNITS), converted to SI"
    # ITEM: TIME 0, 1000, 2000 fs = 0 .. 2e-12 s
    assert rows["frames"] == "3 (t = 0 .. 2e-12 s, every 1e-12 s; steps 0 .. 1000)"
    # 2 x 39.948 g/mol = 2 x 6.6335e-26 kg = 1.327e-25 kg
    assert rows["particles"] == "2 (total mass 1.327e-25 kg)"
    with open_run(path, radius=1.7e-10) as run:
        # x of atom 1 at t = 2000 fs: 10 + 0.002 x 2000 = 14 Å
        np.testing.assert_allclose(run.frame(2).position[0], [14e-10, 20e-10, 5e-10], rtol=1e-12)
        ds = analyse(run, workers=1, field_times=[], alpha=1e-8, evict_radius=1e-8,
                     bin_width=2e-11)
    # 0.002 Å/fs = 0.002 x 1e-10 m / 1e-15 s = 200 m/s; 2 x 1/2 x m v^2
    np.testing.assert_allclose(ds.kinetic_x.values, 2 * 0.5 * 39.948 * AMU * 200.0**2,
                               rtol=1e-9)


def test_h5md_nanometres_and_picoseconds(tmp_path):
    """Three particles 1 nm apart moving at 2 nm/ps; times in ps (float32, as MDAnalysis)."""
    path = CORPUS / "h5md-nm-ps" / "trajectory.h5md"
    rows = _rows(_info(path, "--radius", "1e-10", "--density", "1000"))
    assert rows["schema"] == ("H5MD 1.1 from another code (not a flowpost run file), written by "
                              "MDAnalysis 2.7.0")
    assert rows["units"] == "nm, nm ps-1, ps converted to SI"
    # 0, 0.5, 1 ps
    assert rows["frames"] == "3 (t = 0 .. 1e-12 s, every 5e-13 s; steps 0 .. 500)"
    with open_run(path, radius=1e-10, density=1000.0) as run:
        # particle 2 at frame 2: (2 + 2 x 1, 1, 1) nm
        np.testing.assert_allclose(run.frame(2).position[2], [4e-9, 1e-9, 1e-9], rtol=1e-12)
        ds = analyse(run, workers=1, field_times=[], alpha=1e-8, evict_radius=2e-9,
                     bin_width=2e-10)
    # 2 nm/ps = 2e-9 / 1e-12 = 2000 m/s; m = 1000 x 4/3 pi (1e-10)^3; 3 x 1/2 x m v^2
    m = 1000 * 4 / 3 * np.pi * 1e-30
    np.testing.assert_allclose(ds.kinetic_x.values, 3 * 0.5 * m * 2000.0**2, rtol=1e-6)
