"""The replays of checked impacts, in this process or in parallel in worker processes.

Every replay (:func:`flowpost.engine.studies.impact_replay.misfit`) is independent and
deterministic: :class:`ReplayPool` runs a batch of them (an evaluation, a Jacobian, the
starting search of :mod:`flowpost.engine.studies.calibrate`) one at a time here, or on
``spawn`` worker processes with one Numba thread each, and returns the numbers this process
would compute, bit for bit, in the order asked for. The caller's ``stop`` (Ctrl-C in
``flowpost calibrate``) ends a batch between two replays with :class:`Interrupted`.
"""

from __future__ import annotations

import contextlib
import sys
import types

from .impact_replay import misfit

__all__ = ["ReplayPool", "Interrupted"]


class Interrupted(Exception):
    """The caller's ``stop`` asked a :class:`ReplayPool` to end (Ctrl-C in the command)."""


#: The impacts of this worker process (:func:`_worker_start`).
_WORKER_IMPACTS = None


def _worker_start(impacts):
    """Worker start-up: the impacts, one Numba thread, Ctrl-C left to the parent."""
    global _WORKER_IMPACTS
    import signal

    import numba

    # A terminal's Ctrl-C reaches every process of its group: the parent alone decides.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    numba.set_num_threads(1)
    _WORKER_IMPACTS = impacts


def _worker_misfit(k, theta, state):
    return misfit(_WORKER_IMPACTS[k], theta, state)


@contextlib.contextmanager
def _main_not_imported():
    """While workers start: a bare ``__main__``, so that ``spawn`` does not run the caller's
    script in each of them (which, in a script without ``if __name__ == "__main__":``, would
    call the fit again and break the pool); the workers need nothing of it."""
    main = sys.modules.get("__main__")
    sys.modules["__main__"] = types.ModuleType("__main__")
    try:
        yield
    finally:
        sys.modules["__main__"] = main


class ReplayPool:
    """The replays of checked impacts, one at a time here or in parallel in worker processes.

    Every replay is independent and deterministic, so the workers return the numbers this
    process would compute, bit for bit, in the order asked for.

    Parameters
    ----------
    impacts : sequence of Impact
        Tasks name them by their index in this sequence.
    workers : int
        Processes (1: in this process). More start on the first :meth:`run` (``spawn``,
        without re-running the caller's script), each with one Numba thread.
    stop : callable, optional
        Asked between replays; True ends :meth:`run` with :class:`Interrupted`.
    on_replay : callable, optional
        Called with (done, total) of the current :meth:`run` as each replay ends.

    Use it in a ``with`` block (the workers end with it) or call :meth:`close`.
    """

    def __init__(self, impacts, workers=1, stop=None, on_replay=None):
        self.impacts = list(impacts)
        self.workers = int(workers)
        self.stop = stop
        self.on_replay = on_replay
        self.replays = 0
        self._executor = None

    def _stopping(self) -> bool:
        return self.stop is not None and bool(self.stop())

    def run(self, tasks) -> list:
        """:func:`~flowpost.engine.studies.impact_replay.misfit` of each ``(k, theta, state)``
        task, in order."""
        tasks = list(tasks)
        if not tasks:
            return []
        if self._stopping():
            raise Interrupted
        if self.workers <= 1 or len(tasks) <= 1:
            out = []
            for j, (k, theta, state) in enumerate(tasks):
                out.append(misfit(self.impacts[k], theta, state))
                self.replays += 1
                if self.on_replay is not None:
                    self.on_replay(j + 1, len(tasks))
                if j + 1 < len(tasks) and self._stopping():
                    raise Interrupted
            return out
        return self._run_parallel(tasks)

    def _run_parallel(self, tasks):
        import concurrent.futures as cf
        import multiprocessing
        from concurrent.futures.process import BrokenProcessPool

        if self._executor is None:
            self._executor = cf.ProcessPoolExecutor(
                max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                initializer=_worker_start, initargs=(self.impacts,))
        with _main_not_imported():       # a worker may start at any submit
            futures = [self._executor.submit(_worker_misfit, k, theta, state)
                       for k, theta, state in tasks]
        pending, done = set(futures), 0
        try:
            while pending:
                finished, pending = cf.wait(pending, timeout=0.1,
                                            return_when=cf.FIRST_COMPLETED)
                for f in finished:
                    f.result()               # a worker's error, raised here
                done += len(finished)
                self.replays += len(finished)
                if finished and self.on_replay is not None:
                    self.on_replay(done, len(tasks))
                if pending and self._stopping():
                    raise Interrupted
        except BrokenProcessPool:
            # A Ctrl-C that reached a worker before it could ignore it (a terminal signals
            # the whole group): the stop it asked for, not a failure.
            if self._stopping():
                raise Interrupted from None
            raise
        except BaseException:
            for f in pending:
                f.cancel()
            raise
        return [f.result() for f in futures]

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
