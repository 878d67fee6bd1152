"""Damaged files: seeded random corruption, truncation and line edits, each read in a subprocess
with a time limit. Every outcome must be a clean read or a RunFileError naming the file, within
2 s: never a hang, a traceback, or frames of zeros.

The default run (a few hundred trials) takes well under a minute; set ``FLOWPOST_FUZZ_SCALE=10``
(or any factor) for more trials, and ``FLOWPOST_FUZZ_SEED`` to explore other seeds.
"""

import json
import os
import select
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

from flowpost.data import make_run_file

SCALE = float(os.environ.get("FLOWPOST_FUZZ_SCALE", "1"))
SEED = int(os.environ.get("FLOWPOST_FUZZ_SEED", "2012"))
TRIAL_LIMIT_S = 2.0          # what the issue asks of every read
KILL_AFTER_S = 20.0          # a trial still running then is a hang (slack for a loaded machine)

# Reads one trial per stdin line ({"path", "options"}), prints one JSON result per line.
_WORKER = r"""
import json, sys, time, traceback
import numpy as np
from flowpost.io import RunFileError, open_run
import flowpost.io.readers.h5md, flowpost.io.readers.lammps, pandas, xarray  # not the trial

for line in sys.stdin:
    trial = json.loads(line)
    t0 = time.perf_counter()
    out = {"k": trial["k"]}
    try:
        with open_run(trial["path"], **trial["options"]) as run:
            zero_frames = []
            frames = 0
            for i in range(run.n_frames):
                fr = run.frame(i)
                pos = fr.position if fr.present is None else fr.position[fr.present]
                if pos.size and not np.any(pos):
                    zero_frames.append(i)
                frames += 1
            _ = run.energy
            out.update(outcome="read", n_frames=run.n_frames, n_particles=run.n_particles,
                       zero_frames=zero_frames)
    except RunFileError as exc:
        out.update(outcome="error", message=str(exc))
    except Exception:
        out.update(outcome="traceback", message=traceback.format_exc())
    out["seconds"] = time.perf_counter() - t0
    print(json.dumps(out), flush=True)
"""


class Worker:
    """A reader subprocess fed one trial at a time; killed and replaced when a trial hangs."""

    def __init__(self):
        self.proc = None

    def start(self):
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen([sys.executable, "-c", _WORKER], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                                     env=env)

    def run(self, k, path, options):
        if self.proc is None or self.proc.poll() is not None:
            self.start()
        self.proc.stdin.write(json.dumps({"k": k, "path": str(path), "options": options}) + "\n")
        self.proc.stdin.flush()
        deadline = time.monotonic() + KILL_AFTER_S
        while True:
            left = deadline - time.monotonic()
            ready, _, _ = select.select([self.proc.stdout], [], [], max(left, 0))
            if ready:
                line = self.proc.stdout.readline()
                if not line:   # the worker died (a crash in C code)
                    self.proc = None
                    return {"k": k, "outcome": "died"}
                return json.loads(line)
            if left <= 0:
                self.close()
                return {"k": k, "outcome": "hang"}

    def close(self):
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()
            self.proc.stdin.close()
            self.proc.stdout.close()
            self.proc = None


@pytest.fixture(scope="module")
def worker():
    w = Worker()
    yield w
    w.close()


def _check(results, paths, original_frames):
    """Every outcome a clean read (no frame of zeros, no frame that was never there) or a
    one-line RunFileError naming the file, each within TRIAL_LIMIT_S."""
    bad = []
    for r in results:
        path = str(paths[r["k"]])
        if r["outcome"] in ("hang", "died", "traceback"):
            bad.append((path, r["outcome"], r.get("message", path)[-400:]))
        elif r["outcome"] == "error":
            if path not in r["message"] or "\n" in r["message"]:
                bad.append((path, "message does not name the file on one line", r["message"]))
        else:
            if r["zero_frames"]:
                bad.append((path, "frames of zeros", r["zero_frames"]))
            if r["n_frames"] > original_frames:
                bad.append((path, "more frames than written", r["n_frames"]))
        if r["outcome"] in ("read", "error") and r["seconds"] > TRIAL_LIMIT_S:
            bad.append((path, f"took {r['seconds']:.2f} s", r["outcome"]))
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
        results.append(worker.run(k, path, {}))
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
        results.append(worker.run(k, path, {}))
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


def _edit(lines, rng):
    lines = list(lines)
    op = rng.integers(7)
    at = int(rng.integers(len(lines)))
    if op == 0:
        del lines[at]
    elif op == 1:
        lines.insert(at, lines[int(rng.integers(len(lines)))])
    elif op == 2:
        lines[at] = str(rng.choice(_GARBAGE))
    elif op == 3:                       # one token replaced
        words = lines[at].split() or [""]
        words[int(rng.integers(len(words)))] = str(rng.choice(_GARBAGE))
        lines[at] = " ".join(words)
    elif op == 4:                       # one token added or removed
        words = lines[at].split()
        if words and rng.random() < 0.5:
            del words[int(rng.integers(len(words)))]
        else:
            words.insert(int(rng.integers(len(words) + 1)), "0.5")
        lines[at] = " ".join(words)
    elif op == 5:                       # two lines swapped
        other = int(rng.integers(len(lines)))
        lines[at], lines[other] = lines[other], lines[at]
    else:                               # the file cut inside a line
        text = "\n".join(lines)
        return text[: int(rng.integers(len(text)))]
    return "\n".join(lines) + "\n"


def test_random_line_edits_of_a_dump(tmp_path, worker):
    rng = np.random.default_rng(SEED + 2)
    base = _dump_lines(rng)
    paths, results = [], []
    for k in range(_n(150)):
        path = tmp_path / f"edit{k:04d}" / "flow.dump"
        path.parent.mkdir()
        path.write_text(_edit(base, rng))
        paths.append(path)
        results.append(worker.run(k, path, {"dt": 1e-5}))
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
    on stderr naming the file, no traceback, well within the time limit."""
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
        t0 = time.monotonic()
        r = subprocess.run([*cmd, "info", str(path)], capture_output=True, text=True,
                           timeout=KILL_AFTER_S)
        assert time.monotonic() - t0 < KILL_AFTER_S
        assert r.returncode in (0, 2), (path, r.returncode, r.stderr)
        assert "Traceback" not in r.stderr
        if r.returncode == 2:
            lines = r.stderr.strip().splitlines()
            assert len(lines) == 1 and str(path) in lines[0], r.stderr
