"""Compile the analysis kernels before they are needed, in a child process.

Numba compiles a kernel on its first call and caches the machine code on disk (``cache=True``,
beside the source or under ``NUMBA_CACHE_DIR``); a later process loads it in milliseconds. On a
newcomer's first ``flowpost demo`` nothing is cached: the simulation compiles the engine's kernels
on one core (about a minute, the other core idle), and after it the analysis workers would each
compile the same analysis kernels again, at once.

:func:`start_warmup` starts a child process that writes a small synthetic run
(:func:`flowpost.data.make_run_file`: bricks with energies, on a slope), analyses it and draws its
report in a temporary folder. That calls the analysis and figure kernels with the argument types
of a real run's, so it compiles and caches the signatures a real report needs, while the parent
compiles and runs its simulation. :meth:`Warmup.wait` is called before the real analysis: a
kernel the child has cached is then loaded, not compiled. With the kernels already cached
(:func:`kernels_cached`) the child only imports the kernel modules and ends.

The child's work is a cache and nothing else: whatever happens to it (failure, kill), the
parent's analysis compiles what it finds missing, as it would without a warm-up.
"""

from __future__ import annotations

import logging
import os
import pathlib
import subprocess
import sys
import tempfile
import time

__all__ = ["warm_kernels", "kernels_cached", "start_warmup", "Warmup"]

logger = logging.getLogger(__name__)

#: kernels (module, name) of the analysis and the report: when Numba's cache holds a fresh
#: entry for each of them, the analysis has been compiled before and the warm-up stops there
#: (it would otherwise draw a small report for nothing: about 25 s of a core)
SENTINELS = (("flowpost.geometry._delaunay_kernels", "delaunay"),
             ("flowpost.geometry._fraction_kernels", "neighbourhood_volumes"),
             ("flowpost.geometry._alpha_kernels", "boundary_faces"),
             ("flowpost.geometry._alpha_kernels", "locate"),
             ("flowpost.fronts._lowess_kernels", "local_linear_fit"))

#: size of the synthetic run: enough particles for every stage to run (the eviction, the fronts'
#: LOWESS, the envelopes, the solid fraction, the fields), small enough to analyse in a second
WARMUP_PARTICLES = 300
WARMUP_FRAMES = 12


def kernels_cached() -> bool:
    """True when Numba's cache holds a fresh entry (one made from today's source) for every
    kernel of :data:`SENTINELS`.

    Reads the cache's index through Numba's own cache object (``Dispatcher._cache``, not a public
    API): any surprise there answers False, which only costs a warm-up.
    """
    import importlib

    try:
        for module, name in SENTINELS:
            kernel = getattr(importlib.import_module(module), name)
            if not kernel._cache._cache_file._load_index():
                return False
    except Exception:  # an internal of Numba changed: warm up rather than guess
        return False
    return True


def warm_kernels(folder=None, force: bool = False) -> bool:
    """Compile and cache the kernels of :func:`flowpost.analyse` and of the report's figures.

    Analyses a synthetic run of :data:`WARMUP_PARTICLES` bricks and :data:`WARMUP_FRAMES` frames
    and writes its report, in ``folder`` (default: a temporary folder, removed afterwards), in
    this process (``workers=1``). Does nothing when :func:`kernels_cached` says they are
    compiled already, unless ``force``. Returns whether it analysed.
    """
    if not force and kernels_cached():
        return False
    import matplotlib

    matplotlib.use("Agg")
    from flowpost.data import make_run_file
    from flowpost.report import write_report

    with tempfile.TemporaryDirectory(prefix="flowpost-warmup-",
                                     dir=None if folder is None else str(folder)) as tmp:
        run = make_run_file(pathlib.Path(tmp) / "warmup.h5", n_frames=WARMUP_FRAMES,
                            n_particles=WARMUP_PARTICLES, nominal_volume=0.004)
        write_report(run, pathlib.Path(tmp) / "report", workers=1, progress=False,
                     allow_missing=True)
    return True


class Warmup:
    """A running :func:`warm_kernels` child (see :func:`start_warmup`)."""

    def __init__(self, process: subprocess.Popen, log):
        self.process = process
        self.log = log            # the child's stderr (a temporary file: a pipe could fill)
        self.started = time.perf_counter()

    def _error_text(self) -> str:
        self.log.seek(0)
        return self.log.read()[-2000:]

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for the child to end (at most ``timeout`` s); True when it ended and succeeded.

        A child still running at the timeout is stopped: the caller's own compiling is then
        the fallback, as without a warm-up.
        """
        try:
            rc = self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.stop()
            logger.info("kernel warm-up stopped after %.0f s", time.perf_counter() - self.started)
            return False
        if rc != 0:
            logger.info("kernel warm-up failed (exit status %d): %s", rc, self._error_text())
            self.log.close()
            return False
        self.log.close()
        logger.info("kernel warm-up done in %.0f s", time.perf_counter() - self.started)
        return True

    def stop(self) -> None:
        """Stop the child if it still runs (its cache entries written so far stay valid)."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self.log.close()


def start_warmup() -> Warmup | None:
    """Start :func:`warm_kernels` in a child process (``python -m flowpost.commands._warmup``).

    Returns None, starting nothing, when Numba's cache is disabled (``NUMBA_DISABLE_JIT`` or
    ``NUMBA_CACHE_DIR`` unwritable would make the warm-up useless) or when
    ``FLOWPOST_NO_WARMUP`` is set.
    """
    if os.environ.get("FLOWPOST_NO_WARMUP") or os.environ.get("NUMBA_DISABLE_JIT") == "1":
        return None
    cache = os.environ.get("NUMBA_CACHE_DIR")
    if cache and not os.access(cache, os.W_OK):
        return None
    env = dict(os.environ, MPLBACKEND="Agg")
    # One thread: the child fills a core the parent leaves idle; it must not take the engine's.
    env["NUMBA_NUM_THREADS"] = "1"
    env["OMP_NUM_THREADS"] = "1"
    log = tempfile.TemporaryFile(mode="w+")
    proc = subprocess.Popen([sys.executable, "-m", "flowpost.commands._warmup"], env=env,
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=log)
    return Warmup(proc, log)


if __name__ == "__main__":
    warm_kernels()
