"""The command line on other codes' files and on damaged files, run as a user runs it (real
`flowpost` processes): what `info` says, and messages that name the file and the fixing option."""

import os
import re
import shutil
import sys

import h5py
import numpy as np

from flowpost.data import make_run_file
from tests._progress import run_watched
from tests.flowpost.test_readers import write_dump

FLOWPOST = shutil.which("flowpost")


def _cmd():
    return [FLOWPOST] if FLOWPOST else [sys.executable, "-m", "flowpost.cli"]


def _run(*args, **kw):
    return run_watched([*_cmd(), *map(str, args)], **kw)


def _one_line_error(r, *needles):
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    assert "Traceback" not in r.stderr


def _timeless_dump(folder, n_atoms=(0, 3, 3)):
    folder.mkdir(exist_ok=True)
    frames = []
    for step, n in zip((0, 2000, 4000), n_atoms, strict=True):
        frames.append((step, [[i + 1, 0.01 * (i + step / 1000), 0.02, 0.0, 0.005]
                              for i in range(n)]))
    return write_dump(folder / "flow.dump", frames, ["id", "x", "y", "z", "radius"])


def test_info_on_a_timeless_dump_works_from_the_timesteps(tmp_path):
    path = _timeless_dump(tmp_path / "bare")
    r = _run("info", path)
    assert r.returncode == 0, r.stderr
    assert re.search(r"^frames\s+3 \(steps 0 \.\. 4000 every 2000; time not recorded: pass the "
                     r"time step, --dt S\)$", r.stdout, re.M), r.stdout
    assert re.search(r"^empty\s+1 frame with no particles \(0\); analyses skip it$", r.stdout,
                     re.M), r.stdout
    assert re.search(r"^schema\s+LAMMPS/LIGGGHTS text dump, columns id x y z radius$", r.stdout,
                     re.M)
    assert re.search(r"^particles\s+3 \(mass not recorded: pass --density KG/M3", r.stdout, re.M)
    assert "nan" not in r.stdout.lower()


def test_info_says_where_the_time_step_came_from(tmp_path):
    path = _timeless_dump(tmp_path / "run")
    (path.parent / "log.liggghts").write_text("LIGGGHTS (Version 3.8.0)\nunits si\n"
                                              "timestep 0.00001\nrun 4000\n")
    r = _run("info", path)
    assert r.returncode == 0, r.stderr
    # 2000 steps of 1e-5 s = 0.02 s
    assert re.search(r"^frames\s+3 \(t = 0 \.\. 0\.04 s, every 0\.02 s; steps 0 \.\. 4000\)$",
                     r.stdout, re.M), r.stdout
    assert re.search(r"^time\s+from timestep x 1e-05 s \(timestep 1e-05 in log\.liggghts\)$",
                     r.stdout, re.M), r.stdout


def test_info_states_varying_frame_intervals(tmp_path):
    rows = [[1, 0.0, 0.0, 0.0, 0.005]]
    path = write_dump(tmp_path / "v.dump", [(0, rows), (1, rows), (4, rows)],
                      ["id", "x", "y", "z", "radius"], time=[0.0, 0.01, 0.04])
    r = _run("info", path)
    assert r.returncode == 0, r.stderr
    assert "every 0.01 .. 0.03 s (intervals vary)" in r.stdout, r.stdout


def test_info_on_a_foreign_h5md_file_does_not_call_it_flowpost(tmp_path):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f.create_group("h5md").attrs["version"] = [1, 1]
        f["h5md"].create_group("creator").attrs.update(name=np.bytes_(b"MDAnalysis"),
                                                       version=np.bytes_(b"2.7"))
        e = f.create_group("particles/all/position")
        e["value"] = np.ones((2, 3, 3))
        e["value"].attrs["unit"] = np.bytes_(b"nm")
        e["step"] = [0, 1]
        e["time"] = [0.0, 1.0]
        e["time"].attrs["unit"] = np.bytes_(b"ps")
    r = _run("info", path, "--radius", "1e-9")
    assert r.returncode == 0, r.stderr
    assert re.search(r"^schema\s+H5MD 1\.1 from another code \(not a flowpost run file\), written "
                     r"by MDAnalysis 2\.7$", r.stdout, re.M), r.stdout
    assert re.search(r"^units\s+nm, ps converted to SI$", r.stdout, re.M), r.stdout
    # 1 ps = 1e-12 s
    assert "t = 0 .. 1e-12 s" in r.stdout
    assert "flowpost H5MD" not in r.stdout


def test_broken_pipe_exits_quietly_with_status_0(tmp_path):
    path = make_run_file(tmp_path / "run.h5", n_frames=2, n_particles=3)
    read, write = os.pipe()
    os.close(read)                     # the reader has gone before flowpost writes
    proc = run_watched([*_cmd(), "info", str(path)], stdout=write)     # stderr read
    os.close(write)
    assert proc.returncode == 0
    assert proc.stderr == ""


def test_superblock_error_names_the_file(tmp_path):
    path = tmp_path / "bad.h5"
    path.write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(range(40)))
    r = _run("info", path)
    _one_line_error(r, str(path))


def test_analyse_without_masses_asks_for_density(tmp_path):
    rows = [[i, 0.01 * i, 0.02, 0.0, 0.0, 0.0, 0.0, 0.005] for i in range(1, 30)]
    path = write_dump(tmp_path / "m.dump", [(0, rows), (10, rows)],
                      ["id", "x", "y", "z", "vx", "vy", "vz", "radius"], time=[0.0, 0.1])
    r = _run("analyse", path, "-o", tmp_path / "out.nc", "--workers", "1")
    _one_line_error(r, str(path), "records no mass for 29 of 29 particles",
                    "pass the particles' density, --density KG/M3")


def test_a_coarse_grid_is_analysed_without_internal_messages(tmp_path):
    """A grid of one x segment used to end in LOWESS's "frac is 1.0 ..." (an option the command
    line does not have); the fixed-neighbourhood smoothing analyses it."""
    path = make_run_file(tmp_path / "run.h5", n_frames=2, n_particles=20)
    r = _run("analyse", path, "-o", tmp_path / "out.nc", "--workers", "1", "--bin-width", "50",
             "--fields", "0")
    assert r.returncode == 0, r.stderr
    assert "frac" not in r.stderr and r.stdout.startswith(f"wrote {tmp_path / 'out.nc'}")


def test_liggghts_empty_first_frame_through_analyse_and_export(tmp_path):
    """analyse: the empty frame is a NaN row, V0 is the first frame with particles; export
    writes the empty frame as a frame."""
    frames = [(0, [])]
    rng = np.random.default_rng(4)
    cloud = rng.random((80, 3)) * [0.2, 0.1, 0.1]
    for k in (1, 2, 3):
        frames.append((1000 * k, [[i + 1, *(cloud[i] + [0.05 * k, 0, 0]), 0.1, 0.0, 0.0, 0.005,
                                   0.001] for i in range(80)]))
    path = write_dump(tmp_path / "flow.dump", frames,
                      ["id", "x", "y", "z", "vx", "vy", "vz", "radius", "mass"],
                      time=[0.0, 0.01, 0.02, 0.03])
    out = tmp_path / "flow.nc"
    r = _run("analyse", path, "-o", out, "--workers", "1", "--fields", "0")
    assert r.returncode == 0, r.stderr
    import xarray as xr

    with xr.open_dataset(out) as ds:
        assert ds.sizes["time"] == 4
        assert np.isnan(ds.volume.values[0]) and np.all(np.isfinite(ds.volume.values[1:]))
        # the cloud only moves: the envelope keeps its volume, so V/V0 = 1 from frame 1 on
        np.testing.assert_allclose(ds.volume_ratio.values[1:], 1.0, rtol=1e-9)
        assert np.all(np.isnan(ds.x_density.values[0]))
        assert int(ds.n_kept.values[0]) == 0
        # kinetic energy along x of frame 1: 80 x 1/2 x 0.001 kg x (0.1 m/s)^2 = 4e-4 J
        np.testing.assert_allclose(ds.kinetic_x.values[1], 4e-4, rtol=1e-12)
        assert np.isnan(ds.kinetic_x.values[0])
    r = _run("export", path, "--vtk", tmp_path / "vtk")
    assert r.returncode == 0, r.stderr
    pvd = (tmp_path / "vtk" / "bricks.pvd").read_text()
    assert pvd.count("<DataSet") == 4


def test_an_empty_file_is_said_to_be_empty(tmp_path):
    for name in ("run.h5", "flow.dump"):
        (tmp_path / name).write_bytes(b"")
        _one_line_error(_run("info", tmp_path / name), str(tmp_path / name), "is empty (0 bytes)")
