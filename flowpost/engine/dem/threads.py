"""How many threads the engine's parallel kernels use (Numba's thread count).

The default is every CPU the process may run on (:func:`flowpost.core.cpus.available_cpus`), or
``NUMBA_NUM_THREADS`` when the environment sets it, as NumPy, Numba and OpenMP programs count
them. ``flowpost simulate``, ``flowpost demo`` and the runs of a sweep set it through
:func:`set_threads`; ``--threads`` overrides it.

The parallel kernels synchronise their threads twice per step (the forces, then the reduction
and the integration): beside other jobs that keep the cores busy, every synchronisation waits for
a time slice, and two threads can run much slower than one. So the default is *adaptive*
(:class:`ThreadGovernor`): the engine times its own steps, runs on one thread while that is
faster and goes back to every thread when the machine is free again. The engine gives the same
numbers to the last bit on any thread count, so the switches change no result. An explicit
``--threads N`` (``set_threads(N)``) fixes the count.
"""

from __future__ import annotations

import collections
import os
import statistics

from flowpost.core.cpus import available_cpus

__all__ = ["ThreadGovernor", "default_threads", "governor", "set_threads"]


def default_threads() -> int:
    """``NUMBA_NUM_THREADS`` where the environment sets it, else :func:`available_cpus`.

    Examples
    --------
    >>> 1 <= default_threads()
    True
    """
    env = os.environ.get("NUMBA_NUM_THREADS", "").strip()
    if env:
        try:
            return max(1, int(env))
        except ValueError:
            pass     # Numba itself refuses a bad value when it starts
    return available_cpus()


def set_threads(threads: int | None = None, adaptive: bool | None = None) -> int:
    """Set Numba's thread count and return it: ``threads`` (``None``: :func:`default_threads`),
    at most Numba's ``NUMBA_NUM_THREADS``.

    ``adaptive`` (default: ``threads is None``) lets the engine's steps choose between one
    thread and that many as they go (:class:`ThreadGovernor`, :func:`governor`); an explicit
    thread count fixes it.

    Raises
    ------
    ValueError
        ``threads`` below 1.
    """
    import numba

    n = default_threads() if threads is None else int(threads)
    if n < 1:
        raise ValueError(f"--threads is {n}; expected at least 1")
    n = min(n, numba.config.NUMBA_NUM_THREADS)
    numba.set_num_threads(n)
    global _GOVERNOR
    adaptive = threads is None if adaptive is None else bool(adaptive)
    _GOVERNOR = ThreadGovernor(n) if adaptive and n > 1 else None
    return n


_GOVERNOR = None


def governor():
    """The process's :class:`ThreadGovernor`, or ``None`` when the thread count is fixed (an
    explicit ``set_threads(N)``, one CPU, or :func:`set_threads` never called: a library user
    who drives :class:`flowpost.engine.dem.system.System` directly keeps Numba's own count)."""
    return _GOVERNOR


class ThreadGovernor:
    """Chooses, chunk by chunk of steps, between one thread and ``threads``, from the wall time
    per step each has just taken.

    Two threads beat one on a quiet machine (about 1.7x on two cores); beside other busy
    processes their two synchronisations per step each wait for a time slice and they can be
    several times slower than one. The governor runs the count measured faster and, now and
    then, one chunk of the other to see whether the machine has changed (the first time right
    after its first measured chunk, so that a run started beside other work soon finds one
    thread faster): after a probe that
    confirms the choice the next one comes twice as late (up to every ``probe_max`` chunks), so
    that on a steady machine probing costs little; a probe that wins switches the count and
    probing starts again every ``probe_min`` chunks. A chunk whose time per step jumps by more
    than ``jump`` over its count's pace (the load changed) brings the next probe forward.

    Beside busy processes the time of a chunk scatters by a third from one chunk to the next
    for the same work, and a short probe can win by chance; a wrong switch then costs the
    chunks until the next probe on the slower count. So a count's pace is the median of its
    last three chunks (``paces``), a probe wins only when it is faster than that by the factor
    ``margin``, and the first whole chunk after a switch confirms it: if it is slower than the
    pace of the count it left, the governor goes back at once.

    The counts only change which thread does which pair's work: every number of the run is the
    same (``tests/engine/test_thread_count.py``).

    Parameters
    ----------
    threads : int
        The most threads (at least 2).
    chunk_s : float, s
        Wall time a chunk of steps aims at: long enough that timing noise and a switch's cost
        are small beside it, short enough to follow the load.
    min_steps : int
        The fewest steps in a chunk (half as many in a probe): a chunk boundary costs a
        little (the thread count set, the chunk timed), so a slow machine still cuts few.
    probe_min, probe_max : int
        Chunks between probes, at first and at most.
    jump : float
        Rise of the time per step (ratio) that brings the next probe forward.
    margin : float
        How much faster (ratio of the times per step) a probe must be to switch the count.

    Examples
    --------
    >>> g = ThreadGovernor(2)
    >>> g.threads()
    2
    >>> g.record(2, 1000, 0.25)   # the first chunk compiles and is not compared
    >>> g.record(2, 1000, 0.25)
    >>> for _ in range(g.until_probe):
    ...     g.record(g.threads(), 1000, 0.25)
    >>> g.threads()               # the probe
    1
    >>> g.record(1, 1000, 0.125)  # one thread twice as fast: it takes over
    >>> g.threads()
    1
    """

    def __init__(self, threads: int, chunk_s: float = 1.0, probe_min: int = 4,
                 probe_max: int = 128, jump: float = 1.5, min_steps: int = 100,
                 margin: float = 1.1):
        if int(threads) < 2:
            raise ValueError(f"threads is {threads}; a governor chooses between 1 and at least 2")
        self.counts = (int(threads), 1)
        self.current = int(threads)
        self.chunk_s = float(chunk_s)
        self.probe_min = int(probe_min)
        self.probe_max = int(probe_max)
        self.jump = float(jump)
        self.min_steps = int(min_steps)
        self.margin = float(margin)
        self.interval = self.probe_min
        # the first probe right after the first measured chunk: a run that starts beside busy
        # processes would otherwise spend probe_min chunks (seconds) on the losing count, most
        # of a short run (a demo, a bench); on a quiet machine the early probe costs a quarter
        # of a chunk
        self.until_probe = 1
        self.paces = {}             # count -> wall seconds per step of its last 3 chunks
        self.chunks = 0
        self.switches = 0
        self.probing = False
        self.left = None            # the count a probe just switched from, until confirmed

    def pace(self, threads: int) -> float | None:
        """Wall seconds per step of ``threads``: the median of its last three chunks (probes
        included), ``None`` before its first."""
        last = self.paces.get(threads)
        return statistics.median(last) if last else None

    def _last(self, threads: int) -> float | None:
        last = self.paces.get(threads)
        return last[-1] if last else None

    def _measured(self, threads: int, per: float) -> None:
        self.paces.setdefault(threads, collections.deque(maxlen=3)).append(per)

    def _switch(self, threads: int) -> None:
        self.current = threads
        self.switches += 1

    def _other(self) -> int:
        return self.counts[1] if self.current == self.counts[0] else self.counts[0]

    def threads(self) -> int:
        """The thread count for the next chunk."""
        return self._other() if self.probing else self.current

    def chunk_steps(self, default: int = 200) -> int:
        """Steps in the next chunk: about ``chunk_s`` of wall time at the last measured pace; a
        probe a quarter of that (beside busy processes the losing count can be several times
        slower: a probe must cost little)."""
        t = self._last(self.threads()) or self._last(self.current)
        if not t:
            return default
        if self.probing:
            return max(self.min_steps // 2, int(self.chunk_s / 4 / t))
        return max(self.min_steps, int(self.chunk_s / t))

    def record(self, threads: int, steps: int, wall_s: float) -> None:
        """Account a chunk of ``steps`` steps run on ``threads`` threads in ``wall_s`` s."""
        self.chunks += 1
        if steps <= 0 or not wall_s > 0:
            return
        per = wall_s / steps
        if self.chunks == 1:          # compiling, first touches of memory: not a pace
            return
        if self.probing:
            self.probing = False
            mine = self.pace(self.current)
            self._measured(threads, per)
            if mine is not None and per * self.margin < mine:
                self.left = self.current
                self._switch(threads)
                self.interval = self.probe_min
            else:
                self.interval = min(2 * self.interval, self.probe_max)
            self.until_probe = self.interval
            return
        before = self.pace(threads)
        self._measured(threads, per)
        if self.left is not None:
            # the first whole chunk after a switch: slower than the count left, the probe's
            # win was chance (or the load changed back): return, and probe later
            left, self.left = self.left, None
            if per > self.pace(left):
                self._switch(left)
                self.interval = min(2 * self.interval, self.probe_max)
                self.until_probe = self.interval
                return
        if before is not None and per > self.jump * before:
            self.until_probe = 0     # the machine changed: look at the other count soon
        else:
            self.until_probe -= 1
        if self.until_probe <= 0:
            self.probing = True
