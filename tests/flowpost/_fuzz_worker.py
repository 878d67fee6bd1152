"""The reader subprocess of the fuzz tests: damaged files read one at a time under a hang guard.

A fuzz test writes damaged copies of a file and has a reader read each one. The reading runs in
a subprocess, so that a crash in C code (VTK, HDF5) ends the worker and not the test run, and
a hang is seen: :class:`ReaderWorker` sends one trial a line on the worker's stdin and waits
for the worker's answer line.

* The reading is the test file's own module-level function ``read(trial) -> dict``: ``trial``
  holds ``"k"``, ``"path"`` and the test's keywords; the dict returned holds ``"outcome"``
  (``"read"`` and what the test checks, or the test's own words) and is the answer. The worker
  loads the test file by its path and imports the ``preload`` modules first, so that no
  trial's time holds an import.
* A :class:`flowpost.io.RunFileError` is the outcome ``"error"`` (``"message"``: its text), any
  other exception ``"traceback"``; a worker that ends without answering gives ``"died"`` (with
  the end of its stderr) and is started again for the next trial.
* Every answer has ``"cpu_seconds"``: the CPU time (:func:`time.process_time`) the worker spent
  on that trial, which other work on the machine does not change. A read of these small files
  takes milliseconds of it; :data:`CPU_LIMIT_S` means a pathological loop.
* A trial never answered is a hang: after :data:`tests._progress.IDLE` seconds (15 minutes;
  ``FLOWPOST_TEST_IDLE_S`` sets another value) with no new line from the worker since the trial
  was sent, the guard stops the worker and fails the test with a message naming the file. No
  verdict depends on the machine's speed.

The worker itself is this module run as ``python -m tests.flowpost._fuzz_worker FILE FUNCTION
[PRELOAD ...]``.
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys
import tempfile

from tests._progress import IDLE, Watched

#: CPU seconds one read of a damaged file may take
CPU_LIMIT_S = 2.0

#: the start of the worker's answer lines (anything else a library prints on stdout is skipped)
ANSWER = "fuzz-answer "

ROOT = pathlib.Path(__file__).resolve().parents[2]


class ReaderWorker:
    """The reader subprocess of a fuzz test, started at the first trial.

    Parameters
    ----------
    read : function
        A module-level function of a test file, ``read(trial) -> dict`` (the module docstring).
    preload : sequence of str
        Modules the worker imports before its first trial.
    idle : float, s
        The hang guard's limit: how long the worker may go without answering a trial.

    Use it in a ``with`` block (or call :meth:`close`): the worker is stopped at its end.
    """

    def __init__(self, read, preload=(), idle: float = IDLE):
        self.file = pathlib.Path(read.__code__.co_filename).resolve()
        self.name = read.__name__
        self.preload = tuple(preload)
        self.idle = idle
        self.proc = None
        self.stderr = None
        self.answered = 0

    def start(self):
        self.stderr = tempfile.TemporaryFile("w+", encoding="utf-8", errors="replace")
        cmd = [sys.executable, "-m", "tests.flowpost._fuzz_worker", self.file, self.name,
               *self.preload]
        self.proc = Watched(cmd, idle=self.idle, stdin=subprocess.PIPE, stderr=self.stderr,
                            cwd=ROOT, env=dict(os.environ, PYTHONUNBUFFERED="1"))
        self.answered = 0

    def _answers(self) -> list[str]:
        # found anywhere in a line: a library may have left a line of its own unfinished
        return [line.split(ANSWER, 1)[1] for line in self.proc.lines() if ANSWER in line]

    def run(self, k: int, path, **fields) -> dict:
        """The answer to the trial ``{"k": k, "path": str(path), **fields}``."""
        if self.proc is None or self.proc.poll() is not None:
            self.close()
            self.start()
        try:
            self.proc.proc.stdin.write(json.dumps({"k": k, "path": str(path), **fields}) + "\n")
            self.proc.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            pass                                  # it has died: wait_until sees it end
        self.proc.note_progress()
        n = self.answered
        if not self.proc.wait_until(lambda: len(self._answers()) > n,
                                    f"the reader's answer on {path}"):
            self.stderr.seek(0)
            message = self.stderr.read()[-2000:]
            self.close()
            return {"k": k, "outcome": "died", "message": message}
        self.answered += 1
        answer = json.loads(self._answers()[n])
        assert answer["k"] == k, (answer, k)        # one answer a trial, in order
        return answer

    def close(self):
        if self.proc is not None:
            self.proc.close()
            self.proc = None
        if self.stderr is not None:
            self.stderr.close()
            self.stderr = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def faults(r: dict, names) -> list[tuple[str, str]]:
    """What every fuzz test refuses in an answer ``r``, as (fault, detail) pairs: a worker that
    died, a traceback, an error whose message is not one line naming one of ``names`` (the
    damaged file, or a file it refers to), more than :data:`CPU_LIMIT_S` of CPU time."""
    out = []
    if r["outcome"] in ("died", "traceback"):
        return [(r["outcome"], r.get("message", "")[-400:])]
    if r["outcome"] == "error":
        message = r["message"]
        if "\n" in message or not any(str(name) in message for name in names):
            out.append(("the message is not one line naming the file", message))
    if r["cpu_seconds"] > CPU_LIMIT_S:
        out.append((f"took {r['cpu_seconds']:.2f} s of CPU", r["outcome"]))
    return out


def _serve(file: str, name: str, preload) -> None:
    """The worker: one trial a line on stdin, one answer line on stdout."""
    import importlib
    import importlib.util
    import time
    import traceback

    from flowpost.io import RunFileError

    for module in preload:
        importlib.import_module(module)
    spec = importlib.util.spec_from_file_location("_fuzz_trials", file)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    read = getattr(module, name)
    for line in sys.stdin:
        trial = json.loads(line)
        t0 = time.process_time()
        out = {"k": trial["k"]}
        try:
            out.update(read(trial))
        except RunFileError as exc:
            out.update(outcome="error", message=str(exc))
        except Exception:
            out.update(outcome="traceback", message=traceback.format_exc())
        out["cpu_seconds"] = time.process_time() - t0
        print(ANSWER + json.dumps(out), flush=True)


if __name__ == "__main__":
    _serve(sys.argv[1], sys.argv[2], sys.argv[3:])


def line_edit(lines, rng, garbage, sep=None, keep_one=False, cut=False) -> str:
    """A text file's ``lines`` with one random edit, for the readers' fuzz tests: a line
    deleted, duplicated, replaced by ``garbage``, one of its values (split by ``sep``, default
    whitespace) replaced or added or removed (``keep_one``: never the last value), two lines
    swapped, or (``cut``) the file cut inside a line."""
    lines = list(lines)
    op = rng.integers(7 if cut else 6)
    at = int(rng.integers(len(lines)))
    join = " " if sep is None else sep
    if op == 0:
        del lines[at]
    elif op == 1:
        lines.insert(at, lines[int(rng.integers(len(lines)))])
    elif op == 2:
        lines[at] = str(rng.choice(garbage))
    elif op == 3:                           # one value replaced
        words = lines[at].split(sep) or [""]
        words[int(rng.integers(len(words)))] = str(rng.choice(garbage))
        lines[at] = join.join(words)
    elif op == 4:                           # one value added or removed
        words = lines[at].split(sep)
        if len(words) > int(keep_one) and rng.random() < 0.5:
            del words[int(rng.integers(len(words)))]
        else:
            words.insert(int(rng.integers(len(words) + 1)), "0.5")
        lines[at] = join.join(words)
    elif op == 5:                           # two lines swapped
        other = int(rng.integers(len(lines)))
        lines[at], lines[other] = lines[other], lines[at]
    else:                                   # the file cut inside a line
        text = "\n".join(lines)
        return text[: int(rng.integers(len(text)))]
    return "\n".join(lines) + "\n"
