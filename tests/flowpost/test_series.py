"""A run from a series of files (issue 41): LIGGGHTS' one dump a step in post/ with its log in the
folder above, and any format with a Source (here a fake one, in a tiny text format of its own):
how the input is resolved, how frames are ordered, particles matched and times found, and the one
line each bad input gets."""

import importlib.util
import os
import pathlib
import re
import shutil
import sys
import tracemalloc

import numpy as np
import pytest

from flowpost.io import RunFileError, box_shape, open_run
from flowpost.io.readers import detect
from flowpost.io.readers.lammps import LammpsSource, script_settings
from flowpost.io.readers.series import (
    SeriesRun,
    file_number,
    input_anchor,
    resolve_series,
    series_pattern,
)
from flowpost.io.readers.source import FrameData, FrameInfo, Source
from tests._progress import run_watched
from tests.flowpost.test_readers import write_dump

FLOWPOST = shutil.which("flowpost")
CORPUS = pathlib.Path(__file__).parents[1] / "data" / "other-codes" / "liggghts-post"
COLUMNS = ["id", "type", "x", "y", "z", "vx", "vy", "vz", "radius"]


# -- a fake format: "FAKEDEM" blocks of a header and rows -----------------------------------------


class FakeSource(Source):
    """A tiny format of its own: each frame is a block

        FAKEDEM [ROLE]      (walls, interactions, ...; default particles)
        step 100            (optional)
        time 0.5            (optional)
        n 3
        columns id x y z ...
        <n rows>

    Counts the frames it reads, so tests can see what a series holds in memory."""

    name = "fake"
    label = "fake DEM table"

    def __init__(self, shapes=None):
        self.reads = 0
        self._shapes = shapes

    def sniff(self, path, head):
        return head.startswith(b"FAKEDEM")

    def role(self, path):
        with open(path) as fh:
            words = fh.readline().split()
        return words[1] if len(words) > 1 else "particles"

    def _blocks(self, path):
        lines = pathlib.Path(path).read_text().splitlines()
        starts = [k for k, line in enumerate(lines) if line.startswith("FAKEDEM")]
        out = []
        for b, start in enumerate(starts):
            stop = starts[b + 1] if b + 1 < len(starts) else len(lines)
            head = {}
            k = start + 1
            while k < stop and lines[k].split()[0] in ("step", "time", "n", "columns"):
                words = lines[k].split()
                head[words[0]] = words[1:]
                k += 1
            n = int(head["n"][0])
            if stop - k != n:
                raise RunFileError(path, f"line {k + 1}", f"has {stop - k} rows; expected {n} "
                                                          "(truncated?)")
            out.append((head, lines[k:stop], start))
        return out

    def frames(self, path):
        path = pathlib.Path(path)
        return [FrameInfo(path, b, int(h["step"][0]) if "step" in h else None,
                          float(h["time"][0]) if "time" in h else None, int(h["n"][0]),
                          f"line {start + 1}")
                for b, (h, _, start) in enumerate(self._blocks(path))]

    def read(self, info):
        self.reads += 1
        head, rows, _ = self._blocks(info.file)[info.key]
        cols = head["columns"]
        table = np.array([[float(v) for v in r.split()] for r in rows]).reshape(len(rows),
                                                                                 len(cols))

        def take(*names):
            if not all(c in cols for c in names):
                return None
            out = table[:, [cols.index(c) for c in names]]
            return out[:, 0] if len(names) == 1 else out

        ids = take("id")
        shape = take("shape")
        return FrameData(position=take("x", "y", "z"),
                         id=None if ids is None else ids.astype(np.int64),
                         velocity=take("vx", "vy", "vz"),
                         orientation=take("qw", "qx", "qy", "qz"), radius=take("radius"),
                         mass=take("mass"), shape=None if shape is None else shape.astype(int))

    def shapes(self, path):
        return self._shapes


def fake_block(rows, columns=("id", "x", "y", "z", "radius"), step=None, time=None,
               role=None):
    text = f"FAKEDEM {role}\n" if role else "FAKEDEM\n"
    if step is not None:
        text += f"step {step}\n"
    if time is not None:
        text += f"time {time!r}\n"
    text += f"n {len(rows)}\ncolumns {' '.join(columns)}\n"
    return text + "".join(" ".join(repr(float(v)) for v in r) + "\n" for r in rows)


def write_fake(path, rows, **kw):
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(fake_block(rows, **kw))
    return path


def _rows(step, ids, radius=0.002):
    """One row per id, x = id/100 + step * 1e-6, so order and matching errors show."""
    return [[i, 1, 0.01 * i + step * 1e-6, 0.1 + 0.001 * i, 0.002, 0.5, 0.0, 0.0, radius]
            for i in ids]


def write_post(root, steps_ids, columns=COLUMNS, name="dump{}.liggghts"):
    """LIGGGHTS' layout: root/post/dump<step>.liggghts, one `dump custom` file a step."""
    post = root / "post"
    post.mkdir(parents=True, exist_ok=True)
    paths = []
    for step, ids in steps_ids:
        rows = _rows(step, ids)
        if columns != COLUMNS:
            rows = [[r[COLUMNS.index(c)] for c in columns] for r in rows]
        paths.append(write_dump(post / name.format(step), [(step, rows)], columns))
    return paths


LOG = ("LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, compiled 2018-02-06)\n"
       "units\t\tsi\nvariable\tdt equal 0.00001\ntimestep\t${dt}\ntimestep\t1e-05\n"
       "run\t\t2000\n")


# -- names, patterns and anchors ------------------------------------------------------------------


def test_file_numbers_and_patterns():
    assert file_number("particles_200000.vtu") == 200000
    assert file_number("dump.4000") == 4000                 # LAMMPS' dump.* (numeric suffix)
    assert file_number("flow.h5") is None                   # a suffix's digits are no frame number
    assert file_number("DEMdemo_output_0004.csv") == 4
    assert series_pattern("sim_spheres.100.vtu") == "sim_spheres.*.vtu"
    assert series_pattern("conf12") == "conf*"
    assert str(input_anchor(["a/b/d1.dump", "a/b/d2.dump"])) == os.path.join("a", "b")
    assert input_anchor("dump*.liggghts").is_absolute()     # '.' has no name: absolute


# -- ordering -------------------------------------------------------------------------------------


def test_frames_are_ordered_by_their_step_not_their_names(tmp_path):
    # dump0, dump500, dump1000, dump20000: by name (as text) 500 would come after 20000
    write_post(tmp_path, [(20000, [1, 2]), (500, [1, 2]), (0, [1, 2]), (1000, [1, 2])])
    with open_run(tmp_path / "post", dt=1e-5) as run:
        assert isinstance(run, SeriesRun)
        np.testing.assert_array_equal(run.step, [0, 500, 1000, 20000])
        np.testing.assert_allclose(run.time, [0.0, 5e-3, 1e-2, 0.2])
        for j, step in enumerate([0, 500, 1000, 20000]):
            # x of particle 1 is 0.01 + step * 1e-6 (see _rows)
            assert run.frame(j).position[0, 0] == pytest.approx(0.01 + step * 1e-6)


def test_without_steps_the_number_in_the_name_orders_numerically(tmp_path):
    src = FakeSource()
    for number in (4000, 200000, 30000):
        write_fake(tmp_path / f"particles_{number}.fake", [[1, number, 0, 0, 0.01]])
    with open_run(tmp_path, frame_interval=0.25, sources=[src]) as run:
        # particles_200000 comes after particles_4000 and particles_30000
        np.testing.assert_array_equal(run.step, [4000, 30000, 200000])
        np.testing.assert_allclose([run.frame(j).position[0, 0] for j in range(3)],
                                   [4000, 30000, 200000])
        # time = frame index x 0.25 s
        np.testing.assert_allclose(run.time, [0.0, 0.25, 0.5])
        assert run.time_source == "frame index x frame_interval 0.25 s (the files record no step or time)"


def test_recorded_times_order_and_time_the_frames(tmp_path):
    src = FakeSource()
    paths = [write_fake(tmp_path / f"f{k}.fake", [[1, t, 0, 0, 0.01]], time=t)
             for k, t in enumerate((0.3, 0.1, 0.2))]
    with open_run(paths, sources=[src]) as run:
        np.testing.assert_allclose(run.time, [0.1, 0.2, 0.3])
        np.testing.assert_allclose([run.frame(j).position[0, 0] for j in range(3)],
                                   [0.1, 0.2, 0.3])
        assert run.time_source == "each file's recorded time"
    for flag in ("dt", "frame_interval"):
        with pytest.raises(RunFileError, match=f"records its times in every file; {flag} would "
                                               f"replace them: leave {flag} out$"):
            open_run(paths, sources=[src], **{flag: 0.1})


def test_several_frames_a_file_and_two_frames_at_one_step_are_refused(tmp_path):
    src = FakeSource()
    a = tmp_path / "a.fake"
    a.write_text(fake_block([[1, 0, 0, 0, 0.01]], step=0) +
                 fake_block([[1, 1, 0, 0, 0.01]], step=10))
    b = write_fake(tmp_path / "b.fake", [[1, 2, 0, 0, 0.01]], step=20)
    with open_run([b, a], sources=[src], dt=0.5) as run:   # a file of two frames, and another
        np.testing.assert_array_equal(run.step, [0, 10, 20])
        np.testing.assert_allclose(run.time, [0.0, 5.0, 10.0])
        assert run.frame_file(1).file == a and run.frame_file(1).key == 1
    c = write_fake(tmp_path / "c.fake", [[1, 3, 0, 0, 0.01]], step=10)
    with pytest.raises(RunFileError, match=r"holds a frame at the same step 10 as a\.fake "
                                           r"\(line \d+\); expected one frame per step") as err:
        open_run([a, b, c], sources=[src], dt=0.5)
    assert err.value.file == str(c)


def test_two_dumps_of_a_restart_sharing_a_step_are_refused(tmp_path):
    write_post(tmp_path, [(0, [1]), (1000, [1])])
    (tmp_path / "post" / "restart1000.liggghts").write_bytes(
        (tmp_path / "post" / "dump1000.liggghts").read_bytes())
    with pytest.raises(RunFileError, match="at the same step 1000 as"):
        open_run(str(tmp_path / "post" / "*.liggghts"), dt=1e-5)


# -- matching particles ---------------------------------------------------------------------------


def test_particles_are_matched_by_id_as_they_appear_and_leave(tmp_path):
    # ids 1 2 3; then 3 1 2 5 (5 inserted, rows shuffled); then 5 2 (1 and 3 left)
    rng = np.random.default_rng(0)
    post = tmp_path / "post"
    post.mkdir()
    for step, ids in ((0, [1, 2, 3]), (1000, [3, 1, 2, 5]), (2000, [5, 2])):
        rows = [_rows(step, [i])[0] for i in rng.permutation(ids)]
        write_dump(post / f"dump{step}.liggghts", [(step, rows)], COLUMNS)
    with open_run(post, dt=1e-5) as run:
        assert (run.n_frames, run.n_particles) == (3, 4)
        np.testing.assert_array_equal(run.ids, [1, 2, 3, 5])
        np.testing.assert_array_equal(run.particles_per_frame, [3, 4, 2])
        assert run.frame(1).present is None
        for j, (step, ids) in enumerate(((0, [1, 2, 3]), (1000, [1, 2, 3, 5]), (2000, [2, 5]))):
            fr = run.frame(j)
            present = np.isin(run.ids, ids)
            if j != 1:
                np.testing.assert_array_equal(fr.present, present)
            assert np.all(np.isnan(fr.position[~present]))
            np.testing.assert_allclose(fr.position[present, 0], 0.01 * np.array(ids) + step * 1e-6)
            np.testing.assert_allclose(fr.velocity[present], [[0.5, 0, 0]] * len(ids))


def test_without_ids_particles_are_matched_by_order(tmp_path):
    src = FakeSource()
    cols = ("x", "y", "z", "radius")
    for k in range(3):
        write_fake(tmp_path / f"out_{k}.fake", [[k + 0.1, 0, 0, 0.01], [k + 0.2, 0, 0, 0.02]],
                   columns=cols)
    with open_run(tmp_path, sources=[src], frame_interval=1.0) as run:
        assert run.ids is None and run.n_particles == 2
        np.testing.assert_allclose(run.frame(2).position[:, 0], [2.1, 2.2])
        # two radii, two species
        assert sorted(s.sweep_radius for s in run.shapes) == [0.01, 0.02]
    write_fake(tmp_path / "out_3.fake", [[3.1, 0, 0, 0.01]], columns=cols)
    with pytest.raises(RunFileError, match=r"out_3\.fake at line 1: has 1 particle; out_2\.fake "
                                           r"\(line 1\) has 2: without particle ids") as err:
        open_run(tmp_path, sources=[src], frame_interval=1.0)
    assert "\n" not in str(err.value)


def test_ids_in_some_files_only_are_refused(tmp_path):
    src = FakeSource()
    write_fake(tmp_path / "out_0.fake", [[1, 0, 0, 0, 0.01]])
    write_fake(tmp_path / "out_1.fake", [[0, 0, 0, 0.01]], columns=("x", "y", "z", "radius"))
    with pytest.raises(RunFileError, match=r"out_1\.fake at line 1: has no ids; out_0\.fake "
                                           r"\(line 1\) has ids: expected ids in every file"):
        open_run(tmp_path, sources=[src], frame_interval=1.0)


# -- times ----------------------------------------------------------------------------------------


def test_the_log_in_the_folder_above_post_gives_the_time_step(tmp_path):
    write_post(tmp_path, [(0, [1]), (1000, [1]), (2500, [1])])
    (tmp_path / "log.liggghts").write_text(LOG)
    with open_run(tmp_path / "post") as run:
        # timestep ${dt} then its echo 'timestep 1e-05': time = step x 1e-5 s
        np.testing.assert_allclose(run.time, [0.0, 0.01, 0.025])
        assert run.time_source == "timestep x 1e-05 s (timestep 1e-05 in ../log.liggghts)"
    # the single-dump reader looks there too
    with open_run(tmp_path / "post" / "dump1000.liggghts") as one:
        assert one.time_source == "timestep x 1e-05 s (timestep 1e-05 in ../log.liggghts)"
        np.testing.assert_allclose(one.time, [0.01])


@pytest.mark.parametrize("text, expected", [
    ("timestep ${dt}\ntimestep 1e-06\nrun 10\n", 1e-6),            # a log's echo
    ("timestep 1e-5\nrun 10\ntimestep 1e-5\nrun 10\n", 1e-5),      # twice the same value
    ("variable dt equal 2e-6\ntimestep ${dt}\nrun 10\n", 2e-6),    # an input script's variable
    ("variable d equal 3e-6\ntimestep $d\n", 3e-6),
    ("timestep 1e-5\nrun 10\ntimestep 2e-5\nrun 10\n", None),      # two values: ambiguous
    ("timestep ${dt}\nrun 10\n", None),                            # a variable never defined
    ("variable dt index 1e-5 2e-5\ntimestep ${dt}\n", None),       # a loop of values
])
def test_script_timesteps(tmp_path, text, expected):
    (tmp_path / "log.lammps").write_text(text)
    got = script_settings(tmp_path / "dump.1000")
    assert got["timestep"] == expected
    assert got["name"] == "log.lammps"


def test_a_log_beside_the_dumps_comes_before_the_one_above(tmp_path):
    write_post(tmp_path, [(0, [1]), (10, [1])])
    (tmp_path / "log.liggghts").write_text("timestep 1e-5\n")
    (tmp_path / "post" / "in.chute").write_text("timestep 2e-5\n")
    with open_run(tmp_path / "post") as run:
        assert run.time_source == "timestep x 2e-05 s (timestep 2e-05 in in.chute)"


def test_steps_without_a_time_step(tmp_path):
    write_post(tmp_path, [(0, [1]), (1000, [1])])
    post = tmp_path / "post"
    with pytest.raises(RunFileError, match=r"records steps but no time .*pass the time step: "
                                           r"dt \(s\)$"):
        open_run(post)
    with pytest.raises(RunFileError, match=r"give the time step, dt \(s\), not frame_interval "
                                           r"\(time = step x dt\)$"):
        open_run(post, frame_interval=0.1)
    (tmp_path / "log.liggghts").write_text("timestep 1e-5\nrun 1\ntimestep 2e-5\n")
    with pytest.raises(RunFileError, match=r"\.\./log\.liggghts sets the timestep through a "
                                           "variable or more than once"):
        open_run(post)
    with open_run(post, require_time=False) as run:
        assert np.all(np.isnan(run.time)) and run.time_source == ""
    with open_run(post, dt=2e-3) as run:
        np.testing.assert_allclose(run.time, [0.0, 2.0])
        assert run.time_source == "timestep x dt 0.002 s"


def test_a_series_that_records_nothing_needs_a_frame_interval(tmp_path):
    src = FakeSource()
    for k in range(2):
        write_fake(tmp_path / f"DEMdemo_output_{k:04d}.fake", [[1, k, 0, 0, 0.01]])
    with pytest.raises(RunFileError, match=r"records neither the step nor the time .*; pass the "
                                           r"time between frames: frame_interval \(s\)$"):
        open_run(tmp_path, sources=[src])
    with pytest.raises(RunFileError, match=r", so dt \(time = step x dt\) cannot apply; pass the "
                                           r"time between frames: frame_interval \(s\)$"):
        open_run(tmp_path, sources=[src], dt=1e-3)
    with open_run(tmp_path, sources=[src], require_time=False) as run:
        assert run.time_hint == "the time between frames, frame_interval (s)"
        assert "pass the time between frames, frame_interval (s)" in run.summary()
    with pytest.raises(ValueError, match="^frame_interval is -1"):
        open_run(tmp_path, sources=[src], frame_interval=-1)


# -- sizes, masses and shapes ---------------------------------------------------------------------


def test_radius_and_density_for_files_without_them(tmp_path):
    src = FakeSource()
    for k in range(2):
        write_fake(tmp_path / f"o_{k}.fake", [[1, k, 0, 0], [2, k, 1, 0]],
                   columns=("id", "x", "y", "z"))
    with pytest.raises(RunFileError, match=r"records no radius for 2 of the 2 particles; pass "
                                           r"the particle radius, radius \(m\), or a shape, shape "
                                           r"\(e\.g\. box_shape\(L, H, W\)\)$"):
        open_run(tmp_path, sources=[src], frame_interval=1.0)
    with open_run(tmp_path, sources=[src], frame_interval=1.0, radius=0.1, density=1000) as run:
        # m = 1000 kg/m^3 x 4/3 pi 0.1^3 m^3 = 4.18879 kg each
        np.testing.assert_allclose(run.mass, [4000 / 3 * np.pi * 1e-3] * 2)
        assert run.shapes[0].sweep_radius == 0.1


def test_polyhedra_from_the_source_shapes(tmp_path):
    box = box_shape(0.2, 0.1, 0.05, density=2000.0)
    src = FakeSource(shapes=[box])
    cols = ("id", "x", "y", "z", "qw", "qx", "qy", "qz", "shape", "mass")
    c = np.cos(np.pi / 4)
    for k in range(2):
        # turned 90 degrees about z: the body x (0.2 m long) along the lab y
        write_fake(tmp_path / f"conf{k}", [[7, k, 0, 0, c, 0, 0, c, 0, 2.0]], columns=cols)
    with open_run(tmp_path, sources=[src], frame_interval=1.0) as run:
        assert run.shapes == [box] and run.species.tolist() == [0]
        corners = run.corners(1)[0]
        # about the centre (1, 0, 0): x = 1 +- 0.1 m / 2 (the height), y = +- 0.2 m / 2
        np.testing.assert_allclose(np.unique(np.round(corners[:, 0], 12)), [0.95, 1.05])
        np.testing.assert_allclose(np.unique(np.round(corners[:, 1], 12)), [-0.1, 0.1])
        np.testing.assert_allclose(run.mass, [2.0])


# -- reopening, size, memory ----------------------------------------------------------------------


def test_reopen_and_open_options_give_the_same_series(tmp_path):
    paths = write_post(tmp_path, [(0, [1, 2]), (100, [2, 3]), (200, [3])])
    (tmp_path / "post" / "notes.txt").write_text("not a dump\n")
    run = open_run(tmp_path / "post", dt=1e-3, density=2500)
    assert run.file_size == sum(p.stat().st_size for p in paths)
    again = run.reopen()
    other = open_run(run.path, **run.open_options)
    for r in (again, other):
        assert type(r) is SeriesRun and r.n_frames == 3
        np.testing.assert_array_equal(r.ids, run.ids)
        np.testing.assert_array_equal(r.frame(1).position, run.frame(1).position)
        np.testing.assert_array_equal(r.time, run.time)
        np.testing.assert_array_equal(r.mass, run.mass)
    # the stray file is left out and named, not read
    assert "notes.txt" in run.series_note


def _open_peak(folder, n_frames, n=3000):
    """Peak memory (bytes) of opening a series of ``n_frames`` files of ``n`` particles."""
    src = FakeSource()
    ids = np.arange(n)
    for k in range(n_frames):
        write_fake(folder / f"p_{k}.fake", np.column_stack([ids, ids * 1e-3 + k, ids * 0.0,
                                                            ids * 0.0, ids * 0 + 0.01]))
    tracemalloc.start()
    run = open_run(folder, sources=[src], frame_interval=1.0)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return run, src, peak


def test_one_frame_in_memory_at_a_time(tmp_path):
    _, _, peak_2 = _open_peak(tmp_path / "two", 2)
    run, src, peak_20 = _open_peak(tmp_path / "twenty", 20)
    # opening reads every frame, one at a time: ten times the frames, about the same peak
    # (all 20 frames' positions alone would be 20 x 3000 x 3 x 8 = 1.4 MB more)
    assert peak_20 < 1.3 * peak_2
    assert src.reads == 20                         # every frame read once, when opened
    run.frame(5)
    run.frame(5)
    run.frame(-1)
    assert src.reads == 22                         # the last frame read is kept, no other


# -- resolving the input, and bad input -----------------------------------------------------------


def test_a_folder_of_particles_and_walls_picks_the_particles(tmp_path):
    src = FakeSource()
    for k in (0, 10, 20):
        write_fake(tmp_path / f"sim_spheres.{k}.fake", [[1, k, 0, 0, 0.01], [2, k, 1, 0, 0.01]],
                   step=k)
        write_fake(tmp_path / f"sim_facets.{k}.fake", [[1, 0, 0, 0, 0.5]] * 5, step=k,
                   role="walls", columns=("x", "y", "z", "radius"))
        write_fake(tmp_path / f"sim_intrs.{k}.fake", [[1, 0, 0, 0, 0.5]] * 4, step=k,
                   role="interactions", columns=("x", "y", "z", "radius"))
    with open_run(tmp_path, sources=[src], dt=1.0) as run:
        assert run.n_particles == 2 and run.n_frames == 3
        assert all(f.name.startswith("sim_spheres") for f in run.files)
        assert run.series_note == ("picked the 3 particle files sim_spheres.*.fake; left out 3 "
                                   "wall files (sim_facets.*.fake), 3 interaction files "
                                   "(sim_intrs.*.fake)")
        assert "note        picked the 3 particle files" in run.summary()
    found = resolve_series(tmp_path, sources=[src])
    assert [f.name for f in found.files] == ["sim_spheres.0.fake", "sim_spheres.10.fake",
                                             "sim_spheres.20.fake"]
    walls = sorted(tmp_path.glob("sim_facets*"))
    with pytest.raises(RunFileError, match=r"names no particle file, only 3 wall files "
                                           r"\(sim_facets\.\*\.fake\); expected the particle"):
        open_run(walls, sources=[src], dt=1.0)
    with pytest.raises(RunFileError, match="is a wall file; expected particle files"):
        SeriesRun(tmp_path, walls, sources=[src], dt=1.0)
    only = tmp_path / "walls"
    only.mkdir()
    for w in walls:
        w.rename(only / w.name)
    with pytest.raises(RunFileError, match=r"walls: holds no particle file, only 3 wall files "
                                           r"\(sim_facets\.\*\.fake\)"):
        open_run(only, sources=[src], dt=1.0)


def test_a_folder_of_two_particle_series_is_refused(tmp_path):
    write_post(tmp_path, [(0, [1]), (10, [1])])
    write_post(tmp_path, [(0, [1]), (10, [1])], name="pack{}.liggghts")
    with pytest.raises(RunFileError, match=r"holds 2 series: dump\*\.liggghts \(2 files\), "
                                           r"pack\*\.liggghts \(2 files\); expected one: give "
                                           "its files"):
        open_run(tmp_path / "post", dt=1.0)


BAD = {
    "empty folder": (lambda d: (d / "e").mkdir() or d / "e", "is an empty folder; expected"),
    "glob matching nothing": (lambda d: str(d / "post" / "nothing*.liggghts"),
                              "matches no file; expected a pattern"),
    "missing file of a list": (lambda d: [d / "post" / "dump0.liggghts",
                                          d / "post" / "dump5.liggghts"], "no such file"),
    "truncated file": (lambda d: _truncate(d / "post" / "dump10.liggghts"),
                       r"dump10\.liggghts at line 10: frame at timestep 10 has 1 atom lines; "
                       r"expected 2 \(truncated frame\?\)"),
    "damaged file of the series": (lambda d: _garbage(d / "post" / "dump10.liggghts"),
                                   r"dump10\.liggghts: is not a LAMMPS/LIGGGHTS text dump file "
                                   r"like the other dump\*\.liggghts files"),
    "file of another format in a list": (
        lambda d: [d / "post" / "dump0.liggghts", write_fake(d / "x.fake", [[1, 0, 0, 0, 1]])],
        r"x\.fake: is a fake DEM table file; dump0\.liggghts is a LAMMPS/LIGGGHTS text dump "
        "file: expected the files of one series, in one format"),
    "text file in a list": (lambda d: [d / "post" / "dump0.liggghts", _garbage(d / "a.txt")],
                            r"a\.txt: is not a particle file of a known format; expected one of: "
                            "LAMMPS/LIGGGHTS text dump, fake DEM table"),
}


def _truncate(path):
    path.write_text(path.read_text().rsplit("\n", 2)[0] + "\n")
    return path.parent


def _garbage(path):
    path.write_text("this is not a dump\n")
    return path.parent if path.suffix == ".liggghts" else path


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_is_one_line_naming_the_file(tmp_path, case):
    write_post(tmp_path, [(0, [1, 2]), (10, [1, 2])])
    make, message = BAD[case]
    target = make(tmp_path)
    with pytest.raises(RunFileError, match=message) as err:
        open_run(target, dt=1e-5, sources=[LammpsSource(), FakeSource()])
    assert "\n" not in str(err.value)


def test_detect_asks_the_sources_after_the_known_kinds(tmp_path):
    path = write_fake(tmp_path / "one.fake", [[1, 0, 0, 0, 0.01]], time=0.0)
    assert detect(path, sources=[FakeSource()]) == "fake"
    with pytest.raises(RunFileError, match="is neither an HDF5 run file nor a LAMMPS/LIGGGHTS "
                                           r"text dump \(nor any other format flowpost reads"):
        detect(path, sources=[])
    # one file of a source's format is a series of its frames
    with open_run(path, sources=[FakeSource()]) as run:
        assert type(run) is SeriesRun and run.n_frames == 1


def test_analyse_a_series_of_a_fake_format(tmp_path):
    """The pipeline reopens the run by its open options (the frames' tasks): a fake source's
    series through it, each sphere's kinetic energy derived by hand."""
    from flowpost.analysis.pipeline import analyse

    src = FakeSource()
    cols = ("id", "x", "y", "z", "vx", "vy", "vz", "radius", "mass")
    for k in range(3):
        write_fake(tmp_path / f"s_{k}.fake", [[i, 0.01 * i + 0.1 * k, 0.01, 0.0, 2.0, 0, 0,
                                                0.004, 0.5] for i in range(1, 5)],
                   columns=cols, time=0.05 * k)
    with open_run(tmp_path, sources=[src]) as run:
        ds = analyse(run, workers=1, field_times=[], bin_width=0.005, evict_radius=0.02)
    # 4 spheres of 0.5 kg at vx = 2 m/s: 4 x 1/2 x 0.5 x 2^2 = 4 J
    np.testing.assert_allclose(ds.kinetic_x.values, 4.0, rtol=1e-12)
    np.testing.assert_allclose(ds.time.values, [0.0, 0.05, 0.1])


# -- the command line -----------------------------------------------------------------------------


def _cmd():
    return [FLOWPOST] if FLOWPOST else [sys.executable, "-m", "flowpost.cli"]


def _run(*args, cwd):
    args = [str(a) for a in args]
    return run_watched([*_cmd(), *args], cwd=cwd,
                       waiting_for=f"`flowpost {' '.join(args)}` to finish")


def test_info_on_a_folder_a_quoted_glob_and_the_shell_list(tmp_path):
    write_post(tmp_path, [(0, [1, 2]), (1000, [1, 2, 3]), (2000, [2, 3]), (20000, [3])])
    (tmp_path / "log.liggghts").write_text(LOG)
    listed = sorted(p.name for p in (tmp_path / "post").iterdir())
    for args in (["post/"], ["post/dump*.liggghts"], [f"post/{n}" for n in listed], ["."]):
        r = _run("info", *args, cwd=tmp_path)
        assert r.returncode == 0, (args, r.stderr)
        first = r.stdout.splitlines()[0]
        assert re.fullmatch(r"series      (post|.*/post): 4 files, dump0\.liggghts \.\. "
                            r"dump20000\.liggghts \([0-9.]+ KiB\); time from timestep x 1e-05 s "
                            r"\(timestep 1e-05 in \.\./log\.liggghts\)", first), (args, first)
        assert re.search(r"^frames\s+4 \(t = 0 \.\. 0\.2 s, every 0\.01 \.\. 0\.18 s \(intervals "
                         r"vary\); steps 0 \.\. 20000\)$", r.stdout, re.M), r.stdout
        assert re.search(r"^particles\s+3 \(", r.stdout, re.M), r.stdout
    bad = _run("info", "post/nothing*", cwd=tmp_path)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert bad.stderr.strip().splitlines() == [
        "flowpost info: error: post/nothing*: matches no file; expected a pattern of the "
        "series' files, e.g. 'post/dump*.liggghts'"]


def test_frame_interval_on_the_command_line(tmp_path):
    write_post(tmp_path, [(0, [1]), (10, [1])])
    r = _run("info", "post", "--frame-interval", "0.1", cwd=tmp_path)
    assert r.returncode == 2
    assert "give the time step, --dt S, not --frame-interval (time = step x dt)" in r.stderr
    help_text = " ".join(_run("info", "--help", cwd=tmp_path).stdout.split())
    assert "--frame-interval S" in help_text and "needed for a series whose files record neither "\
        "step nor time" in help_text


# -- the LIGGGHTS example of tests/data/other-codes/liggghts-post ---------------------------------


def test_the_liggghts_post_example_is_regenerated_exactly(tmp_path):
    spec = importlib.util.spec_from_file_location("make_post", CORPUS / "make_post.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main(tmp_path)
    made = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    assert made == sorted(p.relative_to(CORPUS) for p in CORPUS.rglob("*")
                          if p.is_file() and p.name != "make_post.py")
    for name in made:
        assert (tmp_path / name).read_bytes() == (CORPUS / name).read_bytes(), name


def test_the_liggghts_post_example(tmp_path):
    """LIGGGHTS writes post/dump<step>.liggghts every 500 steps, the first before any insertion
    (0 atoms); 8 spheres inserted by step 500, 4 more by 1000, 2 deleted by 2000 (ids 1, 2);
    r = 2 mm, 2500 kg/m^3, vx = 0.5 m/s; the log above post/ sets timestep ${dt}, 1e-5 s."""
    from flowpost.analysis.pipeline import analyse

    r = _run("info", "liggghts-post", cwd=CORPUS.parent)
    assert r.returncode == 0, r.stderr
    rows = {line[:12].strip(): line[12:] for line in r.stdout.splitlines() if line[:12].strip()}
    assert rows["series"].endswith("; time from timestep x 1e-05 s (timestep 1e-05 in "
                                   "../log.liggghts)")
    assert rows["series"].startswith("liggghts-post/post: 5 files, dump0.liggghts .. "
                                     "dump2000.liggghts")
    # every 500 steps x 1e-5 s = 0.005 s
    assert rows["frames"] == "5 (t = 0 .. 0.02 s, every 0.005 s; steps 0 .. 2000)"
    assert rows["empty"] == "1 frame with no particles (0); analyses skip it"
    # 12 x 2500 x 4/3 pi (0.002)^3 = 12 x 8.37758e-5 kg = 1.005e-3 kg
    assert rows["particles"] == "12 (total mass 0.001005 kg)"
    with open_run(CORPUS / "post") as run:
        np.testing.assert_array_equal(run.particles_per_frame, [0, 8, 12, 12, 10])
        np.testing.assert_array_equal(run.ids, np.arange(1, 13))
        # (segments of 7 mm, not a multiple of the lattice spacing of 5 mm)
        ds = analyse(run, workers=1, field_times=[], bin_width=0.007, evict_radius=0.01)
    # kinetic energy along x: n x 1/2 m 0.5^2, m = 2500 x 4/3 pi 0.002^3, n = 8, 12, 12, 10
    m = 2500 * 4 / 3 * np.pi * 0.002**3
    np.testing.assert_allclose(ds.kinetic_x.values[1:], np.array([8, 12, 12, 10]) * 0.125 * m,
                               rtol=1e-9)
    assert np.isnan(ds.kinetic_x.values[0])
    assert not list(CORPUS.rglob("*.fpindex.npz"))      # nothing written beside the example
