"""Which frames of a run an analysis reads: a ``START:STOP:STEP`` selection (``--frames``,
:func:`parse_frames`, :func:`select_frames`) and the default frames of the symmetry-plane maps
(:func:`default_field_frames`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["default_field_frames", "parse_frames", "select_frames"]


def default_field_frames(n_frames: int, count: int = 6) -> np.ndarray:
    """``count`` evenly spaced frame indices from the first to the last (fewer if the run is
    shorter).

    Examples
    --------
    >>> default_field_frames(11).tolist()
    [0, 2, 4, 6, 8, 10]
    >>> default_field_frames(2).tolist()
    [0, 1]
    """
    if n_frames <= 0:
        return np.zeros(0, dtype=np.int64)
    return np.unique(np.round(np.linspace(0, n_frames - 1, count)).astype(np.int64))


def _refused(template: str, name: str = "frames") -> ValueError:
    """The error for a frame selection given as parameter ``name``, which ``template`` marks
    (:mod:`flowpost.io.wording`: ``frames`` from Python, ``--frames`` on the command line)."""
    from flowpost.io.wording import ParameterError

    return ParameterError(template, [name])


def parse_frames(text: str, name: str = "frames") -> slice:
    """``START:STOP:STEP`` (MDAnalysis' and Python's slice convention: STOP excluded, negative
    values count from the end, each part optional, STEP >= 1) as a slice; a single integer ``I``
    is the frame I alone. A wrong ``text`` is refused (a ValueError) naming ``name``, the
    parameter it was given as.

    Examples
    --------
    >>> parse_frames("10:100:5"), parse_frames("::2"), parse_frames("-1")
    (slice(10, 100, 5), slice(None, None, 2), slice(-1, None, None))
    """
    text = str(text).strip()
    parts = text.split(":")
    try:
        if len(parts) > 3 or not text:
            raise ValueError
        values = [int(v) if v.strip() else None for v in parts]
    except ValueError:
        raise _refused(f"`{name}` is {text!r}; expected START:STOP:STEP (integers, each "
                       "optional, e.g. 0:100:5)", name) from None
    if len(values) == 1:
        i = values[0]
        return slice(i, None if i == -1 else i + 1)
    start, stop, step = (values + [None])[:3]
    if step is not None and step < 1:
        raise _refused(f"`{name}` is {text!r}; expected a STEP >= 1 (the frames are analysed "
                       "in the order of time)", name)
    return slice(start, stop, step)


def select_frames(frames, n_frames: int) -> np.ndarray:
    """The increasing frame indices that ``frames`` selects of a run's ``n_frames``: None (all),
    a slice or ``"START:STOP:STEP"`` text (:func:`parse_frames`), or increasing indices.

    Examples
    --------
    >>> select_frames("2::3", 10).tolist(), select_frames(None, 3).tolist()
    ([2, 5, 8], [0, 1, 2])
    """
    if frames is None:
        return np.arange(n_frames)
    if isinstance(frames, str):
        frames = parse_frames(frames)
    if isinstance(frames, slice):
        if frames.step is not None and frames.step < 1:
            raise _refused(f"`frames` is {frames}; expected a step >= 1")
        sel = np.arange(n_frames)[frames]
        what = ":".join("" if v is None else str(v) for v in (frames.start, frames.stop))
        what += "" if frames.step is None else f":{frames.step}"
    else:
        sel = np.asarray(frames)
        if sel.ndim != 1 or not np.issubdtype(sel.dtype, np.integer):
            raise _refused(f"`frames` is {frames!r}; expected a slice, START:STOP:STEP or "
                           "frame indices")
        sel = sel.astype(np.int64)
        if len(sel) and (sel.min() < 0 or sel.max() >= n_frames or np.any(np.diff(sel) <= 0)):
            raise _refused(f"`frames` is {sel.tolist()}; expected increasing indices of the "
                           f"run's {n_frames} frames (0 .. {n_frames - 1})")
        what = str(sel.tolist())
    if not len(sel):
        raise _refused(f"`frames` {what} selects none of the run's {n_frames} frames")
    return sel
