"""Other codes' files that used to read silently wrong, and damaged HDF5 files: each case of
issue 13 ("never a hang, never a silent wrong answer") has a test here."""

import ctypes
import signal
import struct
import subprocess
import sys

import h5py
import numpy as np
import pytest

from flowpost.data import make_run_file
from flowpost.io import RunFileError, hdf5, open_run
from flowpost.io.hdf5 import SIGNATURE, SWMR_READ_ATTEMPTS, open_hdf5, read_superblock
from tests._progress import Watched, run_watched
from tests.flowpost.test_readers import write_dump

HEADER = ("ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS ff ff ff\n"
          "0 1\n0 1\n0 1\nITEM: ATOMS {columns}\n")


def _frame(step, rows, columns="id type x y z radius", before=""):
    return before + HEADER.format(step=step, n=len(rows), columns=columns) + "".join(
        r + "\n" for r in rows)


# -- silent wrong answers of dumps ----------------------------------------------------------------


def test_header_naming_fewer_columns_than_the_rows_is_refused(tmp_path):
    # rows carry 'vx' too, the header forgot it: read before as garbage particles
    path = tmp_path / "short-header.dump"
    path.write_text(_frame(0, ["1 1 0.1 0.2 0.3 0.01 5.0", "2 1 0.4 0.5 0.6 0.01 5.0"]))
    with pytest.raises(RunFileError, match=r"has 7 values; expected 6 \(the ATOMS header "
                                           r"\(line 9\) names 6: id type x y z radius\)") as err:
        open_run(path, dt=1.0)
    assert err.value.where == "line 10"


def test_a_row_with_one_value_too_many_in_the_middle_is_refused(tmp_path):
    path = tmp_path / "long-row.dump"
    rows = [f"{i} 1 0.{i} 0.2 0.3 0.01" for i in range(1, 6)]
    rows[3] += " 7"
    path.write_text(_frame(0, rows))
    with pytest.raises(RunFileError, match="has 7 values; expected 6") as err:
        open_run(path, dt=1.0)
    assert err.value.where == "line 13"          # header 9 lines, the 4th atom


def test_element_column_is_ignored(tmp_path):
    path = tmp_path / "element.dump"
    path.write_text(_frame(0, ["2 1 Si 0.4 0.5 0.6 0.01", "1 1 O 0.1 0.2 0.3 0.02"],
                           columns="id type element x y z radius"))
    with open_run(path, dt=1.0) as run:
        np.testing.assert_array_equal(run.frame(0).position, [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]])
        np.testing.assert_allclose(run.particle_volume,
                                   4 / 3 * np.pi * np.array([0.02, 0.01]) ** 3)


def test_duplicate_atom_ids_are_refused_naming_both_lines(tmp_path):
    path = tmp_path / "dup.dump"
    path.write_text(_frame(0, ["1 1 0.1 0.2 0.3 0.01", "3 1 0.4 0.5 0.6 0.01",
                               "1 1 0.7 0.8 0.9 0.01"]))
    with pytest.raises(RunFileError, match=r"atom id 1 appears twice in the frame at timestep 0 "
                                           r"\(lines 10 and 12\)") as err:
        open_run(path, dt=1.0)
    assert err.value.where == "line 12"


def test_dt_against_recorded_times_is_refused(tmp_path):
    rows = [[1, 0.1, 0.2, 0.3, 0.01]]
    path = write_dump(tmp_path / "timed.dump", [(0, rows), (10, rows)],
                      ["id", "x", "y", "z", "radius"], time=[0.0, 0.5])
    with pytest.raises(RunFileError, match=r"records its times \(ITEM: TIME\); dt would "
                                           "replace them: leave dt out$"):
        open_run(path, dt=1e-3)
    with open_run(path) as run:
        np.testing.assert_allclose(run.time, [0.0, 0.5])
    column = write_dump(tmp_path / "column.dump", [(0, [[1, 0.0, 0.1, 0.2, 0.3, 0.01]]),
                                                   (10, [[1, 0.25, 0.1, 0.2, 0.3, 0.01]])],
                        ["id", "time", "x", "y", "z", "radius"])
    with pytest.raises(RunFileError, match=r"records its times \(time column\)"):
        open_run(column, dt=1e-3)


# -- empty frames -------------------------------------------------------------------------------


def test_liggghts_empty_first_frame_is_a_frame(tmp_path):
    path = tmp_path / "liggghts.dump"
    path.write_text(_frame(0, []) + _frame(1000, ["1 1 0.1 0.2 0.3 0.01", "2 1 0.4 0.5 0.6 0.01"])
                    + _frame(2000, ["2 1 0.5 0.5 0.6 0.01"]))
    with open_run(path, dt=1e-5) as run:
        assert (run.n_frames, run.n_particles) == (3, 2)
        np.testing.assert_array_equal(run.particles_per_frame, [0, 2, 1])
        np.testing.assert_array_equal(run.empty_frames, [0])
        fr = run.frame(0)
        np.testing.assert_array_equal(fr.present, [False, False])
        assert np.all(np.isnan(fr.position))
        np.testing.assert_array_equal(run.frame(1).position, [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]])
        np.testing.assert_allclose(run.time, [0.0, 0.01, 0.02])


def test_a_dump_of_empty_frames_only_is_refused(tmp_path):
    path = tmp_path / "empty.dump"
    path.write_text(_frame(0, []) + _frame(10, []))
    with pytest.raises(RunFileError, match="all 2 frames have 0 atoms"):
        open_run(path, dt=1.0)


# -- times of a dump from the script beside it ----------------------------------------------------


def _timeless(folder):
    folder.mkdir(exist_ok=True)
    rows = [[1, 0.1, 0.2, 0.3, 0.01]]
    return write_dump(folder / "flow.dump", [(0, rows), (2000, rows), (5000, rows)],
                      ["id", "x", "y", "z", "radius"])


def test_timeless_dump_opens_from_its_timesteps(tmp_path):
    path = _timeless(tmp_path / "bare")
    with pytest.raises(RunFileError, match=r"has no time .*; pass the time step: dt \(s\)$"):
        open_run(path)
    with open_run(path, require_time=False) as run:
        assert np.all(np.isnan(run.time)) and run.time_source == ""
        np.testing.assert_array_equal(run.step, [0, 2000, 5000])


@pytest.mark.parametrize("name", ["log.liggghts", "log.lammps", "in.chute"])
def test_timestep_of_a_log_or_input_script_beside_the_dump(tmp_path, name):
    path = _timeless(tmp_path / "run")
    (path.parent / name).write_text("units si\natom_style granular\n"
                                    "timestep 2.5e-6  # s\nrun 5000\n")
    with open_run(path) as run:
        # time = timestep x 2.5e-6 s: 0, 2000 x 2.5e-6 = 5e-3, 5000 x 2.5e-6 = 1.25e-2
        np.testing.assert_allclose(run.time, [0.0, 5e-3, 1.25e-2])
        assert run.time_source == f"timestep x 2.5e-06 s (timestep 2.5e-06 in {name})"


def test_a_script_with_two_timesteps_is_not_guessed_from(tmp_path):
    path = _timeless(tmp_path / "run")
    (path.parent / "log.lammps").write_text("timestep 1e-5\nrun 100\ntimestep 2e-5\nrun 100\n")
    with pytest.raises(RunFileError, match=r"log.lammps sets the timestep through a variable or "
                                           r"more than once.*; pass the time step: dt \(s\)$"):
        open_run(path)


# -- units ----------------------------------------------------------------------------------------


_AMU = 1e-3 / 6.02214076e23


@pytest.mark.parametrize("style, length, time_unit, mass", [
    ("si", 1.0, 1.0, 1.0),
    ("cgs", 1e-2, 1.0, 1e-3),               # cm, s, g
    ("real", 1e-10, 1e-15, _AMU),           # Å, fs, g/mol
    ("metal", 1e-10, 1e-12, _AMU),          # Å, ps, g/mol
    ("micro", 1e-6, 1e-6, 1e-15),           # µm, µs, pg
    ("nano", 1e-9, 1e-9, 1e-21),            # nm, ns, ag
])
def test_lammps_unit_styles_are_converted_to_si(tmp_path, style, length, time_unit, mass):
    text = ""
    for step, t in ((0, 0.0), (100, 50.0)):
        text += (f"ITEM: UNITS\n{style}\nITEM: TIME\n{t}\n" +
                 _frame(step, ["1 1 1.0 2.0 3.0 4.0 5.0 6.0 0.5 7.0 1.0 2.0 3.0"],
                        columns="id type x y z vx vy vz radius mass omegax omegay omegaz"))
    path = tmp_path / f"{style}.dump"
    path.write_text(text)
    with open_run(path) as run:
        fr = run.frame(1)
        np.testing.assert_allclose(run.time, [0.0, 50.0 * time_unit], rtol=1e-12)
        np.testing.assert_allclose(fr.position, [[length, 2 * length, 3 * length]], rtol=1e-12)
        v = length / time_unit
        np.testing.assert_allclose(fr.velocity, [[4 * v, 5 * v, 6 * v]], rtol=1e-12)
        w = 1.0 / time_unit
        np.testing.assert_allclose(fr.angular_velocity, [[w, 2 * w, 3 * w]], rtol=1e-12)
        np.testing.assert_allclose(run.mass, [7.0 * mass], rtol=1e-12)
        np.testing.assert_allclose(run.particle_volume, [4 / 3 * np.pi * (0.5 * length) ** 3],
                                   rtol=1e-12)
        assert (run.units_note == "") == (style == "si")


def test_units_real_from_the_input_script_converts_its_timestep(tmp_path):
    path = _timeless(tmp_path / "real")
    (path.parent / "in.melt").write_text("units real\ntimestep 2.0\n")
    with open_run(path) as run:
        # timestep 2.0 fs = 2e-15 s; positions in Å
        np.testing.assert_allclose(run.time, [0.0, 4e-12, 1e-11], rtol=1e-12)
        np.testing.assert_allclose(run.frame(0).position, [[1e-11, 2e-11, 3e-11]], rtol=1e-12)
        assert run.units_note == "LAMMPS units real (from 'units' in in.melt), converted to SI"


@pytest.mark.parametrize("style, message", [
    ("lj", "units lj are dimensionless; flowpost needs physical units"),
    ("furlongs", "units 'furlongs' is not a LAMMPS unit style flowpost knows"),
])
def test_lj_and_unknown_unit_styles_are_refused(tmp_path, style, message):
    path = tmp_path / "u.dump"
    path.write_text(f"ITEM: UNITS\n{style}\n" + _frame(0, ["1 1 0.1 0.2 0.3 0.01"]))
    with pytest.raises(RunFileError, match=message) as err:
        open_run(path, dt=1.0)
    assert err.value.where == "ITEM: UNITS"


def _h5md(path, units):
    """An H5MD file of another code with the given `unit` attributes (name -> unit)."""
    pos = np.arange(2 * 3 * 3, dtype=float).reshape(2, 3, 3) + 1.0
    with h5py.File(path, "w") as f:
        f.create_group("h5md").attrs["version"] = [1, 1]
        f["h5md"].create_group("creator").attrs["name"] = np.bytes_(b"GROMACS")
        g = f.create_group("particles/all")
        for name, value in (("position", pos), ("velocity", 2 * pos)):
            e = g.create_group(name)
            e["value"] = value
            e["step"] = np.array([0, 10])
            e["time"] = np.array([0.0, 2.0])
            if name in units:
                e["value"].attrs["unit"] = np.bytes_(units[name].encode())
            if "time" in units:
                e["time"].attrs["unit"] = np.bytes_(units["time"].encode())
        g["mass"] = np.full(3, 12.0)
        if "mass" in units:
            g["mass"].attrs["unit"] = units["mass"]
    return pos


@pytest.mark.parametrize("units, length, time_unit, mass", [
    ({"position": "nm", "velocity": "nm ps-1", "time": "ps", "mass": "u"}, 1e-9, 1e-12, _AMU),
    ({"position": "Å", "velocity": "Å/fs", "time": "fs"}, 1e-10, 1e-15, 1.0),
    ({}, 1.0, 1.0, 1.0),                      # no unit attributes: SI
])
def test_h5md_unit_attributes_are_converted_to_si(tmp_path, units, length, time_unit, mass):
    path = tmp_path / "other.h5"
    pos = _h5md(path, units)
    with open_run(path, radius=1e-9) as run:
        np.testing.assert_allclose(run.time, [0.0, 2.0 * time_unit], rtol=1e-12)
        np.testing.assert_allclose(run.frame(1).position, pos[1] * length, rtol=1e-12)
        np.testing.assert_allclose(run.frame(1).velocity, 2 * pos[1] * length / time_unit,
                                   rtol=1e-12)
        np.testing.assert_allclose(run.mass, 12.0 * mass, rtol=1e-12)
        assert ("converted to SI" in run.units_note) == bool(units)


@pytest.mark.parametrize("unit, message", [
    ("parsec", "has the symbol 'parsec'"),
    ("s", "is not a unit of length"),
])
def test_h5md_unknown_or_wrong_units_are_refused_naming_the_dataset(tmp_path, unit, message):
    path = tmp_path / "other.h5"
    _h5md(path, {"position": unit})
    with pytest.raises(RunFileError, match=message) as err:
        open_run(path, radius=1e-9)
    assert err.value.where == "/particles/all/position/value"


# -- damaged HDF5 files ---------------------------------------------------------------------------


def test_truncated_run_file_is_named_truncated(tmp_path):
    path = make_run_file(tmp_path / "run.h5", n_frames=3, n_particles=5)
    size = path.stat().st_size
    cut = tmp_path / "cut.h5"
    cut.write_bytes(path.read_bytes()[: size // 2])
    with pytest.raises(RunFileError, match=f"is truncated: HDF5 recorded {size} bytes but the "
                                           f"file has {size // 2}"):
        open_run(cut)


def test_superblock_cut_short_names_the_file(tmp_path):
    path = tmp_path / "stub.h5"
    path.write_bytes(SIGNATURE + b"\x03\x08")
    with pytest.raises(RunFileError, match="superblock at byte 0 is cut short") as err:
        open_run(path)
    assert str(path) in str(err.value)


def test_a_frame_never_written_is_refused_not_read_as_zeros(tmp_path):
    """Dataset extents grown by one frame whose position data never reached the file (a copy
    or a writer that failed between its writes): HDF5 would read the frame as zeros."""
    path = make_run_file(tmp_path / "run.h5", n_frames=2, n_particles=4)
    with h5py.File(path, "r+") as f:
        def grow(name, obj):
            if isinstance(obj, h5py.Group) and "time" in obj and "value" in obj:
                for key in ("step", "time", "value"):
                    obj[key].resize(3, axis=0)
                obj["time"][2] = 10.0
                obj["step"][2] = 1000
                if "position" not in name:
                    obj["value"][2] = obj["value"][1]
        f.visititems(grow)
    with pytest.raises(RunFileError, match="frame 2 was never written") as err:
        open_run(path)
    assert err.value.where == "/particles/bricks/position/value"


def test_swmr_only_where_the_file_says_a_writer_has_it(tmp_path):
    closed = make_run_file(tmp_path / "run.h5", n_frames=2, n_particles=3)
    assert not read_superblock(closed).swmr_write
    with open_hdf5(closed) as f:
        assert not f.swmr_mode


_KILLED = """
import sys, numpy as np
from flowpost.io import RunWriter, box_shape
w = RunWriter(sys.argv[1], [box_shape(0.031, 0.008, 0.015)], np.zeros(50, int), np.ones(50),
              energy_names=())
for i in range(5):
    w.append_frame(i, float(i), np.full((50, 3), i + 1.0), np.tile([1.0, 0, 0, 0], (50, 1)),
                   np.zeros((50, 3)), np.zeros((50, 3)))
print("written", flush=True)
sys.stdin.readline()
"""


def _read_attempts(f) -> int:
    """The SWMR metadata read attempts HDF5 makes on the open file ``f`` (read back from the
    library: h5py does not wrap ``H5Pget_metadata_read_attempts``)."""
    fn = hdf5._hdf5_library().H5Pget_metadata_read_attempts
    fn.argtypes = [ctypes.c_int64, ctypes.POINTER(ctypes.c_uint)]
    fn.restype = ctypes.c_int
    n = ctypes.c_uint(0)
    assert fn(f.id.get_access_plist().id, ctypes.byref(n)) >= 0
    return n.value


def test_damaged_file_of_a_killed_writer_fails_fast(tmp_path):
    """The SWMR flag stays set when a writer is killed: the reader opens such a file in SWMR mode
    with its metadata read attempts bounded (HDF5's default is 100, with growing sleeps between
    them: a minute or more on a damaged file), so damage is an error after a few quick retries,
    not a hang. The bound is read back from HDF5, not timed: how long retries take depends on
    the machine."""
    path = tmp_path / "killed.h5"
    with Watched([sys.executable, "-c", _KILLED, str(path)], stdin=subprocess.PIPE) as proc:
        assert proc.wait_until(lambda: proc.lines() == ["written"], "five frames written")
        proc.send_signal(signal.SIGKILL)
        proc.wait("the writer to die of SIGKILL")
    assert read_superblock(path).swmr_write
    with open_run(path) as run:
        assert run.n_frames == 5
    with open_hdf5(path) as f:
        assert f.swmr_mode and _read_attempts(f) == SWMR_READ_ATTEMPTS
    with h5py.File(path, "r", swmr=True) as f:      # what the bound replaces
        assert _read_attempts(f) > 4 * SWMR_READ_ATTEMPTS
    data = bytearray(path.read_bytes())
    rng = np.random.default_rng(0)
    failures = 0
    for k in range(20):
        damaged = bytearray(data)
        for at in rng.integers(48, 4096, 4):      # past the superblock: object headers
            damaged[at] ^= 0xFF
        bad = tmp_path / f"bad{k}.h5"
        bad.write_bytes(bytes(damaged))
        try:
            with open_run(bad) as run:
                for i in range(run.n_frames):
                    run.frame(i)
        except RunFileError as exc:
            failures += 1
            assert str(bad) in str(exc)
    assert failures > 0


def test_global_heap_that_would_loop_hdf5_forever_is_refused(tmp_path):
    """HDF5 walks a global heap collection (variable-length strings; no checksum) object by
    object; a free-space object of size 0 does not advance the walk and HDF5 loops forever. The
    reader checks the collections first. Run in a subprocess: a regression would hang."""
    path = make_run_file(tmp_path / "run.h5", n_frames=2, n_particles=3)
    data = bytearray(path.read_bytes())
    at = data.find(b"GCOL\x01\x00\x00\x00")
    assert at > 0                      # the writer's variable-length strings live there
    first = at + 16                    # signature 4, version 1, reserved 3, collection size 8
    size = struct.unpack_from("<Q", data, first + 8)[0]
    nxt = first + 16 + ((size + 7) & ~7)
    struct.pack_into("<HHIQ", data, nxt, 0, 0, 0, 0)     # index 0 (free space), size 0
    bad = tmp_path / "loop.h5"
    bad.write_bytes(bytes(data))
    code = ("import sys; from flowpost.io import open_run, RunFileError\n"
            "try:\n    open_run(sys.argv[1])\nexcept RunFileError as e:\n    print(e)\n")
    r = run_watched([sys.executable, "-c", code, str(bad)],
                    waiting_for="open_run to refuse the heap (a regression hangs here)")
    assert f"global heap at byte {at} is damaged (object 0 at byte {nxt} has size 0)" in r.stdout
    assert str(bad) in r.stdout


@pytest.mark.parametrize("option, value", [("radius", -1.0), ("density", 0.0)])
def test_a_bad_option_is_named_not_blamed_on_the_file(tmp_path, option, value):
    path = tmp_path / "other.h5"
    _h5md(path, {})
    kw = {"radius": 1e-9, option: value}
    with pytest.raises(ValueError, match=f"^{option} is {value}; expected a value > 0") as err:
        open_run(path, **kw)
    assert "damaged" not in str(err.value)


def test_a_bad_option_on_a_dump_is_named(tmp_path):
    path = tmp_path / "d.dump"
    path.write_text(_frame(0, ["1 1 0.1 0.2 0.3 0.01"], columns="id type x y z mass"))
    with pytest.raises(ValueError, match="^radius is -0.5; expected a value > 0 in m$"):
        open_run(path, dt=1.0, radius=-0.5)
