"""Damaged files: seeded random corruption, truncation and line edits, each read in a subprocess
under a hang guard. Every outcome must be a clean read or a RunFileError naming the file, within
2 s of CPU time: never a hang, a traceback, or frames of zeros.

The reader runs in a subprocess, tests/flowpost/_fuzz_worker.py (the other readers' fuzz tests
use it too; the last tests here check it). The time a read may take is CPU time
(:func:`time.process_time` in the worker), which other work on the machine does not change; a
read of these few-kilobyte files takes milliseconds, so 2 s of it means a pathological loop. A
read that never answers is a hang: the guard (tests/_progress.py) fails the test naming the
file, after minutes without an answer.

The default run (a few hundred trials) takes well under a minute; set ``FLOWPOST_FUZZ_SCALE=10``
(or any factor) for more trials, and ``FLOWPOST_FUZZ_SEED`` to explore other seeds.
"""

import os
import shutil
import sys
import time

import numpy as np
import pytest

from flowpost.data import make_run_file
from flowpost.io import RunFileError, open_run
from tests._progress import run_watched
from tests.flowpost._fuzz_worker import ReaderWorker, faults, line_edit

SCALE = float(os.environ.get("FLOWPOST_FUZZ_SCALE", "1"))
SEED = int(os.environ.get("FLOWPOST_FUZZ_SEED", "2012"))


def read_run(trial):
    """The worker's reading of one damaged file (tests/flowpost/_fuzz_worker.py): every frame
    and the energy, and which frames are all zeros."""
    with open_run(trial["path"], **trial["options"]) as run:
        zero_frames = []
        for i in range(run.n_frames):
            fr = run.frame(i)
            pos = fr.position if fr.present is None else fr.position[fr.present]
            if pos.size and not np.any(pos):
                zero_frames.append(i)
        _ = run.energy
        return dict(outcome="read", n_frames=run.n_frames, n_particles=run.n_particles,
                    zero_frames=zero_frames)


@pytest.fixture(scope="module")
def worker():
    with ReaderWorker(read_run, preload=("flowpost.io.readers.h5md", "flowpost.io.readers.lammps",
                                         "pandas", "xarray")) as w:
        yield w


def _check(results, paths, original_frames):
    """Every outcome a clean read (no frame of zeros, no frame that was never there) or a
    one-line RunFileError naming the file, each within CPU_LIMIT_S of CPU time."""
    bad = []
    for r in results:
        path = str(paths[r["k"]])
        bad += [(path, *fault) for fault in faults(r, [path])]
        if r["outcome"] == "read":
            if r["zero_frames"]:
                bad.append((path, "frames of zeros", r["zero_frames"]))
            if r["n_frames"] > original_frames:
                bad.append((path, "more frames than written", r["n_frames"]))
    kinds = sorted({b[1] + ": " + str(b[2])[-160:] for b in bad})
    assert not bad, f"{len(bad)} of {len(results)} trials failed: {kinds[:6]}"


def _n(default):
    return max(1, int(round(default * SCALE)))


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    path = tmp_path_factory.mktemp("fuzz") / "run.h5"
    make_run_file(path, n_frames=4, n_particles=12, seed=3)
    return path


def test_random_byte_corruption_of_a_run_file(tmp_path, worker, original):
    rng = np.random.default_rng(SEED)
    data = original.read_bytes()
    paths, results = [], []
    for k in range(_n(200)):
        damaged = bytearray(data)
        n_bytes = int(rng.integers(1, 9))
        # half the trials hit the first 4 KiB (superblock, root group and most object headers),
        # where damage matters most; the others anywhere
        span = min(4096, len(data)) if k % 2 else len(data)
        for at in rng.integers(0, span, n_bytes):
            damaged[at] = int(rng.integers(256))
        path = tmp_path / f"corrupt{k:04d}.h5"
        path.write_bytes(bytes(damaged))
        paths.append(path)
        results.append(worker.run(k, path, options={}))
    _check(results, paths, 4)
    # the trial is a real test: some damage is found, and some damage is harmless
    outcomes = {r["outcome"] for r in results}
    assert outcomes == {"read", "error"}, outcomes


def test_truncation_at_random_lengths(tmp_path, worker, original):
    rng = np.random.default_rng(SEED + 1)
    data = original.read_bytes()
    lengths = sorted(set(rng.integers(0, len(data), _n(60)).tolist()) | {0, 7, 100, len(data) - 1})
    paths, results = [], []
    for k, n in enumerate(lengths):
        path = tmp_path / f"cut{k:04d}.h5"
        path.write_bytes(data[:n])
        paths.append(path)
        results.append(worker.run(k, path, options={}))
    _check(results, paths, 4)
    # a truncated HDF5 file is never read: it is cut short of its recorded end
    for n, r in zip(lengths, results, strict=True):
        assert r["outcome"] == "error", (n, r)
        if n >= 64:
            assert "truncated" in r["message"], r["message"]


def _dump_lines(rng):
    """A small valid LIGGGHTS-style dump, as lines: 3 frames of 6 atoms."""
    lines = []
    for k, step in enumerate((0, 1000, 2000)):
        lines += ["ITEM: TIMESTEP", str(step), "ITEM: NUMBER OF ATOMS", "6",
                  "ITEM: BOX BOUNDS ff ff ff", "-1 1", "-1 1", "0 1",
                  "ITEM: ATOMS id type x y z vx vy vz radius mass"]
        for i in rng.permutation(6):
            x, y, z = 0.1 * i + 0.01 * k, 0.05 + 0.02 * i, 0.01 * (i % 3)
            lines.append(f"{i + 1} 1 {x:.6g} {y:.6g} {z:.6g} 0.1 0 0 0.005 0.001")
    return lines


_GARBAGE = ["", "nan", "1e999", "-", "abc", "ITEM:", "ITEM: ATOMS id x", "3.5.1", "0x10", "  ",
            "ITEM: TIMESTEP", "1 2", "\t", "1,5"]


def test_random_line_edits_of_a_dump(tmp_path, worker):
    rng = np.random.default_rng(SEED + 2)
    base = _dump_lines(rng)
    paths, results = [], []
    for k in range(_n(150)):
        path = tmp_path / f"edit{k:04d}" / "flow.dump"
        path.parent.mkdir()
        path.write_text(line_edit(base, rng, _GARBAGE, cut=True))
        paths.append(path)
        results.append(worker.run(k, path, options={"dt": 1e-5}))
    _check(results, paths, 3)
    outcomes = {r["outcome"] for r in results}
    assert outcomes == {"read", "error"}, outcomes
    # an error in a dump names the line (a file that no longer looks like a dump cannot)
    for r, path in zip(results, paths, strict=True):
        if r["outcome"] == "error":
            text = r["message"].replace(str(path), "")
            assert text.startswith(" at line ") or "is neither" in text, r["message"]


def test_damaged_files_through_the_command_line(tmp_path, original):
    """A real `flowpost info` process on a few damaged copies: exit 0 or 2 (bad input), one line
    on stderr naming the file, no traceback, no hang."""
    flowpost = shutil.which("flowpost")
    cmd = [flowpost] if flowpost else [sys.executable, "-m", "flowpost.cli"]
    rng = np.random.default_rng(SEED + 3)
    data = original.read_bytes()
    for k in range(_n(8)):
        damaged = bytearray(data)
        if k % 2:
            damaged = damaged[: int(rng.integers(len(data)))]
        else:
            for at in rng.integers(0, 4096, 6):
                damaged[at] = int(rng.integers(256))
        path = tmp_path / f"cli{k}.h5"
        path.write_bytes(bytes(damaged))
        r = run_watched([*cmd, "info", str(path)], waiting_for=f"`flowpost info` on {path}")
        assert r.returncode in (0, 2), (path, r.returncode, r.stderr)
        assert "Traceback" not in r.stderr
        if r.returncode == 2:
            lines = r.stderr.strip().splitlines()
            assert len(lines) == 1 and str(path) in lines[0], r.stderr


# -- the worker itself (tests/flowpost/_fuzz_worker.py) -------------------------------------------


def act(trial):
    """A reading function that does what the trial says: the outcomes a real reader can have."""
    if trial["do"] == "spin":                  # a loop of trial["cpu_s"] CPU seconds
        t0 = time.process_time()
        while time.process_time() - t0 < trial["cpu_s"]:
            pass
    elif trial["do"] == "exit":                # a crash in C code, as the worker sees it
        print(f"dying on {trial['path']}", file=sys.stderr, flush=True)
        os._exit(3)
    elif trial["do"] == "refuse":
        raise RunFileError(trial["path"], "line 2", "is bad; expected good")
    elif trial["do"] == "raise":
        return 1 / 0
    elif trial["do"] == "sleep":               # never answers
        time.sleep(3600)
    print("a library's chatter on stdout", flush=True)
    return {"outcome": "read", "path_seen": trial["path"]}


def test_the_worker_answers_each_outcome_and_starts_again_after_a_crash():
    with ReaderWorker(act) as w:
        r = w.run(0, "a.dat", do="spin", cpu_s=0.3)
        assert (r["k"], r["outcome"], r["path_seen"]) == (0, "read", "a.dat")
        assert r["cpu_seconds"] >= 0.3                       # what it spent, in CPU time
        assert faults(r, ["a.dat"]) == []
        assert [f for f, _ in faults(dict(r, cpu_seconds=2.5), ["a.dat"])] == [
            "took 2.50 s of CPU"]
        r = w.run(1, "b.dat", do="exit")
        assert r["outcome"] == "died" and "dying on b.dat" in r["message"], r
        assert faults(r, ["b.dat"])[0][0] == "died"
        r = w.run(2, "c.dat", do="refuse")                   # a new worker
        assert (r["k"], r["outcome"]) == (2, "error")
        assert r["message"] == "c.dat at line 2: is bad; expected good"
        assert faults(r, ["c.dat"]) == []
        assert faults(r, ["other.dat"])[0][0] == "the message is not one line naming the file"
        r = w.run(3, "d.dat", do="raise")
        assert r["outcome"] == "traceback" and "ZeroDivisionError" in r["message"]
        assert faults(r, ["d.dat"])[0][0] == "traceback"
        assert w.run(4, "e.dat", do="nothing")["path_seen"] == "e.dat"


def test_a_trial_never_answered_fails_the_test_naming_the_file():
    with ReaderWorker(act) as w:
        assert w.run(0, "a.dat", do="nothing")["outcome"] == "read"   # started, default guard
        w.proc.idle = 1.5                            # then a sleep of an hour: quiet for sure
        with pytest.raises(AssertionError) as err:
            w.run(1, "stuck.dat", do="sleep")
        assert "the reader's answer on stuck.dat" in str(err.value)
        assert w.proc.poll() is not None                     # the guard stopped the worker
