"""ParaView and CSV exports, read back with pyvista and pandas."""

import shutil
import sys

import numpy as np
import pandas as pd
import pytest
import pyvista as pv
import xarray as xr

from flowpost.data import make_run_file
from flowpost.export import export_csv, export_vtk
from flowpost.fronts.eviction import evict_isolated
from flowpost.geometry.alpha import alpha_shape
from flowpost.io import open_run
from tests._progress import run_watched

pv.OFF_SCREEN = True


def _read_pvd(path):
    reader = pv.get_reader(str(path))
    meshes = []
    for t in reader.time_values:
        reader.set_active_time_value(t)
        block = reader.read()
        meshes.append(block[0] if isinstance(block, pv.MultiBlock) else block)
    return np.asarray(reader.time_values), meshes


def test_vtk_time_series_round_trips(tmp_path):
    n, n_frames = 12, 3
    run_path = make_run_file(tmp_path / "run.h5", n_frames=n_frames, n_particles=n, seed=4)
    pvd = export_vtk(run_path, tmp_path / "vtk", alpha=0.05)
    times, meshes = _read_pvd(pvd)
    with open_run(run_path) as run:
        np.testing.assert_allclose(times, run.time)
        for j, mesh in enumerate(meshes):
            assert mesh.n_points == n * 8 and mesh.n_cells == n * 6   # boxes: 8 corners, 6 faces
            for name in ("velocity", "angular_velocity", "speed", "particle"):
                assert name in mesh.cell_data
            fr = run.frame(j)
            # each face carries its particle's values
            p = mesh.cell_data["particle"]
            np.testing.assert_allclose(mesh.cell_data["velocity"], fr.velocity[p])
            np.testing.assert_allclose(mesh.cell_data["speed"],
                                       np.linalg.norm(fr.velocity[p], axis=1))
            # the drawn corners are the run's corners (sharp bricks: no sweep to add)
            np.testing.assert_allclose(np.sort(mesh.points.reshape(-1), axis=0),
                                       np.sort(run.corners(j).reshape(-1)), atol=1e-6)
        etimes, envelopes = _read_pvd(pvd.with_name("envelope.pvd"))
        np.testing.assert_allclose(etimes, run.time)
        # the analysis' envelope: the isolated bricks evicted first (0.03 m), then the alpha shape
        kept = evict_isolated(run.frame(0).position, 0.03)
        expected = alpha_shape(run.corners(0)[kept].reshape(-1, 3), 0.05)
        # a closed outward surface: its enclosed volume is the alpha shape's volume
        np.testing.assert_allclose(envelopes[0].volume, expected.volume, rtol=1e-5)
    substrate = pv.read(pvd.with_name("substrate.vtp"))
    assert substrate.n_cells == 4
    with pytest.raises(FileExistsError, match="bricks.pvd exists"):
        export_vtk(run_path, tmp_path / "vtk")


def test_export_cli_in_a_subprocess(tmp_path):
    run_path = make_run_file(tmp_path / "run.h5", n_frames=4, n_particles=6)
    exe = shutil.which("flowpost") or sys.executable
    cmd = [exe] if exe != sys.executable else [exe, "-m", "flowpost.cli"]
    r = run_watched([*cmd, "export", str(run_path), "--vtk", str(tmp_path / "out"),
                     "--every", "2"])
    assert r.returncode == 0, r.stderr
    assert "bricks.pvd" in r.stdout
    times, meshes = _read_pvd(tmp_path / "out" / "bricks.pvd")
    assert len(meshes) == 2 and times[1] == pytest.approx(0.02)
    r = run_watched([*cmd, "export", str(run_path)])
    assert r.returncode == 2 and "exactly one of --vtk" in r.stderr


def test_csv_export(tmp_path):
    t = np.array([0.0, 0.1, 0.2])
    ds = xr.Dataset(
        {"hull_volume": ("time", [1.0, 2.0, 1.5], {"units": "m^3"}),
         "x_front": ("time", [0.0, 0.3, 0.5], {"units": "m"}),
         "runout": ((), 0.52, {"units": "m"}),
         "density": (("time", "x"), np.arange(6.0).reshape(3, 2), {"units": "1"})},
        coords={"time": ("time", t, {"units": "s"}), "x": [0.005, 0.015]})
    nc = tmp_path / "analysis.nc"
    ds.to_netcdf(nc)
    files = export_csv(nc, tmp_path / "csv")
    assert sorted(f.name for f in files) == ["density.csv", "metrics.csv", "timeseries.csv"]
    series = pd.read_csv(tmp_path / "csv" / "timeseries.csv")
    assert list(series.columns) == ["time [s]", "hull_volume [m^3]", "x_front [m]"]
    np.testing.assert_allclose(series["hull_volume [m^3]"], [1.0, 2.0, 1.5])
    metrics = pd.read_csv(tmp_path / "csv" / "metrics.csv")
    assert metrics.to_dict("records") == [{"name": "runout", "value": 0.52, "unit": "m"}]
    density = pd.read_csv(tmp_path / "csv" / "density.csv")
    assert len(density) == 6 and density["density"].sum() == 15
    with pytest.raises(FileExistsError):
        export_csv(ds, tmp_path / "csv")


def _kept_per_particle(mesh):
    """Each particle's ``kept`` value, from the cell data of its faces."""
    particle = mesh.cell_data["particle"]
    kept = np.full(particle.max() + 1, -1)
    kept[particle] = mesh.cell_data["kept"]
    return kept


def test_the_envelope_is_the_analysis_envelope(tmp_path):
    # the analysis evicts the isolated bricks before its alpha shape; the export must draw that
    # envelope, so that ParaView, the CSV and the report give one volume per frame
    from flowpost.analysis.pipeline import analyse

    run_path = make_run_file(tmp_path / "run.h5", n_frames=6, n_particles=60, seed=3)
    with open_run(run_path) as run:
        ds = analyse(run, workers=1, field_times=[])
    frames = [0, 5]
    assert ds.n_evicted.values[frames].max() > 0      # the test means something only then
    pvd = export_vtk(run_path, tmp_path / "vtk", frames=frames)
    _, bricks = _read_pvd(pvd)
    _, envelopes = _read_pvd(pvd.with_name("envelope.pvd"))
    for j, bricks_j, env in zip(frames, bricks, envelopes, strict=True):
        np.testing.assert_allclose(env.field_data["volume"][0], ds.volume.values[j], rtol=1e-12)
        np.testing.assert_allclose(env.volume, ds.volume.values[j], rtol=1e-5)
        assert env.field_data["alpha"][0] == ds.attrs["alpha"]
        assert env.field_data["evict_radius"][0] == ds.attrs["evict_radius"]
        assert env.field_data["n_kept"][0] == ds.n_kept.values[j]
        assert _kept_per_particle(bricks_j).sum() == ds.n_kept.values[j]
    # without the eviction (--evict-radius 0), the envelope of every brick: larger where the
    # analysis evicted some, and every brick kept
    pvd = export_vtk(run_path, tmp_path / "all", frames=frames, evict_radius=0)
    _, bricks = _read_pvd(pvd)
    _, envelopes = _read_pvd(pvd.with_name("envelope.pvd"))
    for j, bricks_j, env in zip(frames, bricks, envelopes, strict=True):
        assert (_kept_per_particle(bricks_j) == 1).all()
        with open_run(run_path) as run:
            whole = alpha_shape(run.corners(j).reshape(-1, 3), 0.05).volume
        np.testing.assert_allclose(env.field_data["volume"][0], whole, rtol=1e-12)
        if ds.n_evicted.values[j]:
            assert whole > ds.volume.values[j]


def test_export_help_names_the_eviction():
    exe = shutil.which("flowpost")
    cmd = [exe] if exe else [sys.executable, "-m", "flowpost.cli"]
    out = run_watched([*cmd, "export", "--help"], check=True).stdout
    assert "--evict-radius" in out and "evicted first" in " ".join(out.split())


@pytest.mark.parametrize("what", ["truncated", "run file"])
def test_csv_export_of_a_bad_analysis_is_one_line_naming_it(tmp_path, what):
    from flowpost.analysis.pipeline import analyse, save_analysis

    run_path = make_run_file(tmp_path / "run.h5", n_frames=3, n_particles=40)
    if what == "truncated":
        whole = save_analysis(analyse(run_path, workers=1, field_times=[], progress=False),
                              tmp_path / "a.nc")
        bad = tmp_path / "cut.nc"
        data = whole.read_bytes()
        bad.write_bytes(data[: len(data) // 2])
        expected = "is truncated"
    else:
        bad, expected = run_path, "holds no analysis variables"
    exe = shutil.which("flowpost")
    cmd = [exe] if exe else [sys.executable, "-m", "flowpost.cli"]
    r = run_watched([*cmd, "export", str(bad), "--csv", str(tmp_path / "csv")])
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and expected in lines[0], r.stderr
    assert "HDF error" not in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "csv" / "metrics.csv").exists()
