"""Other codes' output: LAMMPS/LIGGGHTS text dumps and H5MD files, and the axis remapping."""

import tracemalloc

import h5py
import numpy as np
import pytest

from flowpost.core.quaternion import normalise, rotate
from flowpost.data import make_run_file
from flowpost.io import RunFileError, box_shape, open_run
from flowpost.io.readers import detect


def write_dump(path, frames, columns, time=None, box=((0, 1), (0, 1), (0, 1))):
    """Write frames in the exact `dump custom` layout. `frames`: list of (timestep, rows)."""
    with open(path, "w") as fh:
        for k, (step, rows) in enumerate(frames):
            if time is not None:
                fh.write(f"ITEM: TIME\n{time[k]:.16g}\n")
            fh.write(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{len(rows)}\n")
            fh.write("ITEM: BOX BOUNDS ff ff ff\n")
            for lo, hi in box:
                fh.write(f"{lo:.16e} {hi:.16e}\n")
            fh.write("ITEM: ATOMS " + " ".join(columns) + "\n")
            for row in rows:
                fh.write(" ".join(f"{v:.16g}" if isinstance(v, float) else str(v) for v in row)
                         + "\n")
    return path


def _state(rng, ids):
    """Per-id positions/velocities that depend on the id, so sorting errors show."""
    ids = np.asarray(ids)
    pos = np.stack([ids * 0.01, ids * 0.02 + 0.5, -ids * 0.003], 1) + rng.random((len(ids), 3)) * 1e-3
    return pos, pos * 10.0


def test_shuffled_ids_changing_count_and_any_column_order(tmp_path):
    rng = np.random.default_rng(0)
    columns = ["x", "vz", "id", "type", "y", "radius", "z", "vx", "vy"]
    frames, expected = [], []
    for step, ids in [(0, [1, 2, 3, 4, 5]), (100, [1, 2, 3, 4, 5, 6]), (200, [2, 3, 5, 6])]:
        shuffled = rng.permutation(ids)
        pos, vel = _state(rng, shuffled)
        rows = [[p[0], v[2], int(i), 1, p[1], 0.002 if i % 2 else 0.003, p[2], v[0], v[1]]
                for i, p, v in zip(shuffled, pos, vel, strict=True)]
        frames.append((step, rows))
        expected.append(dict(zip(shuffled.tolist(), zip(pos, vel, strict=True), strict=True)))
    path = write_dump(tmp_path / "flow.dump", frames, columns)
    assert detect(path) == "lammps"
    with open_run(path, dt=1e-5) as run:
        assert run.format == "lammps-dump"
        assert (run.n_frames, run.n_particles) == (3, 6)
        np.testing.assert_allclose(run.time, [0.0, 1e-3, 2e-3])
        np.testing.assert_array_equal(run.ids, [1, 2, 3, 4, 5, 6])
        for j, exp in enumerate(expected):
            fr = run.frame(j)
            for i, (p, v) in exp.items():
                np.testing.assert_allclose(fr.position[i - 1], p, rtol=1e-14)
                np.testing.assert_allclose(fr.velocity[i - 1], v, rtol=1e-14)
            present = np.isin(run.ids, list(exp))
            if present.all():
                assert fr.present is None
            else:
                np.testing.assert_array_equal(fr.present, present)
                assert np.all(np.isnan(fr.position[~present]))
        assert fr.orientation is None and fr.angular_velocity is None
        # two radii -> two sphere species; volumes 4/3 pi r^3
        r = np.where(run.ids % 2 == 1, 0.002, 0.003)
        np.testing.assert_allclose(run.particle_volume, 4 / 3 * np.pi * r**3)
        # a sphere's "corners" are its six axis points at +- r
        c = run.corners(0)[0]
        np.testing.assert_allclose(np.ptp(c, axis=0), [0.004] * 3)
        np.testing.assert_allclose(c.mean(axis=0), run.frame(0).position[0])


def test_time_item_orientations_and_a_given_shape(tmp_path):
    rng = np.random.default_rng(1)
    q = normalise(rng.standard_normal((3, 4)))
    pos = rng.random((3, 3))
    columns = ["id", "x", "y", "z", "quatw", "quati", "quatj", "quatk", "omegax", "omegay", "omegaz"]
    rows = [[i + 1, *pos[i], *q[i], 1.0, 2.0, 3.0] for i in range(3)]
    path = write_dump(tmp_path / "bricks.dump", [(0, rows), (50, rows)], columns, time=[0.0, 0.25])
    brick = box_shape(0.031, 0.008, 0.015)
    with open_run(path, shape=brick) as run:
        np.testing.assert_allclose(run.time, [0.0, 0.25])
        expected = pos[:, None, :] + rotate(q[:, None, :], brick.vertices)
        np.testing.assert_allclose(run.corners(1), expected, atol=1e-14)
        np.testing.assert_allclose(run.frame(0).angular_velocity, [[1, 2, 3]] * 3)
        np.testing.assert_allclose(run.particle_volume, brick.volume)


def test_scaled_coordinates_and_c_orient(tmp_path):
    columns = ["id", "xs", "ys", "zs", "c_orient[1]", "c_orient[2]", "c_orient[3]", "c_orient[4]"]
    rows = [[1, 0.5, 0.25, 1.0, 1.0, 0.0, 0.0, 0.0]]
    path = write_dump(tmp_path / "s.dump", [(0, rows)], columns, box=((-2, 2), (0, 4), (1, 3)))
    with open_run(path, dt=1.0, radius=0.01) as run:
        np.testing.assert_allclose(run.frame(0).position, [[0.0, 1.0, 3.0]])
        np.testing.assert_allclose(run.frame(0).orientation, [[1, 0, 0, 0]])


def test_dump_needs_a_time_and_a_size(tmp_path):
    path = write_dump(tmp_path / "a.dump", [(0, [[1, 0.0, 0.0, 0.0]])], ["id", "x", "y", "z"])
    with pytest.raises(ValueError, match="no time .*dt"):
        open_run(path)
    with pytest.raises(ValueError, match="no radius or diameter column"):
        open_run(path, dt=1e-4)
    with open_run(path, dt=1e-4, radius=0.005, density=2500.0) as run:
        np.testing.assert_allclose(run.mass, 2500 * 4 / 3 * np.pi * 0.005**3)


GOOD = ("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n"
        "ITEM: ATOMS id x y z\n1 0.1 0.2 0.3\n2 0.4 0.5 0.6\n")


@pytest.mark.parametrize("text, line, message", [
    # the second frame (lines 12-20 its header) stops after one atom of two: its atoms start at 21
    (GOOD + GOOD.replace("2 0.4 0.5 0.6\n", ""), 21, "has 1 atom lines; expected 2"),
    (GOOD.replace("2 0.4 0.5 0.6", "2 0.4 0.5"), 11, "has 3 values; expected 4"),
    (GOOD.replace("0.5 0.6", "abc 0.6"), 11, "column 'y' is 'abc'; expected a number"),
    (GOOD.replace("ATOMS id x y z", "ATOMS id x y"), 9, "lacks positions"),
    (GOOD.replace("NUMBER OF ATOMS\n2", "NUMBER OF ATOMS\ntwo"), 4, "expected a number"),
])
def test_malformed_dumps_name_the_line(tmp_path, text, line, message):
    path = tmp_path / "bad.dump"
    path.write_text(text)
    with pytest.raises(RunFileError, match=message) as err:
        open_run(path, dt=1.0, radius=0.01)
    assert err.value.where == f"line {line}"
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_large_dump_is_read_frame_by_frame(tmp_path):
    """A dump far larger than one frame: the index is made once (and cached beside the file),
    and reading a frame holds about one frame in memory, not the file."""
    n, n_frames = 20_000, 30
    path = tmp_path / "big.dump"
    ids = np.arange(1, n + 1)
    with open(path, "w") as fh:
        for k in range(n_frames):
            fh.write(f"ITEM: TIMESTEP\n{k * 1000}\nITEM: NUMBER OF ATOMS\n{n}\n"
                     "ITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\nITEM: ATOMS id type x y z\n")
            table = np.column_stack([ids, np.ones(n), ids * 1e-4, np.full(n, k * 0.01),
                                     np.zeros(n)])
            np.savetxt(fh, table, fmt=["%d", "%d", "%.6f", "%.6f", "%.1f"])
    size = path.stat().st_size
    assert size > 15e6
    run = open_run(path, dt=1e-5, radius=0.001)
    assert run.n_frames == n_frames and run.n_particles == n
    assert path.with_name("big.dump.fpindex.npz").exists()
    tracemalloc.start()
    fr = run.frame(17)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    np.testing.assert_allclose(fr.position[:, 1], 0.17)
    np.testing.assert_allclose(fr.position[:, 0], ids * 1e-4, atol=1e-7)
    frame_bytes = size / n_frames
    assert peak < 20 * frame_bytes < size
    # a second open reuses the cached index: same frames, same answer
    again = open_run(path, dt=1e-5, radius=0.001)
    np.testing.assert_array_equal(again.step, run.step)


def _lammps_h5md(path, n_frames=3, n=4):
    """The layout of LAMMPS `dump h5md`: positions and velocities only."""
    rng = np.random.default_rng(2)
    pos = rng.random((n_frames, n, 3))
    with h5py.File(path, "w") as f:
        f.create_group("h5md").attrs["version"] = [1, 0]
        f["h5md"].create_group("creator").attrs["name"] = "LAMMPS"
        g = f.create_group("particles/all")
        g.create_group("box").attrs["dimension"] = 3
        for name, value in (("position", pos), ("velocity", 2 * pos)):
            e = g.create_group(name)
            e["value"] = value
            e["step"] = np.arange(n_frames) * 100
            e["time"] = np.arange(n_frames) * 0.5
    return pos


def test_h5md_from_another_code(tmp_path):
    path = tmp_path / "lammps.h5"
    pos = _lammps_h5md(path)
    assert detect(path) == "h5md"
    with pytest.raises(ValueError, match="records no particle size"):
        open_run(path)
    with open_run(path, radius=0.01) as run:
        assert run.format == "h5md" and run.creator[0] == "LAMMPS"
        np.testing.assert_allclose(run.time, [0, 0.5, 1.0])
        np.testing.assert_array_equal(run.frame(2).position, pos[2])
        assert run.frame(0).orientation is None and run.energy_names == []
        assert run.corners(0).shape == (4, 6, 3)
    with open_run(path, shape=box_shape(0.03, 0.01, 0.02)) as run, \
            pytest.raises(RunFileError, match="orientation.*missing: corners"):
        run.corners(0)


@pytest.mark.parametrize("axes, m", [
    ("x,z,y", [[1, 0, 0], [0, 0, 1], [0, 1, 0]]),     # Z up, a reflection
    ("z,-x,y", [[0, 0, 1], [-1, 0, 0], [0, 1, 0]]),   # flow along z, gravity along +x: a rotation
])
def test_axes_remap(tmp_path, axes, m):
    """axes='flow,up,lateral' brings another code's frame to X flow, Y up, Z lateral."""
    path = make_run_file(tmp_path / "r.h5", n_frames=2, n_particles=5)
    m = np.array(m, dtype=float)
    with open_run(path) as a, open_run(path, axes=axes) as b:
        fa, fb = a.frame(1), b.frame(1)
        np.testing.assert_allclose(fb.position, fa.position @ m.T)
        np.testing.assert_allclose(fb.velocity, fa.velocity @ m.T)
        # angular velocity is a pseudo-vector: a reflection also flips it
        np.testing.assert_allclose(fb.angular_velocity,
                                   np.linalg.det(m) * fa.angular_velocity @ m.T, atol=1e-15)
        # the corners are the mirrored corners, as sets (a box is symmetric about its body y-z
        # plane, so the mirror image is the same box turned)
        ca, cb = a.corners(1) @ m.T, b.corners(1)
        for p, q in zip(ca, cb, strict=True):
            d = np.linalg.norm(p[:, None] - q[None], axis=2)
            assert np.all(d.min(axis=1) < 1e-12)
        np.testing.assert_allclose(np.linalg.norm(fb.orientation, axis=1), 1.0)
    with pytest.raises(ValueError, match="^axes is 'x,x,y'"):
        open_run(path, axes="x,x,y")
    with pytest.raises(ValueError, match="r.h5: dt apply only to other codes' runs; a flowpost "
                                         "run file records them: leave them out$"):
        open_run(path, dt=1.0)
