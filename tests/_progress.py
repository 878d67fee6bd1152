"""Hang guards for the tests: they watch progress, never the clock.

No test's verdict may depend on how fast the machine is (a laptop on battery, a shared node, CI
beside other work): a test never bounds how long a step takes. What it bounds is how long
*nothing happens*. :func:`run_watched` and :class:`Watched` run a command, read its stdout and
stderr line by line as they come (so that a full pipe never blocks it) and stop it only when it
has printed no new line, and changed none of the files or folders it is told to ``watch``, for
``idle`` seconds; :func:`wait_until` polls a condition under the same rule. The AssertionError
then names the command, what the test was waiting for, what counted as progress and the last
lines the command printed.

A guard must outlast the longest stretch in which a healthy command shows nothing. In this
suite that is Numba compiling the engine's kernels with a cold cache before the first frame
(about two minutes of one quiet core, bench/README.md "Compile time"; several times that on a
loaded machine), so :data:`IDLE` is 15 minutes. ``FLOWPOST_TEST_IDLE_S`` sets another value (a
very slow machine, or a quick look for a hang).
"""

from __future__ import annotations

import collections
import contextlib
import os
import pathlib
import shlex
import signal
import subprocess
import threading
import time

__all__ = ["IDLE", "Watched", "run_watched", "wait_until"]

#: seconds without progress after which a guard gives up (see the module docstring)
IDLE = float(os.environ.get("FLOWPOST_TEST_IDLE_S", "900"))

#: lines of the command's output quoted in the message of a stalled command
TAIL = 20

#: seconds between two looks at the watched files
FILE_POLL = 0.5

#: after the command has ended, how long its pipes may stay silent before the test stops
#: reading them (a child that outlives the command, e.g. a Dask worker, may hold them open);
#: everything the command itself wrote has been read by then
LINGER = 10.0


def _snapshot(paths) -> tuple:
    """(size, mtime) of every watched file, and of every file under a watched folder."""
    out = []
    for p in paths:
        if p.is_dir():
            for root, _dirs, files in os.walk(p):
                for name in sorted(files):
                    f = os.path.join(root, name)
                    with contextlib.suppress(OSError):   # removed between walk and stat
                        st = os.stat(f)
                        out.append((f, st.st_size, st.st_mtime_ns))
        else:
            try:
                st = p.stat()
                out.append((str(p), st.st_size, st.st_mtime_ns))
            except OSError:
                out.append((str(p), None, None))
    return tuple(out)


class _Files:
    """The watched paths and when they last changed."""

    def __init__(self, watch):
        self.paths = [pathlib.Path(p) for p in watch]
        self.seen = _snapshot(self.paths)
        self.changed = time.monotonic()
        self.looked = self.changed

    def last_change(self) -> float:
        now = time.monotonic()
        if self.paths and now - self.looked >= FILE_POLL:
            self.looked = now
            snap = _snapshot(self.paths)
            if snap != self.seen:
                self.seen, self.changed = snap, now
        return self.changed

    def describe(self) -> str:
        return " or ".join(f"a change in {p}" for p in self.paths)


def _stalled(what: str, idle: float, waiting_for: str, progress: str, tail) -> str:
    lines = "\n".join(f"    {line}" for line in tail) if tail else "    (nothing)"
    return (f"{what} made no progress for {idle:.0f} s while the test waited for {waiting_for} "
            f"(progress: {progress}); it was stopped. Its last lines:\n{lines}")


class Watched:
    """A command started at once, its stdout and stderr read line by line in two threads.

    Parameters
    ----------
    cmd : sequence of str or path-like
        The command.
    watch : sequence of path-like
        Files or folders whose change (a file's size or modification time; a file added to or
        removed from a folder) counts as progress, besides a new line of output.
    idle : float, s
        How long without progress before :meth:`wait` or :meth:`wait_until` stops the command
        and fails the test.
    input : str, optional
        Written to the command's stdin, which is then closed (default: no stdin at all).
    **popen
        Given to :class:`subprocess.Popen` (``env``, ``cwd``, ``stdin``, ...). ``stdout`` or
        ``stderr`` given here go where they say and are not read. ``start_new_session`` is
        True unless given: the command and every process it starts form one group, which
        :meth:`kill` and the end of a ``with`` block stop together.

    Use it in a ``with`` block: what is still running at its end is killed.
    """

    def __init__(self, cmd, *, watch=(), idle: float = IDLE, input: str | None = None,
                 **popen):
        self.args = [str(c) for c in cmd]
        self.idle = float(idle)
        self.files = _Files(watch)
        self._lines = {"stdout": [], "stderr": []}
        self._tail = collections.deque(maxlen=TAIL)
        self._lock = threading.Lock()
        self._new_line = threading.Condition(self._lock)
        self._last_line = time.monotonic()
        read = [name for name in ("stdout", "stderr") if name not in popen]
        for name in read:
            popen[name] = subprocess.PIPE
        if input is not None:
            popen["stdin"] = subprocess.PIPE
        popen.setdefault("stdin", subprocess.DEVNULL)
        self.own_group = popen.setdefault("start_new_session", True)
        self.proc = subprocess.Popen(self.args, text=True, encoding="utf-8", errors="replace",
                                     bufsize=1, **popen)
        self.pid = self.proc.pid
        self._readers = [threading.Thread(target=self._read, args=(name, getattr(self.proc, name)),
                                          daemon=True) for name in read]
        if input is not None:
            self._readers.append(threading.Thread(target=self._feed, args=(input,), daemon=True))
        for t in self._readers:
            t.start()

    # -- output ---------------------------------------------------------------------------------

    def _read(self, name, pipe):
        with contextlib.suppress(ValueError, OSError):   # closed under it by kill()
            for line in pipe:
                with self._lock:
                    self._lines[name].append(line)
                    self._tail.append(f"{name}: {line.rstrip()}")
                    self._last_line = time.monotonic()
                    self._new_line.notify_all()

    def _feed(self, text):
        with contextlib.suppress(BrokenPipeError, OSError, ValueError):
            self.proc.stdin.write(text)
            self.proc.stdin.close()

    @property
    def stdout(self) -> str:
        """Everything read from stdout so far."""
        with self._lock:
            return "".join(self._lines["stdout"])

    @property
    def stderr(self) -> str:
        """Everything read from stderr so far."""
        with self._lock:
            return "".join(self._lines["stderr"])

    def lines(self, name: str = "stdout") -> list[str]:
        """The lines read so far from ``name`` (``"stdout"`` or ``"stderr"``), without their ends."""
        with self._lock:
            return [line.rstrip("\n") for line in self._lines[name]]

    # -- progress -------------------------------------------------------------------------------

    def last_progress(self) -> float:
        """The :func:`time.monotonic` of the last new line or change of a watched path."""
        changed = self.files.last_change()
        with self._lock:
            return max(self._last_line, changed)

    def note_progress(self) -> None:
        """Count now as progress: the test has just given the command new work (a request on
        its stdin), so that the guard's :attr:`idle` seconds run from the request, not from
        the command's last answer."""
        with self._lock:
            self._last_line = max(self._last_line, time.monotonic())

    def _progress_text(self) -> str:
        what = "a new line on its stdout or stderr"
        return f"{what} or {self.files.describe()}" if self.files.paths else what

    def _check(self, waiting_for: str) -> None:
        quiet = time.monotonic() - self.last_progress()
        if quiet > self.idle:
            self.kill()
            with self._lock:
                tail = list(self._tail)
            raise AssertionError(_stalled(f"`{shlex.join(self.args)}`", quiet, waiting_for,
                                          self._progress_text(), tail))

    # -- waiting --------------------------------------------------------------------------------

    def poll(self):
        return self.proc.poll()

    @property
    def returncode(self):
        return self.proc.returncode

    def wait(self, waiting_for: str | None = None) -> int:
        """Wait for the command to end, however long it takes while it shows progress; returns
        its exit status. AssertionError (the command stopped) after :attr:`idle` seconds
        without progress."""
        waiting_for = waiting_for or f"`{shlex.join(self.args)}` to finish"
        while True:
            try:
                rc = self.proc.wait(timeout=0.2)
                break
            except subprocess.TimeoutExpired:
                self._check(waiting_for)
        self._drain()
        return rc

    def wait_until(self, ready, waiting_for: str) -> bool:
        """Poll ``ready()`` while the command runs; True as soon as it holds, False when the
        command ended first (``ready()`` is asked once more after the end). AssertionError
        (the command stopped) after :attr:`idle` seconds without progress."""
        while True:
            if ready():
                return True
            if self.proc.poll() is not None:
                self._drain()
                return bool(ready())
            self._check(waiting_for)
            with self._new_line:          # wakes at once on a new line of output
                self._new_line.wait(0.05)

    def _drain(self) -> None:
        """Let the readers take what the ended command wrote; stop waiting for them once the
        pipes stay silent for :data:`LINGER` s (a child of the command may still hold them)."""
        start = time.monotonic()
        readers = [t for t in self._readers if t.is_alive()]
        while readers:
            readers[0].join(0.1)
            readers = [t for t in readers if t.is_alive()]
            with self._lock:
                silent = time.monotonic() - max(self._last_line, start)
            if silent > LINGER:
                break

    def result(self) -> subprocess.CompletedProcess:
        """The ended command as :func:`subprocess.run` gives it."""
        return subprocess.CompletedProcess(self.args, self.proc.returncode, self.stdout,
                                           self.stderr)

    # -- stopping -------------------------------------------------------------------------------

    def send_signal(self, sig) -> None:
        """Send ``sig`` to the command (its process alone, not its group)."""
        if self.proc.poll() is None:
            os.kill(self.proc.pid, sig)

    def kill(self) -> None:
        """SIGKILL to the command and, when it has its own session, to every process of it."""
        if self.own_group:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(self.proc.pid, signal.SIGKILL)
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()

    def close(self) -> None:
        """Kill what is left of the command, and let the readers end."""
        self.kill()
        self._drain()
        for name in ("stdin", "stdout", "stderr"):
            pipe = getattr(self.proc, name)
            if pipe is not None:
                with contextlib.suppress(OSError, ValueError):
                    pipe.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def run_watched(cmd, *, idle: float = IDLE, watch=(), waiting_for: str | None = None,
                check: bool = False, input: str | None = None,
                **popen) -> subprocess.CompletedProcess:
    """Run ``cmd`` to its end like ``subprocess.run(cmd, capture_output=True, text=True)``,
    with a hang guard instead of a time limit.

    The command may take as long as it needs while it shows progress: a new line on its stdout
    or stderr, or a change in one of the ``watch`` paths (see :class:`Watched`). After ``idle``
    seconds without any, it is stopped (with the processes it started) and the test fails with
    an AssertionError naming the command, ``waiting_for`` (what the test was waiting for) and
    the command's last lines. ``check`` raises :class:`subprocess.CalledProcessError` on a
    non-zero exit status, as :func:`subprocess.run` does. Other keywords go to
    :class:`subprocess.Popen`.
    """
    with Watched(cmd, watch=watch, idle=idle, input=input, **popen) as w:
        w.wait(waiting_for)
        res = w.result()
    if check:
        res.check_returncode()
    return res


def wait_until(ready, *, waiting_for: str, idle: float = IDLE, watch=(),
               poll: float = 0.1) -> None:
    """Poll ``ready()`` until it holds.

    Progress is a change in one of the ``watch`` paths (files or folders); without any for
    ``idle`` seconds the test fails with an AssertionError naming ``waiting_for``. With nothing
    to watch, ``idle`` bounds the whole wait: give it to a wait for something that takes well
    under a second on any machine (a process to exit after SIGKILL), where minutes can only
    mean a hang.
    """
    files = _Files(watch)
    while not ready():
        quiet = time.monotonic() - files.last_change()
        if quiet > idle:
            progress = files.describe() if files.paths else "none to watch"
            raise AssertionError(f"no progress for {quiet:.0f} s while the test waited for "
                                 f"{waiting_for} (progress: {progress})")
        time.sleep(poll)
