"""The memory a worker of :func:`flowpost.analysis.pipeline.analyse` needs, estimated from the
run's largest frame before the analysis starts (:func:`frame_memory`), the memory this process
may still take (:func:`available_memory`), and the worker count checked against it
(:func:`workers_that_fit`). The constants are measured (docs/analysis.md, "What a frame of N
particles costs").
"""

from __future__ import annotations

import logging
import pathlib

import numpy as np

__all__ = ["frame_memory", "available_memory", "workers_that_fit", "WORKER_BYTES", "POINT_BYTES",
           "PARTICLE_BYTES"]

# what is said here is said of analyse: it goes to the pipeline's logger, whose level users set
logger = logging.getLogger("flowpost.analysis.pipeline")

#: resident memory of a worker before its frames (Python, NumPy, SciPy, Numba, xarray, h5py and
#: the kernels: 270 MiB measured with Numba's cache warm, 160-220 MiB more while they compile, as
#: on a first run), bytes
WORKER_BYTES = 512 * 2**20
#: peak memory of a frame's analysis per point of its envelope's cloud (the envelope's Delaunay
#: triangulation and shape) and per particle (the frame's arrays), bytes: 1,262 bytes a point
#: measured on bricks (8 points each), about a fifth more here
POINT_BYTES = 1300
PARTICLE_BYTES = 2000


def frame_memory(run, frames=None) -> tuple[int, int]:
    """The estimated peak memory of one worker of :func:`flowpost.analysis.pipeline.analyse`,
    from the run's largest frame: ``(bytes, points)``, ``points`` the largest frame's envelope
    cloud (particles present times the vertices of a particle).

    The estimate is ``WORKER_BYTES + POINT_BYTES * points + PARTICLE_BYTES * particles``, the
    constants measured on synthetic runs of 25,200 and 100,800 bricks (docs/analysis.md, "What
    a frame of N particles costs"), rounded up.

    Examples
    --------
    >>> import tempfile, os
    >>> from flowpost.data import make_run_file
    >>> from flowpost.io import open_run
    >>> p = make_run_file(os.path.join(tempfile.mkdtemp(), "r.h5"), n_frames=2, n_particles=100)
    >>> with open_run(p) as run:
    ...     frame_memory(run)[1]
    800
    """
    frames = np.arange(run.n_frames) if frames is None else np.asarray(frames, np.int64)
    counts = run.particles_per_frame[frames]
    particles = int(counts.max()) if len(counts) else 0
    if particles and run.has_corners:
        per = int(run.corners(int(frames[np.argmax(counts)])).shape[1])
    else:
        per = 1
    points = particles * per
    return WORKER_BYTES + POINT_BYTES * points + PARTICLE_BYTES * particles, points


def available_memory() -> int:
    """Memory this process may still take, bytes: the system's available memory
    (``psutil.virtual_memory().available``), less where a cgroup (a container, a batch job)
    grants less (``memory.max - memory.current`` of cgroup v2)."""
    import psutil

    free = int(psutil.virtual_memory().available)
    base = pathlib.Path("/sys/fs/cgroup")
    try:
        limit = (base / "memory.max").read_text().strip()
        if limit != "max":
            used = int((base / "memory.current").read_text().strip())
            free = min(free, int(limit) - used)
    except (OSError, ValueError):
        pass
    return max(free, 0)


def workers_that_fit(run, frames, workers: int, explicit: bool = True) -> int:
    """``workers``, checked against the available memory before the analysis starts.

    Each worker needs :func:`frame_memory` at its peak. When ``workers`` of them would not fit
    in :func:`available_memory` (this process's own share counted in), a ValueError (a
    :class:`~flowpost.io.wording.ParameterError` naming ``workers``) says in one line how much
    they need and how many fit; when ``workers`` was not ``explicit`` (the default, one per
    CPU), the number that fits is used instead (at least one; a frame that does not fit even
    alone is refused). The maps' frames need no more: their alpha shape of the centres and solid
    fractions come after the envelope is released.
    """
    per, points = frame_memory(run, frames)
    free = available_memory()
    # one worker is this process, already loaded; more are a pool of new processes
    serial = per - WORKER_BYTES <= free
    fit = int(free // per)
    if fit < 1 and serial:
        fit = 1
    if workers <= fit:
        return workers
    from flowpost.io.wording import ParameterError

    gib = 2.0**30
    what = "the largest frame"
    if fit < 1:
        raise ParameterError(
            f"analyse needs about {per / gib:.1f} GiB for {what}, {points:,} points, and "
            f"{free / gib:.1f} GiB is available: not enough even for `workers=1`", ["workers"])
    if not explicit:
        logger.info("analyse: %d workers would need about %.1f GiB (%.1f GiB each for %s, %d "
                    "points) and %.1f GiB is available: using %d", workers, workers * per / gib,
                    per / gib, what, points, free / gib, fit)
        return fit
    raise ParameterError(
        f"analyse with `workers={workers}` needs about {workers * per / gib:.1f} GiB "
        f"({per / gib:.1f} GiB a worker for {what}, {points:,} points) and "
        f"{free / gib:.1f} GiB is available: `workers={fit}` fits", ["workers"])
