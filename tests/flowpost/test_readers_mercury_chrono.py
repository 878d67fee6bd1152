"""MercuryDPM ``.data``/``.ene`` and DEM-Engine sphere CSV readers (flowpost.io.readers.mercurydpm,
.chrono) on real files of those codes (tests/data/other-codes/, each folder's MANIFEST) and on
damaged copies.

Expected values come from a plain ``str.split``/``csv`` parse written here, or from physics: the
``.ene``'s kinetic energy, written by MercuryDPM, against 1/2 m v^2 of the ``.data`` block with the
driver's density; DEME's free flight, whose central differences of positions are the velocities.
"""

import csv
import importlib.util
import math
import os
import pathlib

import numpy as np
import pytest

from flowpost.io import RunFileError
from flowpost.io.readers.chrono import SOURCE as DEME
from flowpost.io.readers.mercurydpm import SOURCE as MERCURY
from tests.flowpost._fuzz_worker import ReaderWorker, faults, line_edit

CORPUS = pathlib.Path(__file__).parents[1] / "data" / "other-codes"
INSERTION = CORPUS / "mercurydpm-insertion" / "InsertionBoundarySelfTest.data"
PERIODIC = CORPUS / "mercurydpm-periodic3d" / "TimeDependentPeriodicBoundary3DSelfTest.data"
COLLISION = (CORPUS / "mercurydpm-collision"
             / "TwoParticleCollisionInteractionWithLiquidMigrationWilletViscousSelfTest.data")
TWO_D = CORPUS / "mercurydpm-2d" / "ExtremeOverlapUnitTest.data"
FULL = sorted((CORPUS / "chrono-spheres" / "full").glob("DEMdemo_output_*.csv"))
DEFAULT = sorted((CORPUS / "chrono-spheres" / "default").glob("DEMdemo_output_*.csv"))
DEME_DATA = CORPUS / "chrono-deme-data"


def _head(path):
    with open(path, "rb") as fh:
        return fh.read(4096)


def plain_blocks(path):
    """A .data file as [(t, (n, 14) array)], parsed with str.split."""
    lines = pathlib.Path(path).read_text().splitlines()
    blocks, i = [], 0
    while i < len(lines):
        header = lines[i].split()
        n = int(header[0])
        rows = [[float(w) for w in line.split()] for line in lines[i + 1:i + 1 + n]]
        blocks.append((float(header[1]), np.array(rows, dtype=float).reshape(n, 14)))
        i += 1 + n
    return blocks


def plain_ene(path):
    """A .ene file as {column: array}, parsed with str.split."""
    lines = [line.split() for line in pathlib.Path(path).read_text().splitlines() if line.strip()]
    names, rows = lines[0], np.array([[float(w) for w in r] for r in lines[1:]])
    return {name: rows[:, j] for j, name in enumerate(names)}


def sphere_mass(radius, density):
    return density * 4.0 / 3.0 * math.pi * radius**3


# -- MercuryDPM ------------------------------------------------------------------------------------

def test_mercury_files_are_recognised_by_content_and_nothing_else_is():
    for path in (INSERTION, PERIODIC, COLLISION, TWO_D):
        assert MERCURY.sniff(path, _head(path)), path
    others = [INSERTION.with_suffix(".ene"), PERIODIC.with_suffix(".ene"), *FULL, *DEFAULT,
              *DEME_DATA.glob("*.csv"), CORPUS / "liggghts-chute" / "dump.chute",
              INSERTION.parent / "MANIFEST"]
    for path in others:
        assert not MERCURY.sniff(path, _head(path)), path
    # a restarted run's .ene has rows and no header: 8 numbers, the first "0", as a 3-D block
    # header would be; the rows after it are not 14 wide, so it is no .data file
    ene_rows = b"".join(INSERTION.with_suffix(".ene").read_bytes().splitlines(True)[1:])
    assert ene_rows.split()[0] == b"0" and len(ene_rows.splitlines()[0].split()) == 8
    assert not MERCURY.sniff(INSERTION, ene_rows)
    # the name alone does not make a .data file
    assert not MERCURY.sniff(INSERTION, b"ITEM: TIMESTEP\n0\n")


def test_insertion_blocks_against_a_plain_parse():
    """3 blocks (the file's first 3), 0, 622 and 852 spheres; every value read as str.split
    reads it."""
    frames = MERCURY.frames(INSERTION)
    plain = plain_blocks(INSERTION)
    assert [f.n for f in frames] == [0, 622, 852] == [len(b) for _, b in plain]
    assert [f.time for f in frames] == [t for t, _ in plain] == [0.0, 0.001, 0.002]
    assert [f.step for f in frames] == [None] * 3
    assert [f.where for f in frames] == ["line 1", "line 2", "line 625"]
    for info, (_, rows) in zip(frames, plain, strict=True):
        data = MERCURY.read(info)
        assert data.id is None and data.mass is None and data.orientation is None
        np.testing.assert_array_equal(data.position, rows[:, 0:3].reshape(-1, 3))
        np.testing.assert_array_equal(data.velocity, rows[:, 3:6].reshape(-1, 3))
        np.testing.assert_array_equal(data.radius, rows[:, 6])
        np.testing.assert_array_equal(data.angular_velocity, rows[:, 10:13].reshape(-1, 3))


def test_insertion_kinetic_energy_is_the_ene_files():
    """MercuryDPM's .ene: traKineticEnergy = sum 1/2 m |v|^2 over the particles, m = 2000 kg/m^3
    x 4/3 pi r^3 (InsertionBoundarySelfTest.cpp: species.setDensity(2000)); at t = 0.002 it
    wrote 208.1300292 (10 digits)."""
    energy = MERCURY.energies(INSERTION)
    assert list(energy.data_vars) == ["potential", "kinetic_translation", "kinetic_rotation",
                                      "elastic"]
    plain = plain_ene(INSERTION.with_suffix(".ene"))
    np.testing.assert_array_equal(energy.time.values, plain["time"])
    np.testing.assert_array_equal(energy.kinetic_translation.values, plain["traKineticEnergy"])
    assert energy.kinetic_translation.attrs["units"] == "J"
    block = MERCURY.read(MERCURY.frames(INSERTION)[2])
    m = sphere_mass(block.radius, 2000.0)
    kinetic = 0.5 * np.sum(m * np.sum(block.velocity**2, axis=1))
    ene = float(energy.kinetic_translation.sel(time=0.002))
    assert ene == 208.1300292
    assert kinetic == pytest.approx(ene, rel=1e-8)
    # no gravity in that driver, no rotation
    assert np.all(energy.potential.values == 0) and np.all(energy.kinetic_rotation.values == 0)


def test_periodic_run_energies_match_every_block():
    """251 blocks of one sphere (r = 0.05, density 1: TimeDependentPeriodicBoundary3DSelfTest.cpp)
    every 0.2 s; the .ene has a row at each block's time, its kinetic energy 1/2 m v^2."""
    frames = MERCURY.frames(PERIODIC)
    assert len(frames) == 251 and {f.n for f in frames} == {1}
    times = np.array([f.time for f in frames])
    np.testing.assert_allclose(times, 0.2 * np.arange(251), rtol=0, atol=1e-12)
    energy = MERCURY.energies(PERIODIC)
    np.testing.assert_array_equal(energy.time.values, times)
    m = sphere_mass(0.05, 1.0)
    kinetic = [0.5 * m * float(np.sum(MERCURY.read(f).velocity**2)) for f in frames]
    np.testing.assert_allclose(kinetic, energy.kinetic_translation.values, rtol=1e-8)


def test_collision_blocks_against_a_plain_parse():
    frames = MERCURY.frames(COLLISION)
    plain = plain_blocks(COLLISION)
    assert len(frames) == len(plain) == 22 and {f.n for f in frames} == {2}
    for info, (t, rows) in zip(frames, plain, strict=True):
        data = MERCURY.read(info)
        assert info.time == t
        np.testing.assert_array_equal(data.position, rows[:, 0:3])
        np.testing.assert_array_equal(data.velocity, rows[:, 3:6])
    # the two spheres approach head-on at 0.4 m/s each (the driver's vel_x)
    first = MERCURY.read(frames[0])
    np.testing.assert_array_equal(first.velocity[:, 0], [-0.4, 0.4])
    assert MERCURY.energies(COLLISION) is None          # no .ene beside it


def test_a_2d_run_is_refused_by_name():
    with pytest.raises(RunFileError) as err:
        MERCURY.frames(TWO_D)
    text = str(err.value)
    assert str(TWO_D) in text and "\n" not in text
    assert "2-D" in text and "3-D" in text and "line 1" in text


def _block(n, t, rows):
    return f"{n} {t} 0 0 0 1 1 1 \n" + "".join(r + "\n" for r in rows)


def _row(x, v=0.5, r=0.01):
    return f"{x} 0.5 0.5 {v} 0 0 {r} 0 0 0 0 0 1 0"


def test_blocks_much_longer_than_the_ones_before_are_indexed_and_read(tmp_path):
    """The index skips a block's rows by counting newlines in chunks sized from the block before;
    a block of long rows after one of short rows takes many chunks."""
    short = [_row(0.1 * i) for i in range(3)]
    long_rows = [f"{0.001 * i:.17f} 0.5{'0' * 300} 0.5 0.25 0 0 0.01 0 0 0 0 0 1 0"
                 for i in range(500)]
    path = tmp_path / "long.data"
    path.write_text(_block(3, 0, short) + _block(500, 0.5, long_rows) + _block(3, 1, short))
    frames = MERCURY.frames(path)
    assert [f.n for f in frames] == [3, 500, 3]
    assert [f.where for f in frames] == ["line 1", "line 5", "line 506"]
    data = MERCURY.read(frames[1])
    np.testing.assert_allclose(data.position[:, 0], 0.001 * np.arange(500))
    np.testing.assert_array_equal(data.velocity[:, 0], 0.25)
    np.testing.assert_array_equal(MERCURY.read(frames[2]).position[:, 0], [0.0, 0.1, 0.2])


def test_files_without_a_last_newline_or_with_trailing_blank_lines_read(tmp_path):
    text = _block(2, 0, [_row(0.1), _row(0.2)]) + _block(2, 0.1, [_row(0.3), _row(0.4)])
    for name, body in (("cut.data", text.rstrip("\n")), ("blank.data", text + "\n\n  \n")):
        path = tmp_path / name
        path.write_text(body)
        frames = MERCURY.frames(path)
        assert [f.n for f in frames] == [2, 2], name
        np.testing.assert_array_equal(MERCURY.read(frames[1]).position[:, 0], [0.3, 0.4])


@pytest.mark.parametrize("body, where, words", [
    ("", "", "empty"),
    (_block(3, 0, [_row(0.1), _row(0.2)]), "line 1", "truncated"),
    # block 1 lacks a row: its "second row" is block 2's header, and block 2's row is no header
    (_block(2, 0, [_row(0.1)]) + _block(1, 1, [_row(0.2)]), "line 4", "rows missing"),
    (_block(1, 0, [_row(0.1)]) + "\n" + _block(1, 1, [_row(0.2)]), "line 3", "blank"),
    (_block(1, "nan", [_row(0.1)]), "line 1", "finite"),
    ("2 0 0 1 1 \n" + _row(0.1) + "\n", "line 1", "block header"),
])
def test_damaged_data_files_are_refused_when_indexed(tmp_path, body, where, words):
    path = tmp_path / "bad.data"
    path.write_text(body)
    with pytest.raises(RunFileError) as err:
        MERCURY.frames(path)
    assert err.value.where == where and words in err.value.problem, str(err.value)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("row, words", [
    ("0.1 0.5 0.5 0.5 0 0 0.01 0 0 0 0 0 1", "has 13 values; expected 14"),
    ("0.1 0.5 0.5 0.5 0 0 0.01 0 0 0 0 0 1 0 7", "has 15 values; expected 14"),
    ("0.1 abc 0.5 0.5 0 0 0.01 0 0 0 0 0 1 0", "y is 'abc'"),
    ("0.1 0.5 0.5 nan 0 0 0.01 0 0 0 0 0 1 0", "vx is nan; expected a finite number"),
    ("0.1 0.5 0.5 0.5 0 0 1e999 0 0 0 0 0 1 0", "r is inf"),
    (_row(0.1, r=0), "a clump's master particle"),
    (_row(0.1, r=-0.01), "radius is -0.01; expected > 0"),
])
def test_damaged_rows_are_refused_when_read_naming_the_line(tmp_path, row, words):
    path = tmp_path / "bad.data"
    path.write_text(_block(2, 0, [_row(0.2), _row(0.3)]) + _block(2, 0.1, [_row(0.2), row]))
    frames = MERCURY.frames(path)
    MERCURY.read(frames[0])
    with pytest.raises(RunFileError) as err:
        MERCURY.read(frames[1])
    assert err.value.where == "line 6" and words in err.value.problem, str(err.value)


def test_ene_files_headerless_missing_or_damaged(tmp_path):
    data = tmp_path / "flow.data"
    data.write_text(_block(1, 0, [_row(0.1)]))
    assert MERCURY.energies(data) is None
    # a restarted run appends rows without a header: 9 values are the newer columns
    ene = tmp_path / "flow.ene"
    ene.write_text("0.1 -2 3 0.5 0.25 0 0 0 4\n0.2 -2.5 3.5 0.5 0.25 0 0 0 5\n")
    energy = MERCURY.energies(data)
    np.testing.assert_array_equal(energy.time.values, [0.1, 0.2])
    np.testing.assert_array_equal(energy.potential.values, [-2.0, -2.5])
    np.testing.assert_array_equal(energy.elastic.values, [0.25, 0.25])
    # MULTIPLE_FILES data: flow.data.0003 has flow.ene beside it
    assert MERCURY.ene_path(tmp_path / "flow.data.0003") == ene
    header = "time gravitEnergy traKineticEnergy rotKineticEnergy elasticEnergy centerOfMassX " \
             "centerOfMassY centerOfMassZ\n"
    for body, where, words in (
            (header + "0 1 2 3 4 5 6 7\n0.1 1 2 3 4 5 6\n", "line 3", "has 7 values; expected 8"),
            (header + "0 1 2 3 4 5 6 7\n0.1 1 2 x 4 5 6 7\n", "line 3", "'x' is not a number"),
            (header + "0.2 1 2 3 4 5 6 7\n0.1 1 2 3 4 5 6 7\n", "line 3", "before the row above"),
            ("time energy\n0 1\n", "line 1", "expected a MercuryDPM .ene header")):
        ene.write_text(body)
        with pytest.raises(RunFileError) as err:
            MERCURY.energies(data)
        assert str(ene) in str(err.value) and err.value.where == where, str(err.value)
        assert words in err.value.problem, str(err.value)


def test_units_note_and_columns_of_mercury():
    assert "no units" in MERCURY.units_note(INSERTION)
    assert MERCURY.columns(INSERTION)[:7] == ("x", "y", "z", "vx", "vy", "vz", "r")


# -- DEM-Engine ------------------------------------------------------------------------------------

def plain_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {name: np.array([float(r[name]) for r in rows]) for name in rows[0]}


def test_the_script_regenerates_the_deme_frames_exactly(tmp_path):
    spec = importlib.util.spec_from_file_location("make_frames",
                                                  CORPUS / "chrono-spheres" / "make_frames.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main(tmp_path)
    made = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*.csv"))
    assert made == sorted(p.relative_to(CORPUS / "chrono-spheres") for p in (*FULL, *DEFAULT))
    for name in made:
        assert (tmp_path / name).read_bytes() == (CORPUS / "chrono-spheres" / name).read_bytes()


def test_deme_files_are_recognised_by_their_header():
    for path in (*FULL, *DEFAULT, DEME_DATA / "ContactChain_initial.csv"):
        assert DEME.sniff(path, _head(path)), path
    for path in (DEME_DATA / "3_clump.csv", DEME_DATA / "example_cnt_pairs.csv", INSERTION,
                 CORPUS / "liggghts-chute" / "dump.chute"):
        assert not DEME.sniff(path, _head(path)), path
    assert not DEME.sniff(FULL[0], b"\xff\xfe X,Y,Z,r\n")


def test_deme_full_content_against_a_csv_parse_and_free_flight():
    """make_frames.py's spheres fly freely under (0, 0, -9.81) m/s^2, a frame every 0.01 s: the
    central difference of positions is the middle frame's velocity, velocities change by g x
    0.02 s from frame 0 to 2, and |v| is DEME's absv column (which the reader does not read)."""
    assert [p.name for p in FULL] == [f"DEMdemo_output_{k:04d}.csv" for k in range(3)]
    datas = []
    for path in FULL:
        (info,) = DEME.frames(path)
        assert (info.key, info.step, info.time, info.n) == (0, None, None, 6)
        data = DEME.read(info)
        plain = plain_csv(path)
        np.testing.assert_array_equal(data.position, np.c_[plain["X"], plain["Y"], plain["Z"]])
        np.testing.assert_array_equal(data.radius, plain["r"])
        np.testing.assert_array_equal(data.velocity, np.c_[plain["v_x"], plain["v_y"],
                                                           plain["v_z"]])
        # each value rounded to 6 significant digits
        np.testing.assert_allclose(np.linalg.norm(data.velocity, axis=1), plain["absv"],
                                   rtol=1e-5)
        assert data.angular_velocity is None and data.id is None and data.mass is None
        datas.append(data)
    dt = 0.01
    central = (datas[2].position - datas[0].position) / (2 * dt)
    np.testing.assert_allclose(central, datas[1].velocity, atol=1e-4)   # 1e-6 m rounding / 0.02 s
    np.testing.assert_allclose(datas[2].velocity - datas[0].velocity,
                               np.tile([0.0, 0.0, -9.81 * 2 * dt], (6, 1)), atol=1e-6)
    np.testing.assert_array_equal(datas[0].radius, datas[2].radius)


def test_deme_default_content_has_no_velocities():
    for path in DEFAULT:
        data = DEME.read(DEME.frames(path)[0])
        plain = plain_csv(path)
        assert list(plain) == ["X", "Y", "Z", "r", "absv"]
        assert data.velocity is None and data.position.shape == (6, 3)
        np.testing.assert_array_equal(data.position[:, 2], plain["Z"])


def test_deme_clump_file_and_templates_are_refused_by_name():
    with pytest.raises(RunFileError) as err:
        DEME.frames(DEME_DATA / "ContactChain_initial.csv")
    assert "clump file" in str(err.value) and "WriteSphereFile" in str(err.value)
    for name in ("3_clump.csv", "example_cnt_pairs.csv"):
        with pytest.raises(RunFileError, match="expected a DEM-Engine sphere header"):
            DEME.frames(DEME_DATA / name)


HEADER = "X,Y,Z,r,absv,v_x,v_y,v_z,family"


def _csv(tmp_path, text, name="f.csv"):
    path = tmp_path / name
    path.write_bytes(text.encode())
    return path


def test_deme_row_counts_at_the_edges(tmp_path):
    rows = "0,0,0.5,0.01,1,1,0,0,0\n0.2,0,0.5,0.01,1,0,1,0,1\n"
    for text, n in ((HEADER + "\n", 0), (HEADER, 0), (HEADER + "\n" + rows, 2),
                    (HEADER + "\n" + rows.rstrip("\n"), 2), (HEADER + "\n" + rows + "\n \n\n", 2),
                    ((HEADER + "\n" + rows).replace("\n", "\r\n"), 2)):
        path = _csv(tmp_path, text)
        (info,) = DEME.frames(path)
        assert info.n == n, repr(text)
        data = DEME.read(info)
        assert data.position.shape == (n, 3) and data.velocity.shape == (n, 3)
        if n:
            np.testing.assert_array_equal(data.velocity, [[1, 0, 0], [0, 1, 0]])
            np.testing.assert_array_equal(data.position[:, 0], [0.0, 0.2])


@pytest.mark.parametrize("row, words", [
    ("0,0,0.5,0.01,1,1,0,0", "has 8 values; expected 9"),
    ("0,0,0.5,0.01,1,1,0,0,0,5", "has 10 values; expected 9"),
    ("0,abc,0.5,0.01,1,1,0,0,0", "Y is 'abc'"),
    ("0,0,0.5,nan,1,1,0,0,0", "r is nan; expected a finite"),
    ("0,0,0.5,0.01,1,1,inf,0,0", "v_y is inf"),
    ("0,0,0.5,0,1,1,0,0,0", "r is 0; expected a radius > 0"),
])
def test_deme_damaged_rows_name_the_line(tmp_path, row, words):
    path = _csv(tmp_path, f"{HEADER}\n0,0,0.5,0.01,1,1,0,0,0\n{row}\n0.4,0,0.5,0.01,1,1,0,0,0\n")
    (info,) = DEME.frames(path)
    with pytest.raises(RunFileError) as err:
        DEME.read(info)
    assert err.value.where == "line 3" and words in err.value.problem, str(err.value)
    assert str(path) in str(err.value)


def test_deme_header_with_a_column_twice_is_refused(tmp_path):
    path = _csv(tmp_path, "X,Y,Z,r,v_x,v_x\n0,0,0,0.1,1,1\n")
    with pytest.raises(RunFileError, match="names v_x twice"):
        DEME.frames(path)


def test_units_note_and_columns_of_deme():
    assert "no units" in DEME.units_note(FULL[0])
    assert DEME.columns(FULL[0]) == ("X", "Y", "Z", "r", "absv", "v_x", "v_y", "v_z", "w_x",
                                     "w_y", "w_z", "family")


# -- damaged copies, in a subprocess: never a traceback or a hang ----------------------------------

SEED = int(os.environ.get("FLOWPOST_FUZZ_SEED", "2012"))
SCALE = float(os.environ.get("FLOWPOST_FUZZ_SCALE", "1"))


def read_mercury_or_deme(trial):
    """The worker's reading of one damaged file (tests/flowpost/_fuzz_worker.py): sniffed,
    indexed, every frame read (and a .data file's .ene); their values."""
    source = MERCURY if trial["kind"] == "mercury" else DEME
    with open(trial["path"], "rb") as fh:
        source.sniff(trial["path"], fh.read(4096))
    frames = source.frames(trial["path"])
    datas = [source.read(f) for f in frames]
    if trial["kind"] == "mercury":
        source.energies(trial["path"])
    return dict(outcome="read", n=[f.n for f in frames],
                position=[d.position.tolist() for d in datas],
                velocity=[None if d.velocity is None else d.velocity.tolist() for d in datas],
                radius=[d.radius.tolist() for d in datas])


@pytest.fixture(scope="module")
def worker():
    with ReaderWorker(read_mercury_or_deme, preload=("pandas", "xarray")) as w:
        yield w


def _n(default):
    return max(1, int(round(default * SCALE)))


def _check(results, paths):
    """Every outcome a read of finite positions or a one-line RunFileError naming the file, each
    within CPU_LIMIT_S of CPU time."""
    bad = []
    for r in results:
        path = str(paths[r["k"]])
        bad += [(path, *fault) for fault in faults(r, [path])]
        if r["outcome"] == "read":
            flat = [x for frame in r["position"] for row in frame for x in row]
            if not all(math.isfinite(x) for x in flat):
                bad.append((path, "non-finite position read", ""))
    assert not bad, f"{len(bad)} of {len(results)} trials failed: {bad[:4]}"


def _original(kind):
    path = COLLISION if kind == "mercury" else FULL[2]
    source = MERCURY if kind == "mercury" else DEME
    datas = [source.read(f) for f in source.frames(path)]
    return path, datas


_GARBAGE = ["", "nan", "1e999", "-", "abc", "3.5.1", "0x10", "  ", "\t", "1,5", ",", "X,Y,Z,r",
            "2 0 0 0 0 1 1 1", "-0", "1e-400"]


@pytest.mark.parametrize("kind", ["mercury", "deme"])
def test_damaged_copies_read_or_fail_cleanly(tmp_path, worker, kind):
    """Byte corruption, truncation and line edits of a real .data file and of a DEME frame: a
    read or a one-line RunFileError naming the file, never a traceback or a hang; a truncated
    copy that reads gives the original's values (frames and rows it keeps)."""
    rng = np.random.default_rng(SEED + (kind == "deme"))
    original, datas = _original(kind)
    data = original.read_bytes()
    suffix = original.suffix
    trials = []                                 # (path, kind of damage)
    for _ in range(_n(25)):
        damaged = bytearray(data)
        for at in rng.integers(0, len(data), int(rng.integers(1, 6))):
            damaged[at] = int(rng.integers(256))
        trials.append((bytes(damaged), "bytes"))
    for n in sorted(set(rng.integers(0, len(data), _n(25)).tolist()) | {0, 1, len(data) - 1}):
        trials.append((data[:n], "cut"))
    lines = data.decode().splitlines()
    for _ in range(_n(30)):
        edited = line_edit(lines, rng, _GARBAGE, " " if kind == "mercury" else ",", keep_one=True)
        trials.append((edited.encode(), "edit"))
    paths, results = [], []
    for k, (body, _) in enumerate(trials):
        path = tmp_path / f"t{k:03d}" / f"damaged{suffix}"
        path.parent.mkdir()
        path.write_bytes(body)
        paths.append(path)
        results.append(worker.run(k, path, kind=kind))
    _check(results, paths)
    outcomes = {(how, r["outcome"]) for (_, how), r in zip(trials, results, strict=True)}
    assert ("bytes", "error") in outcomes and ("edit", "error") in outcomes, outcomes
    assert ("cut", "read") in outcomes and ("cut", "error") in outcomes, outcomes
    for (_, how), r in zip(trials, results, strict=True):
        if how != "cut" or r["outcome"] != "read":
            continue
        assert len(r["position"]) <= len(datas)
        for j, position in enumerate(r["position"]):
            rows = len(position)
            np.testing.assert_array_equal(np.reshape(position, (-1, 3)), datas[j].position[:rows])
            np.testing.assert_array_equal(r["radius"][j], datas[j].radius[:rows])


# -- end to end: flowpost.open_run -----------------------------------------------------------------

def test_open_run_reads_a_mercury_data_file():
    from flowpost import open_run

    plain = plain_blocks(COLLISION)
    with open_run(COLLISION, density=2500.0) as run:
        assert (run.n_frames, run.n_particles) == (22, 2)
        np.testing.assert_array_equal(run.time, [t for t, _ in plain])
        assert "no units" in run.units_note
        for j in (0, 11, 21):
            frame = run.frame(j)
            np.testing.assert_array_equal(frame.position, plain[j][1][:, 0:3])
            np.testing.assert_array_equal(frame.velocity, plain[j][1][:, 3:6])
        # spheres of the file's radius, masses from the driver's density 2500 kg/m^3
        np.testing.assert_allclose(run.mass, sphere_mass(0.00087, 2500.0), rtol=1e-12)


def test_open_run_kinetic_energy_matches_mercurys_ene():
    """Through the series (density 1, the driver's): sum 1/2 m v^2 of every frame is the .ene's
    traKineticEnergy at that time."""
    from flowpost import open_run

    plain = plain_ene(PERIODIC.with_suffix(".ene"))
    with open_run(PERIODIC, density=1.0) as run:
        np.testing.assert_array_equal(run.time, plain["time"])
        kinetic = [0.5 * float(np.sum(run.mass[:, None] * run.frame(j).velocity**2))
                   for j in range(run.n_frames)]
    np.testing.assert_allclose(kinetic, plain["traKineticEnergy"], rtol=1e-8)


def test_open_run_refuses_mercury_runs_it_cannot_match_or_analyse():
    from flowpost import open_run

    # no ids in a .data file: particles are matched by order, which a changing count breaks
    with pytest.raises(RunFileError) as err:
        open_run(INSERTION)
    assert err.value.where == "line 625" and "852" in err.value.problem, str(err.value)
    with pytest.raises(RunFileError, match="2-D"):
        open_run(TWO_D)


def test_open_run_reads_a_folder_of_deme_frames_with_a_frame_interval():
    """Frames ordered by the number in their names, times = index x 0.01 s; with DEME's z up
    mapped to flowpost's Y (axes x,z,y), the velocity changes by -9.81 x 0.02 along Y."""
    from flowpost import open_run

    folder = FULL[0].parent
    with open_run(folder, frame_interval=0.01, axes="x,z,y") as run:
        assert (run.n_frames, run.n_particles) == (3, 6)
        np.testing.assert_allclose(run.time, [0.0, 0.01, 0.02], rtol=0, atol=1e-15)
        for j, path in enumerate(FULL):
            plain = plain_csv(path)
            np.testing.assert_array_equal(run.frame(j).position,
                                          np.c_[plain["X"], plain["Z"], plain["Y"]])
        dv = run.frame(2).velocity - run.frame(0).velocity
        np.testing.assert_allclose(dv, np.tile([0.0, -9.81 * 0.02, 0.0], (6, 1)), atol=1e-6)
    with pytest.raises(RunFileError, match=r"pass the time between frames: frame_interval \(s\)$"):
        open_run(folder)


def test_open_run_refuses_a_deme_clump_file_by_name():
    from flowpost import open_run

    with pytest.raises(RunFileError, match="clump file"):
        open_run(DEME_DATA / "ContactChain_initial.csv", frame_interval=0.01)
