"""Map a frame function over the frames of a run: serially, in a process pool or on a Dask cluster.

The mapper knows nothing of what is computed. A frame function is a picklable callable
``task(i) -> result`` (a module-level function, or an instance of a module-level class such as
:class:`flowpost.analysis.frame_analysis.FrameTask`) that opens the run itself through :data:`OPEN_RUNS`, so
that worker processes never inherit the parent's HDF5 handles. :func:`flowpost.analyse` maps its
per-frame task with it, and so can any later per-frame analysis::

    results = map_frames(task, range(run.n_frames), workers=4)

Results come back in the order of ``frames``.
"""

from __future__ import annotations

import os

from flowpost.core.cpus import available_cpus

__all__ = ["map_frames", "OpenRuns", "OPEN_RUNS"]


class OpenRuns:
    """The runs the per-frame tasks of one process have open, reused from task to task (opening
    costs the schema checks), and closed when done.

    A run is kept per path and open options (those the parent opened it with: other codes' runs)
    together with the file's modification time, size and inode: a file rewritten since it was
    opened is opened again (its old handle closed), never read stale. At most ``size`` runs stay
    open (the least recently used is closed). Used as a context manager, it closes every run it
    holds on exit; :func:`map_frames` does so when it maps frames in its own process.
    """

    def __init__(self, size: int = 4):
        self.size = size
        self._runs: dict = {}

    def get(self, path: str, options: dict):
        """The open run of ``path`` read with ``options`` (opened now if needed)."""
        from flowpost.io import open_run

        st = os.stat(path)
        stamp = (st.st_mtime_ns, st.st_size, st.st_ino)
        key = (path, repr(sorted(options.items())))
        entry = self._runs.pop(key, None)
        if entry is not None and entry[0] != stamp:
            entry[1].close()
            entry = None
        if entry is None:
            entry = (stamp, open_run(path, **options))
        self._runs[key] = entry                    # last = most recently used
        while len(self._runs) > self.size:
            oldest = next(iter(self._runs))
            self._runs.pop(oldest)[1].close()
        return entry[1]

    def close(self) -> None:
        """Close every run held."""
        while self._runs:
            self._runs.popitem()[1][1].close()

    def __len__(self) -> int:
        return len(self._runs)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# the runs open in this process (a worker process keeps its own until it exits)
OPEN_RUNS = OpenRuns()


def map_frames(task, frames, workers: int = 1, scheduler=None, progress: bool = False,
               desc: str = "frames") -> list:
    """``[task(i) for i in frames]``, computed serially, in a process pool or on Dask.

    Parameters
    ----------
    task : callable
        ``task(i) -> result`` for a frame index ``i``; picklable when ``workers > 1`` or on Dask.
    frames : iterable of int
        Frame indices.
    workers : int
        1 (or a single frame): in this process, closing :data:`OPEN_RUNS` afterwards; more: a
        pool of that many processes, started with ``spawn``, except when the caller is a script
        without an ``if __name__ == "__main__":`` block (each spawned worker would run the whole
        script again): then in this process, said in an INFO log record.
    scheduler : str or distributed.Client, optional
        A Dask scheduler address or client: the frames are computed on that cluster (``workers``
        is then ignored).
    progress : bool
        A tqdm progress bar named ``desc``.

    Returns
    -------
    list
        The results, in the order of ``frames``.

    Examples
    --------
    >>> map_frames(abs, [-2, 1, -3])
    [2, 1, 3]
    """
    frames = [int(i) for i in frames]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(frames), desc=desc, unit="frame")
    try:
        if scheduler is not None:
            return _map_dask(task, frames, scheduler, bar)
        if workers == 1 or len(frames) <= 1 or _unguarded_script():
            out = []
            with OPEN_RUNS:                 # this process's handles: closed when done
                for i in frames:
                    out.append(task(i))
                    if bar is not None:
                        bar.update()
            return out
        return _map_pool(task, frames, workers, bar)
    finally:
        if bar is not None:
            bar.close()


def _unguarded_script() -> bool:
    """Whether ``__main__`` is a script file with no ``if __name__ == "__main__":`` test anywhere.

    ``spawn`` starts each worker by running the parent's script (as ``__mp_main__``): without that
    test, the worker would call the analysis again and die in Python's "bootstrapping phase"
    error (a ``BrokenProcessPool`` in the parent). Interactive sessions, ``python -c`` and
    notebooks have no script file, and console scripts carry the test: they get the pool.
    """
    import ast
    import logging
    import sys

    path = getattr(sys.modules.get("__main__"), "__file__", None)
    try:
        with open(path, "rb") as f:
            tree = ast.parse(f.read())
    except (TypeError, OSError, SyntaxError, ValueError):
        return False
    for node in ast.walk(tree):
        if (isinstance(node, ast.Compare) and len(node.ops) == 1
                and isinstance(node.ops[0], ast.Eq)
                and {ast.dump(node.left), ast.dump(node.comparators[0])}
                == {ast.dump(ast.Name("__name__", ast.Load())), ast.dump(ast.Constant("__main__"))}):
            return False
    logging.getLogger(__name__).info(
        "%s has no 'if __name__ == \"__main__\":' block: computing the frames in this process "
        "(put the call under one to use worker processes)", path)
    return True


def _map_pool(task, frames, workers, bar):
    import concurrent.futures as cf
    import multiprocessing

    # spawn: workers open the HDF5 file themselves, never inheriting the parent's handles
    ctx = multiprocessing.get_context("spawn")
    threads = max(1, available_cpus() // workers)
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_share_cores,
                                initargs=(threads,)) as pool:
        futures = {pool.submit(task, i): k for k, i in enumerate(frames)}
        out = [None] * len(frames)
        for fut in cf.as_completed(futures):
            out[futures[fut]] = fut.result()
            if bar is not None:
                bar.update()
        return out


def _map_dask(task, frames, scheduler, bar):
    from distributed import Client, as_completed

    own = not isinstance(scheduler, Client)
    client = Client(scheduler) if own else scheduler
    try:
        futures = [client.submit(_on_worker_share, task, i, pure=False) for i in frames]
        index = {f.key: k for k, f in enumerate(futures)}
        out = [None] * len(frames)
        for fut in as_completed(futures):
            out[index[fut.key]] = fut.result()
            if bar is not None:
                bar.update()
        return out
    finally:
        if own:
            client.close()


def _on_worker_share(task, i):
    """``task(i)`` on a Dask worker, its kernels on the worker's own threads (its ``nthreads``).

    Dask's ``--nthreads 1`` limits the tasks a worker runs at once, not the Numba threads each
    task starts (one per CPU by default): four one-thread workers on a 2-core node would run
    eight kernel threads. The same share as the local pool's workers (:func:`_share_cores`).
    """
    from distributed import get_worker

    try:
        threads = get_worker().state.nthreads
    except (AttributeError, ValueError):     # not on a worker (a synchronous scheduler)
        threads = None
    if threads:
        _share_cores(int(threads))
    return task(i)


def _share_cores(threads: int) -> None:
    """Pool worker start-up: at most ``threads`` Numba threads in this worker.

    Each worker would otherwise start a thread per CPU for the parallel kernels (boundary faces,
    point location, the solid fraction): with as many workers as CPUs, that is twice as many
    threads as cores, and OpenMP's threads spin while they wait. On 2 cores, 2 workers of 2
    threads each took 45.6 s and 87 CPU s for an analysis that 2 workers of 1 thread do in 32.6 s
    and 61 CPU s (bench/README.md, "Analysis").
    """
    import numba

    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
