"""What identifies the run an analysis was computed from: its fingerprint, kept in the analysis'
attrs (:func:`run_fingerprint`), and the check that an analysis is of a given run
(:func:`check_matches`), by which a report or a figure refuses an analysis of another run.
"""

from __future__ import annotations

import hashlib
import pathlib

import numpy as np
import xarray as xr

__all__ = ["run_fingerprint", "check_matches"]


def run_fingerprint(run) -> dict:
    """What identifies a run file: its path, size, frame and particle counts and a SHA-256 of its
    scenario, frame times, masses and first-frame positions.

    Examples
    --------
    >>> import tempfile, os
    >>> from flowpost.data import make_run_file
    >>> from flowpost.io import open_run
    >>> p = make_run_file(os.path.join(tempfile.mkdtemp(), "r.h5"), n_frames=2, n_particles=5)
    >>> with open_run(p) as run:
    ...     sorted(run_fingerprint(run))
    ['run_hash', 'run_n_frames', 'run_n_particles', 'run_path', 'run_size']
    """
    h = hashlib.sha256()
    h.update(run.scenario.encode())
    h.update(np.ascontiguousarray(run.time, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(run.mass, dtype=np.float64).tobytes())
    if run.n_frames:
        h.update(np.ascontiguousarray(run.frame(0).position, dtype=np.float64).tobytes())
    return {"run_path": str(pathlib.Path(run.path).resolve()), "run_size": int(run.file_size),
            "run_n_frames": int(run.n_frames), "run_n_particles": int(run.n_particles),
            "run_hash": h.hexdigest()}


def check_matches(analysis: xr.Dataset, run) -> None:
    """Raise ValueError when ``analysis`` was not computed from ``run`` (hash, frame count or
    particle count differ). The path may differ: a run file may be moved. (Where analysing anew
    over it is an option, :func:`flowpost.analysis.pipeline.load_or_analyse` says so.)"""
    mine = run_fingerprint(run)
    theirs = {k: analysis.attrs.get(k) for k in mine}
    if theirs["run_hash"] is None:
        raise ValueError("the analysis has no run fingerprint (attr run_hash); expected a file "
                         "written by flowpost analyse")
    for key in ("run_hash", "run_n_frames", "run_n_particles"):
        if str(theirs[key]) != str(mine[key]):
            raise ValueError(
                f"the analysis was computed from another run ({theirs['run_path']}: {key} "
                f"{theirs[key]!r}, expected {mine[key]!r} for {run.path}); rerun flowpost analyse")
