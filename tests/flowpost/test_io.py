"""Run files: write -> read round trips, the kill test, and the bad-input table."""

import re
import signal
import sys
import textwrap

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from flowpost.core.quaternion import from_axis_angle, normalise
from flowpost.data import BRICK_SIZE, make_run_file
from flowpost.io import (
    DISSIPATION_COLUMNS,
    ENERGY_NAMES,
    RunFileError,
    RunWriter,
    ShapeRecord,
    box_shape,
    open_run,
)
from tests._progress import Watched

L, H, W = BRICK_SIZE


def _write(path, n_frames, n, seed=0, **kw):
    rng = np.random.default_rng(seed)
    frames = []
    with RunWriter(path, [box_shape(L, H, W)], np.zeros(n, int), np.full(n, 0.006),
                   energy_names=ENERGY_NAMES, segment_edges=[0.0, 0.1, 0.2], **kw) as w:
        for i in range(n_frames):
            fr = dict(position=rng.standard_normal((n, 3)),
                      orientation=normalise(rng.standard_normal((n, 4))),
                      velocity=rng.standard_normal((n, 3)),
                      angular_velocity=rng.standard_normal((n, 3)))
            energy = {k: float(i + j) for j, k in enumerate(ENERGY_NAMES)}
            seg = rng.random((2, 4))
            w.append_frame(10 * i, 0.01 * i, **fr, energy=energy, dissipation_by_segment=seg)
            frames.append((fr, energy, seg))
    return frames


def test_round_trip(tmp_path):
    path = tmp_path / "run.h5"
    frames = _write(path, 4, 7)
    with open_run(path) as run:
        assert (run.n_frames, run.n_particles) == (4, 7)
        np.testing.assert_allclose(run.time, [0, 0.01, 0.02, 0.03])
        np.testing.assert_array_equal(run.step, [0, 10, 20, 30])
        for i, (fr, energy, seg) in enumerate(frames):
            got = run.frame(i)
            for key, value in fr.items():
                np.testing.assert_array_equal(getattr(got, key), value)
            for key, value in energy.items():
                assert run.energy[key].values[i] == value
                assert run.energy[key].attrs["units"] == "J"
            np.testing.assert_array_equal(run.dissipation_by_segment.values[i], seg)
        assert list(run.dissipation_by_segment.mechanism.values) == list(DISSIPATION_COLUMNS)
        np.testing.assert_allclose(run.dissipation_by_segment.x, [0.05, 0.15])
        np.testing.assert_allclose(run.frame(-1).position, frames[-1][0]["position"])
        assert run.energy_names == list(ENERGY_NAMES)
        np.testing.assert_allclose(run.particle_volume, L * H * W)


def test_h5md_layout(tmp_path):
    """Other H5MD tools find positions where the standard puts them."""
    path = make_run_file(tmp_path / "run.h5", n_frames=3, n_particles=5)
    with h5py.File(path, "r") as f:
        assert list(f["h5md"].attrs["version"]) == [1, 1]
        assert f.attrs["flowpost_schema"] == "1.0"
        assert "name" in f["h5md/creator"].attrs and "name" in f["h5md/author"].attrs
        pos = f["particles/bricks/position"]
        assert pos["value"].shape == (3, 5, 3) and pos["value"].attrs["unit"] == b"m"
        assert pos["value"].chunks == (1, 5, 3) and pos["value"].maxshape[0] is None
        assert f["particles/bricks/box"].attrs["dimension"] == 3
        assert f["particles/bricks/orientation/value"].attrs["unit"] == b"1"
        assert f["observables/energy/potential/value"].attrs["unit"] == b"J"
        assert f["parameters/contact/brick_substrate"].attrs["mu"] == 0.46
        assert "toml" in f["parameters/scenario"].attrs


def _string_type(node, name):
    """The HDF5 datatype of attribute ``name`` of ``node`` (low level: h5py would decode it)."""
    tid = node.attrs.get_id(name).get_type()
    assert isinstance(tid, h5py.h5t.TypeStringID), f"{node.name}@{name} is not a string"
    return tid


# H5MD units module: space-separated unit symbols, each with an optional integer power
_UNIT_GRAMMAR = re.compile(r"^(1|[A-Za-z]+(-?[0-9]+)?( [A-Za-z]+(-?[0-9]+)?)*)$")


def test_h5md_1_1_conformance_read_from_the_hdf5_types(tmp_path):
    """H5MD 1.1: author/creator names and the creator version are fixed-length strings; every
    `unit` is a fixed-length ASCII string in the units module's grammar; /h5md/modules/units has
    `version` and `system = "SI"`."""
    path = make_run_file(tmp_path / "run.h5", n_frames=2, n_particles=3)
    with h5py.File(path, "r") as f:
        for where, name in [("h5md/author", "name"), ("h5md/creator", "name"),
                            ("h5md/creator", "version")]:
            tid = _string_type(f[where], name)
            assert not tid.is_variable_str(), f"{where}@{name} is variable-length"
        units = f["h5md/modules/units"]
        assert list(units.attrs["version"]) == [1, 0]
        assert units.attrs["version"].dtype.kind == "i"
        tid = _string_type(units, "system")
        assert not tid.is_variable_str() and units.attrs["system"] == b"SI"
        found = {}

        def visit(name, obj):
            if "unit" in obj.attrs:
                tid = _string_type(obj, "unit")
                assert not tid.is_variable_str(), f"{name}@unit is variable-length"
                assert tid.get_cset() == h5py.h5t.CSET_ASCII, f"{name}@unit is not ASCII"
                text = obj.attrs["unit"].decode("ascii")
                assert _UNIT_GRAMMAR.match(text), f"{name}@unit is {text!r}"
                found[name] = text

        f.visititems(visit)
    # the grammar's forms, not "m/s" (written by flowpost <= this version, still read below)
    assert found["particles/bricks/velocity/value"] == "m s-1"
    assert found["particles/bricks/angular_velocity/value"] == "rad s-1"
    assert found["particles/bricks/position/time"] == "s"
    assert found["particles/bricks/mass"] == "kg"
    assert found["observables/energy/potential/value"] == "J"


def test_files_of_the_previous_writer_still_read(tmp_path):
    """Files written before the conformance fix have variable-length strings and 'm/s' units."""
    path = make_run_file(tmp_path / "run.h5", n_frames=2, n_particles=3)
    with open_run(path) as run:
        expected = run.frame(1).velocity
    with h5py.File(path, "r+") as f:
        del f["h5md/modules"]
        for where, name, text in [("h5md/author", "name", "flowpost user"),
                                  ("h5md/creator", "name", "flowpost"),
                                  ("h5md/creator", "version", "0.1"),
                                  ("particles/bricks/velocity/value", "unit", "m/s"),
                                  ("particles/bricks/angular_velocity/value", "unit", "rad/s")]:
            f[where].attrs[name] = text          # a str: variable-length UTF-8, as before
    with open_run(path) as run:
        assert run.creator == ("flowpost", "0.1")
        np.testing.assert_array_equal(run.frame(1).velocity, expected)


def test_corners_of_a_brick_turned_90_degrees_about_y(tmp_path):
    # Rotating by +90 deg about Y maps body (x, y, z) to lab (z, y, -x): the body vertex
    # (+L/2, +H/2, +W/2) goes to (+W/2, +H/2, -L/2), so the brick spans W along X and L along Z.
    path = tmp_path / "run.h5"
    q = from_axis_angle([0, 1, 0], np.pi / 2)
    centre = np.array([1.0, 2.0, 3.0])
    with RunWriter(path, [box_shape(L, H, W)], [0], [0.006], energy_names=()) as w:
        w.append_frame(0, 0.0, [centre], [q], [[0, 0, 0]], [[0, 0, 0]])
    with open_run(path) as run:
        c = run.corners(0)[0]
    shape = box_shape(L, H, W)
    k = int(np.flatnonzero(np.all(shape.vertices == [L / 2, H / 2, W / 2], axis=1))[0])
    np.testing.assert_allclose(c[k], centre + [W / 2, H / 2, -L / 2], atol=1e-15)
    np.testing.assert_allclose(np.ptp(c, axis=0), [W, H, L], atol=1e-15)


@settings(max_examples=20, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(n=st.integers(1, 6), n_frames=st.integers(1, 4),
       data=arrays(np.float64, (4, 6, 3), elements=st.floats(-1e3, 1e3)))
def test_round_trip_property(tmp_path, n, n_frames, data):
    path = tmp_path / f"p{n}_{n_frames}.h5"
    with RunWriter(path, [box_shape(L, H, W)], np.zeros(n, int), np.ones(n), energy_names=(),
                   overwrite=True) as w:
        for i in range(n_frames):
            w.append_frame(i, float(i), data[i, :n], np.tile([1.0, 0, 0, 0], (n, 1)),
                           -data[i, :n], 2 * data[i, :n])
    with open_run(path) as run:
        assert run.n_frames == n_frames and run.n_particles == n
        np.testing.assert_array_equal(run.trajectory("position"), data[:n_frames, :n])
        np.testing.assert_array_equal(run.frame(n_frames - 1).velocity, -data[n_frames - 1, :n])
        assert len(run.energy.data_vars) == 0


def test_refuses_to_overwrite(tmp_path):
    path = make_run_file(tmp_path / "run.h5", n_frames=1, n_particles=2)
    before = path.read_bytes()
    with pytest.raises(FileExistsError, match="overwrite=True"):
        make_run_file(path, n_frames=1, n_particles=2)
    assert path.read_bytes() == before
    make_run_file(path, n_frames=2, n_particles=2, overwrite=True)
    assert open_run(path).n_frames == 2


def test_writer_validates_frames(tmp_path):
    path = tmp_path / "run.h5"
    with RunWriter(path, [box_shape(L, H, W)], [0, 0], [1.0, 1.0], energy_names=()) as w:
        with pytest.raises(ValueError, match=r"position has shape \(3, 3\); expected \(2, 3\)"):
            w.append_frame(0, 0.0, np.zeros((3, 3)), np.zeros((2, 4)), np.zeros((2, 3)),
                           np.zeros((2, 3)))
        w.append_frame(0, 0.0, np.zeros((2, 3)), np.tile([1.0, 0, 0, 0], (2, 1)),
                       np.zeros((2, 3)), np.zeros((2, 3)))
        with pytest.raises(ValueError, match="time is 0.0; expected a finite time >"):
            w.append_frame(1, 0.0, np.zeros((2, 3)), np.tile([1.0, 0, 0, 0], (2, 1)),
                           np.zeros((2, 3)), np.zeros((2, 3)))
        with pytest.raises(ValueError, match="energy has keys"):
            w.append_frame(1, 1.0, np.zeros((2, 3)), np.tile([1.0, 0, 0, 0], (2, 1)),
                           np.zeros((2, 3)), np.zeros((2, 3)), energy={"potential": 1.0})
    assert open_run(path).n_frames == 1
    with pytest.raises(ValueError, match="species has values in 0..1; expected 0..0"):
        RunWriter(tmp_path / "b.h5", [box_shape(L, H, W)], [0, 1], [1.0, 1.0])
    assert not (tmp_path / "b.h5").exists()


def test_reopen_truncates_and_continues(tmp_path):
    path = tmp_path / "run.h5"
    frames = _write(path, 5, 3)
    w = RunWriter.reopen(path, n_frames=2)
    fr, energy, seg = frames[4]
    w.append_frame(99, 0.5, **fr, energy=energy, dissipation_by_segment=seg)
    w.close()
    with open_run(path) as run:
        assert run.n_frames == 3
        np.testing.assert_allclose(run.time, [0.0, 0.01, 0.5])
        np.testing.assert_array_equal(run.frame(1).position, frames[1][0]["position"])
        np.testing.assert_array_equal(run.frame(2).position, fr["position"])
        assert run.energy["potential"].values[2] == energy["potential"]


_KILLED_WRITER = textwrap.dedent("""
    import sys, numpy as np
    from flowpost.io import RunWriter, box_shape
    n = 2000
    w = RunWriter(sys.argv[1], [box_shape(0.031, 0.008, 0.015)], np.zeros(n, int), np.ones(n),
                  energy_names=("potential",))
    q = np.tile([1.0, 0, 0, 0], (n, 1))
    i = 0
    while True:
        w.append_frame(i, float(i), np.full((n, 3), float(i)), q, np.zeros((n, 3)),
                       np.zeros((n, 3)), energy={"potential": float(i)})
        print(i, flush=True)
        i += 1
""")


def test_killed_writer_leaves_a_readable_file(tmp_path):
    path = tmp_path / "killed.h5"
    with Watched([sys.executable, "-c", _KILLED_WRITER, str(path)]) as proc:
        # kill once frame 30 is reported flushed, however long that takes
        assert proc.wait_until(lambda: len(proc.lines()) > 30, "frame 30 to be flushed")
        proc.send_signal(signal.SIGKILL)
        proc.wait("the writer to die of SIGKILL")
        # every line it printed has been read: frames 0..k were flushed before the kill
        k = int(proc.lines()[-1])
    assert k >= 30
    with open_run(path) as run:
        # frames 0..k were reported flushed; the one in progress may or may not be complete
        assert run.n_frames in (k + 1, k + 2)
        last = run.n_frames - 1
        np.testing.assert_array_equal(run.frame(last).position, float(last))
        np.testing.assert_array_equal(run.energy["potential"].values, np.arange(run.n_frames))
    # and the killed file can be continued
    w = RunWriter.reopen(path)
    assert w.n_frames == last + 1
    w.close()


# -- bad input ----------------------------------------------------------------------------------


def _good(path):
    return make_run_file(path, n_frames=2, n_particles=4)


def _edit(fn):
    def make(path):
        _good(path)
        with h5py.File(path, "r+") as f:
            fn(f)
        return path
    return make


def _replace(where, data):
    def fn(f):
        del f[where]
        f[where] = data
    return fn


def _nan_position(f):
    f["particles/bricks/position/value"][1, 2, 0] = np.nan


BAD_FILES = {
    "missing file": (lambda p: p, "", "no such file"),
    "not HDF5": (lambda p: (p.write_text("step,x,y\n0,1,2\n"), p)[1], "",
                 "is neither an HDF5 run file nor a LAMMPS/LIGGGHTS text dump"),
    "no /particles": (_edit(lambda f: f.__delitem__("particles")), "/particles", "missing"),
    "wrong schema": (_edit(lambda f: f.attrs.__setitem__("flowpost_schema", "7.0")), "/",
                     "flowpost_schema is '7.0'; expected '1.0'"),
    "no schema attribute": (_edit(lambda f: f.attrs.__delitem__("flowpost_schema")), "/",
                            "no 'flowpost_schema' attribute"),
    "position wrong shape": (_edit(_replace("particles/bricks/position/value", np.zeros((2, 4, 2)))),
                             "/particles/bricks/position/value",
                             r"has shape \(2, 4, 2\); expected \(F, 4, 3\)"),
    "mass wrong shape": (_edit(_replace("particles/bricks/mass", np.ones(3))),
                         "/particles/bricks/mass", r"has shape \(3,\); expected \(4,\)"),
    "NaN position": (_edit(_nan_position), "/particles/bricks/position/value",
                     "frame 1, particle 2 is not finite"),
    "no shapes": (_edit(lambda f: f.__delitem__("parameters/shapes")), "/parameters/shapes",
                  "missing"),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_files_raise_run_file_error(tmp_path, case):
    make, where, message = BAD_FILES[case]
    path = make(tmp_path / "bad.h5")
    with pytest.raises(RunFileError, match=message) as err:
        open_run(path)
    assert isinstance(err.value, ValueError)
    assert str(path) in str(err.value)
    assert err.value.where == where
    assert "\n" not in str(err.value)


def test_shape_record_validates():
    with pytest.raises(ValueError, match="edges index vertices outside 0..7"):
        ShapeRecord("b", np.zeros((8, 3)), [[0, 8]], np.zeros((0, 3), int), 0.0, 1.0, np.ones(3))
    with pytest.raises(ValueError, match="volume is 0.0; expected a number > 0"):
        ShapeRecord("b", np.zeros((8, 3)), [[0, 1]], np.zeros((0, 3), int), 0.0, 0.0, np.ones(3))


def test_box_shape_mass_properties():
    # a box a x b x c of density rho: I_x = m (b^2 + c^2) / 12, etc.
    s = box_shape(0.3, 0.2, 0.1, density=1000.0)
    m = 1000.0 * 0.3 * 0.2 * 0.1
    np.testing.assert_allclose(s.volume, 0.006)
    np.testing.assert_allclose(s.principal_inertia, m / 12 * np.array([0.05, 0.1, 0.13]))
    assert len(s.edges) == 12 and s.faces.shape == (6, 4)
    # every face's four vertices share one coordinate
    for face in s.faces:
        assert np.any(np.ptp(s.vertices[face], axis=0) == 0)
