"""Another code's run end to end: a LAMMPS dump through `flowpost analyse` and `report`."""

import json
import shutil
import sys

import numpy as np
import pytest
import xarray as xr

from tests._progress import run_watched
from tests.flowpost.test_readers import write_dump

SPEED = 1.0      # m/s along the input x (the flow)
DT_DUMP = 0.01   # s between frames


def _flowing_block(path):
    """An 8 x 4 x 4 block of 5 mm spheres 10 mm apart moving along x at SPEED, in a code whose
    gravity is along -z (so flowpost's axes are x, z, y); particle 7 is deleted after frame 4."""
    ix, iy, iz = np.meshgrid(np.arange(8), np.arange(4), np.arange(4), indexing="ij")
    base = np.column_stack([ix.ravel(), iy.ravel(), iz.ravel()]) * 0.01 + [-0.2, 0.0, 0.05]
    ids = np.arange(1, len(base) + 1)
    rng = np.random.default_rng(3)
    frames = []
    for k in range(12):
        pos = base + [SPEED * k * DT_DUMP, 0, 0]
        rows = [[int(i), 1, *p, SPEED, 0.0, 0.0, 0.005, 0.001]
                for i, p in zip(ids, pos, strict=True) if not (i == 7 and k > 4)]
        frames.append((k * 1000, [rows[j] for j in rng.permutation(len(rows))]))
    write_dump(path, frames, ["id", "type", "x", "y", "z", "vx", "vy", "vz", "radius", "mass"])
    return len(ids)


def _flowpost(*args):
    exe = shutil.which("flowpost")
    cmd = [exe] if exe else [sys.executable, "-m", "flowpost.cli"]
    return run_watched([*cmd, *map(str, args)])


def test_lammps_dump_through_analyse_and_report(tmp_path):
    dump = tmp_path / "flow.dump"
    n = _flowing_block(dump)
    common = ["--dt", DT_DUMP / 1000, "--axes", "x,z,y"]
    r = _flowpost("analyse", dump, "-o", tmp_path / "flow.nc", "--workers", 1, "--fields", 2,
                  *common)
    assert r.returncode == 0, r.stderr
    ds = xr.open_dataset(tmp_path / "flow.nc")
    np.testing.assert_allclose(ds.time, np.arange(12) * DT_DUMP)
    # the deleted particle is neither kept nor evicted once it is gone
    np.testing.assert_array_equal(ds.n_kept + ds.n_evicted, [n] * 5 + [n - 1] * 7)
    assert int(ds.n_evicted.max()) == 0
    # the block moves rigidly at SPEED: the front and the tail do too (away from the ends of
    # the time window, where the derivative is one-sided)
    for name in ("v_front", "v_tail"):
        inner = ds[name].values[2:-2]
        np.testing.assert_allclose(np.median(inner), SPEED, rtol=0.1)
    assert ds.attrs["run_path"].endswith("flow.dump")
    r = _flowpost("report", dump, "-o", tmp_path / "report", "--analysis", tmp_path / "flow.nc",
                  *common)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "report" / "index.html").exists()
    metrics = json.loads((tmp_path / "report" / "metrics.json").read_text())["metrics"]
    # the deposit is the last frame's block (its 127 spheres: the deleted one is not in the
    # first frame and the last): 8 spheres of 10 mm pitch and 5 mm radius along X, 4 along the
    # input y (flowpost's Z) and along the input z (flowpost's Y, up), without a substrate in
    # the file, so heights are above Y = 0
    assert metrics["n_deposit"]["value"] == n - 1
    assert metrics["length"]["value"] == pytest.approx(0.07 + 0.01, abs=1e-9)
    assert metrics["width"]["value"] == pytest.approx(0.03 + 0.01, abs=1e-9)
    assert metrics["height"]["value"] == pytest.approx(0.05 + 0.03 + 0.005, abs=1e-9)
    # front at the last frame: -0.2 + 0.07 + SPEED * 0.11 s + radius
    assert metrics["runout"]["value"] == pytest.approx(-0.2 + 0.07 + 0.11 + 0.005, abs=1e-9)
