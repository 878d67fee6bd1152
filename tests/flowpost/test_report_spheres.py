"""Reports of other codes' sphere runs: spheres drawn as spheres, particles that leave the domain
(NaN rows, or rows missing from a dump), mixed shapes, and a figure that fails loudly."""

from __future__ import annotations

import json
import math
import shutil
import sys

import matplotlib.image as mpimg
import numpy as np
import pytest
import xarray as xr

from flowpost.analysis.pipeline import analyse
from flowpost.data import make_sphere_run
from flowpost.io import RunWriter, box_shape, open_run
from flowpost.io.readers import sphere_shape
from flowpost.plots import FIGURES
from flowpost.plots.envelope import fig_A2
from flowpost.plots.views import render_frame
from tests._progress import run_watched
from tests.flowpost.test_readers import write_dump

RADIUS = 0.005           # m, the synthetic H5MD run's spheres
N_SPHERES, N_REMOVED, N_FRAMES = 300, 30, 10
SPHERE_QUADS = 8 * 4     # faces of one sphere in Fig. A2 (8 longitudes x 4 latitudes)
DT_LAMMPS = 2e-5         # s, the dump's time step
EVERY = 2500             # steps between dumped frames (0.05 s)


def _flowpost(*args):
    exe = shutil.which("flowpost")
    cmd = [exe] if exe else [sys.executable, "-m", "flowpost.cli"]
    return run_watched([*cmd, *map(str, args)])


def _coloured(png, rows=(0.0, 1.0), cols=(0.0, 1.0)) -> float:
    """Fraction of saturated (not black, grey or white) pixels in a region of an image, given
    as fractions of its height and width: text, axes and frames are grey, data is coloured."""
    rgb = mpimg.imread(png)[..., :3]
    h, w = rgb.shape[:2]
    part = rgb[int(rows[0] * h): int(rows[1] * h), int(cols[0] * w): int(cols[1] * w)]
    return float(((part.max(axis=2) - part.min(axis=2)) > 0.15).mean())


def _check_drawn(out):
    """Every figure of a report folder drawn, with content where its data goes."""
    page = (out / "index.html").read_text()
    assert "could not be drawn" not in page
    assert json.loads((out / "metrics.json").read_text())["missing_figures"] == {}
    for name in FIGURES:
        png = out / f"{name}.png"
        assert png.exists(), name
        grey = mpimg.imread(png)[..., :3].mean(axis=2)
        assert grey.std() > 0.05, f"{name} is blank"
    # the particles themselves, not only the colour bar (the right 15 % of Fig. 4) or the
    # panels' frames: an empty render would leave the views white
    assert _coloured(out / "fig4.png", cols=(0.0, 0.85)) > 0.002
    assert _coloured(out / "figA2.png", rows=(0.0, 0.5), cols=(0.0, 0.5)) > 0.005


# -- a synthetic H5MD sphere run whose particles leave mid-run ---------------------------------


@pytest.fixture(scope="module")
def sphere_run(tmp_path_factory):
    base = tmp_path_factory.mktemp("spheres")
    path = make_sphere_run(base / "spheres.h5", n_frames=N_FRAMES, n_particles=N_SPHERES,
                           radius=RADIUS, n_removed=N_REMOVED, seed=4)
    r = _flowpost("analyse", path, "-o", base / "a.nc", "--radius", RADIUS, "--workers", 1,
                  "--fields", 2)
    assert r.returncode == 0, r.stderr
    return path, base / "a.nc"


def test_sphere_run_with_absent_particles_reports_every_figure(sphere_run, tmp_path):
    path, analysis = sphere_run
    with xr.open_dataset(analysis) as ds:
        # the NaN rows are absent particles: neither kept nor evicted
        present = ds.n_kept.values + ds.n_evicted.values
    half = N_FRAMES // 2
    np.testing.assert_array_equal(present, [N_SPHERES] * half + [N_SPHERES - N_REMOVED] * half)
    r = _flowpost("report", path, "-o", tmp_path / "rep", "--analysis", analysis,
                  "--radius", RADIUS)
    assert r.returncode == 0, r.stderr
    assert "could not be drawn" not in r.stderr
    _check_drawn(tmp_path / "rep")


def test_fig_A2_draws_every_kept_sphere(sphere_run):
    path, analysis = sphere_run
    ds = xr.load_dataset(analysis)
    with open_run(path, radius=RADIUS) as run:
        fig = fig_A2(ds, run=run)
    fig.draw_without_rendering()           # 3-D collections project their polygons on drawing
    (quads,) = fig.axes[0].collections
    # the analysis' count of kept particles at the last frame: the figure keeps the same ones
    assert len(quads.get_paths()) == int(ds.n_kept[-1]) * SPHERE_QUADS
    assert fig.axes[0].get_title() == "(a) spheres"
    assert f"{N_REMOVED} absent" in fig.get_suptitle()


def test_render_frame_draws_spheres_and_skips_absent_ones(sphere_run):
    path, _ = sphere_run
    with open_run(path, radius=RADIUS) as run:
        img = render_frame(run, N_FRAMES - 1, (0.0, 2.0), window_size=(300, 200))
    assert img.shape == (200, 300, 3)
    # white background; the run has no substrate, so every other pixel is a sphere
    assert (img.min(axis=2) < 250).mean() > 0.005


# -- a LAMMPS dump of spheres of two sizes, inserted late and deleted on leaving -----------------


def _sliding_spheres_dump(path, n=240, n_frames=10, velocities=True, seed=5):
    """A LAMMPS `dump custom` of spheres of radius 4 and 6 mm (types 1 and 2) released as a block
    on a 45-degree slope meeting a flat at x = 0, in a code whose gravity is along -z (flowpost's
    axes x, z, y). Each slides along +x at a speed decaying to zero at the last frame, keeping its
    height above the substrate. The last 20 ids are inserted at frame 2; 25 others are deleted
    (leaving the domain) from the middle frame on. Returns the number of spheres per frame."""
    rng = np.random.default_rng(seed)
    ids = np.arange(1, n + 1)
    kind = 1 + (rng.random(n) < 0.4)
    radius = np.where(kind == 1, 0.004, 0.006)
    x0 = -0.3 + 0.2 * rng.random(n)
    y = (rng.random(n) - 0.5) * 0.15
    h = radius + 0.05 * rng.random(n)
    v0 = 1.0 + rng.random(n)
    late = ids > n - 20
    leaving = np.zeros(n, bool)
    leaving[rng.choice(n - 20, 25, replace=False)] = True
    dt_frame = EVERY * DT_LAMMPS
    t_end = dt_frame * (n_frames - 1)
    columns = ["id", "type", "x", "y", "z", "radius", "mass"]
    if velocities:
        columns[5:5] = ["vx", "vy", "vz", "omegax", "omegay", "omegaz"]
    frames, counts = [], []
    for k in range(n_frames):
        t = k * dt_frame
        x = x0 + v0 * (t - t * t / (2 * t_end))
        vx = v0 * (1 - t / t_end)
        z = np.maximum(-x, 0.0) + h
        vz = np.where(x < 0, -vx, 0.0)
        here = ~((late & (k < 2)) | (leaving & (k >= n_frames // 2)))
        rows = []
        for j in np.flatnonzero(here):
            row = [int(ids[j]), int(kind[j]), x[j], y[j], z[j], radius[j],
                   2500.0 * 4 / 3 * math.pi * radius[j] ** 3]
            if velocities:
                row[5:5] = [vx[j], 0.0, vz[j], 0.0, vx[j] / radius[j], 0.0]
            rows.append(row)
        frames.append((k * EVERY, [rows[j] for j in rng.permutation(len(rows))]))
        counts.append(len(rows))
    write_dump(path, frames, columns, box=((-0.5, 1.0), (-0.2, 0.2), (0.0, 0.5)))
    return counts


def test_lammps_sphere_dump_reports_every_figure(tmp_path):
    dump = tmp_path / "flow.dump"
    counts = _sliding_spheres_dump(dump)
    common = ["--dt", DT_LAMMPS, "--axes", "x,z,y"]
    r = _flowpost("analyse", dump, "-o", tmp_path / "a.nc", "--workers", 1, "--fields", 2,
                  *common)
    assert r.returncode == 0, r.stderr
    with xr.open_dataset(tmp_path / "a.nc") as ds:
        np.testing.assert_array_equal(ds.n_kept + ds.n_evicted, counts)
    r = _flowpost("report", dump, "-o", tmp_path / "rep", "--analysis", tmp_path / "a.nc",
                  *common)
    assert r.returncode == 0, r.stderr
    _check_drawn(tmp_path / "rep")


def test_missing_data_is_not_a_failure(tmp_path):
    """A dump without velocities: no energies, no speeds; the figures say so and the report
    succeeds (exit 0), its analysis computed by the report itself."""
    dump = tmp_path / "still.dump"
    _sliding_spheres_dump(dump, n=80, n_frames=4, velocities=False)
    r = _flowpost("report", dump, "-o", tmp_path / "rep", "--workers", 1, "--dt", DT_LAMMPS,
                  "--axes", "x,z,y")
    assert r.returncode == 0, r.stderr
    metrics = json.loads((tmp_path / "rep" / "metrics.json").read_text())
    assert metrics["metrics"]["energy_source"]["value"] == "none"
    _check_drawn(tmp_path / "rep")


# -- a figure that cannot be drawn -----------------------------------------------------------


def test_failed_figure_is_named_and_fails_the_report(sphere_run, tmp_path):
    path, analysis = sphere_run
    # an analysis file that lost the deposit envelope's triangles: Fig. 5 cannot be drawn
    broken = tmp_path / "broken.nc"
    xr.load_dataset(analysis).drop_vars("deposit_surface_faces").to_netcdf(broken)
    for allow, status in (([], 1), (["--allow-missing"], 0)):
        out = tmp_path / f"rep{status}"
        r = _flowpost("report", path, "-o", out, "--analysis", broken, "--radius", RADIUS,
                      *allow)
        assert r.returncode == status, r.stderr
        assert "fig5 could not be drawn: AttributeError" in r.stderr
        page = (out / "index.html").read_text()
        assert "<b>fig5</b> could not be drawn: AttributeError" in page
        assert "1 figure(s) could not be drawn: fig5" in page
        missing = json.loads((out / "metrics.json").read_text())["missing_figures"]
        assert list(missing) == ["fig5"]
        # the others are still drawn
        assert all((out / f"{name}.png").exists() for name in FIGURES if name != "fig5")
        assert not (out / "fig5.png").exists()
    assert "--allow-missing" in _flowpost("report", path, "-o", tmp_path / "again", "--analysis",
                                          broken, "--radius", RADIUS).stderr


# -- bricks and spheres in one flowpost run ----------------------------------------------------


def _mixed_run(path, n_frames=3):
    """A flowpost run of 4 x 3 x 4 bricks and as many spheres of radius 6 mm interleaved in one
    block (0.04 m pitch, well within the eviction radius: nothing is evicted), moving along +X."""
    brick = box_shape(0.031, 0.008, 0.015)
    ball = sphere_shape(0.006, 1700.0 * 4 / 3 * math.pi * 0.006**3)
    ix, iy, iz = np.meshgrid(np.arange(8), np.arange(3), np.arange(4), indexing="ij")
    p0 = np.column_stack([ix.ravel(), iy.ravel(), iz.ravel()]) * 0.02 + [-0.3, 0.3, -0.04]
    species = (ix.ravel() % 2).astype(np.int64)           # bricks and spheres alternate along X
    mass = np.where(species == 0, 1700.0 * brick.volume, 1700.0 * ball.volume)
    n = len(p0)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    with RunWriter(path, [brick, ball], species, mass, energy_names=()) as w:
        for k in range(n_frames):
            v = np.tile([1.0, 0.0, 0.0], (n, 1))
            w.append_frame(k, 0.05 * k, p0 + v * 0.05 * k, q, v, np.zeros((n, 3)))
    return int((species == 0).sum()), int((species == 1).sum())


def test_mixed_bricks_and_spheres(tmp_path):
    n_bricks, n_balls = _mixed_run(tmp_path / "mixed.h5")
    with open_run(tmp_path / "mixed.h5") as run:
        ds = analyse(run, workers=1, field_times=[], progress=False)
        assert int(ds.n_evicted.max()) == 0
        fig = fig_A2(ds, run=run)
        fig.draw_without_rendering()
        polys, quads = fig.axes[0].collections
        assert len(polys.get_paths()) == n_bricks * 6          # six faces a brick
        assert len(quads.get_paths()) == n_balls * SPHERE_QUADS
        assert fig.axes[0].get_title() == "(a) particles"
        fig4 = FIGURES["fig4"](ds, run=run)
    fig4.savefig(tmp_path / "fig4.png", dpi=60)
    assert _coloured(tmp_path / "fig4.png", cols=(0.0, 0.85)) > 0.002
