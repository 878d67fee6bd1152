"""Where a sweep stands, from its folder, without running anything (``flowpost sweep
--status``): :func:`sweep_status` tells which runs are done, running, failed and left.
"""

from __future__ import annotations

import os
import pathlib
from typing import NamedTuple

from .sweep_folder import finished_run, read_index, read_results, same_run
from .sweep_spec import Sweep, load_sweep

__all__ = ["RunState", "sweep_status"]


class RunState(NamedTuple):
    """Where one run of a sweep stands: ``state`` is ``done``, ``running``, ``failed`` or
    ``left``; ``note`` says more (the error, the checkpoint, the lock's process)."""

    name: str
    state: str
    note: str


def _lock_note(lock: pathlib.Path) -> tuple[bool, str]:
    """(a live process holds it here, a note) for a run file's lock ``<run>.h5.lock``."""
    try:
        pid = int(lock.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return False, "a lock file without a PID"
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False, f"lock of PID {pid}, not running on this machine"
    except PermissionError:
        pass
    return True, f"being written by PID {pid}"


def _checkpoint_note(ckpt: pathlib.Path) -> str:
    import numpy as np

    try:
        with np.load(ckpt) as d:
            return f"checkpoint after {int(d['frames'])} frames"
    except (OSError, ValueError, KeyError):
        return "a checkpoint that cannot be read"


def sweep_status(sweep, out_dir) -> list[RunState]:
    """Which runs of a sweep are done, running, failed and left, from its folder; runs nothing.

    - ``done``: a ``done`` row in ``results.json`` (or, in a folder from before the rows, the
      index's ``done`` with the run file there; or a finished run file of the run's scenario
      that the sweep did not make, :func:`finished_run`);
    - ``failed``: a ``failed`` row, and no live process writing the run again;
    - ``running``: no row, and a checkpoint or a lock file (``<run>.h5.lock``, which a killed
      run leaves behind): the note says whether a process on this machine holds it, or the run
      was interrupted (the next sweep resumes it from its checkpoint, or restarts it);
    - ``left``: nothing yet.

    Parameters
    ----------
    sweep : Sweep or path
    out_dir : path

    Returns
    -------
    list of RunState
        In the sweep's order.
    """
    from flowpost.engine.run.simulate import checkpoint_path

    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep, check_scenarios=False)
    out_dir = pathlib.Path(out_dir)
    index = read_index(out_dir).get("runs", {}) if out_dir.is_dir() else {}
    rows = read_results(out_dir) if out_dir.is_dir() else {}
    states = []
    for spec in sweep.runs:
        out = out_dir / f"{spec.name}.h5"
        row, entry = rows.get(spec.name), index.get(spec.name)
        row = row if same_run(spec, row) else None
        lock = pathlib.Path(str(out) + ".lock")
        alive, lock_text = _lock_note(lock) if lock.exists() else (False, "")
        ckpt = checkpoint_path(out)
        if row is not None and row.get("status") == "done":
            wall = row.get("wall_s")
            states.append(RunState(spec.name, "done",
                                   f"{wall:.0f} s" if isinstance(wall, int | float) else ""))
        elif row is None and same_run(spec, entry) and entry.get("status") == "done" \
                and out.exists():
            states.append(RunState(spec.name, "done", "no row yet (the next sweep measures it)"))
        elif row is None and not alive and out.exists() and finished_run(spec, out):
            states.append(RunState(spec.name, "done", "a finished run file the sweep did not "
                                                      "make, no row yet (the next sweep "
                                                      "measures it)"))
        elif row is not None and row.get("status") == "failed" and not alive:
            states.append(RunState(spec.name, "failed", str(row.get("error"))))
        elif alive or lock.exists() or (out.exists() and ckpt.exists()):
            notes = [lock_text] if lock_text else []
            if ckpt.exists():
                notes.append(_checkpoint_note(ckpt))
            if not alive:
                notes.append("interrupted: the next sweep " + (
                    "resumes it" if ckpt.exists() else "restarts it"))
            states.append(RunState(spec.name, "running", "; ".join(notes)))
        else:
            states.append(RunState(spec.name, "left", ""))
    return states
