"""x-density of a flow: particles per x segment and per frame (Mollon et al. 2012, Appendix A1).

The flow is cut into segments of constant length along x; the x-density at a frame is the number
of (kept) particles whose centre lies in each segment. Stacked over frames it is the (x, t)
surface of Fig. A1b that :func:`flowpost.lowess_2d` smooths and :func:`flowpost.track_front`
reads the front and tail from.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike

from flowpost.core.checks import as_array, as_positive

__all__ = ["x_density", "bin_edges", "default_x_range", "segment_counts", "density_array"]


def as_frames(x_by_frame, name: str, dtype) -> list[np.ndarray]:
    """List of 1-D arrays, one per frame, from a (F, N) array or a list of 1-D arrays."""
    if isinstance(x_by_frame, np.ndarray) and x_by_frame.dtype != object:
        arr = as_array(x_by_frame, name, shape=(None, None), dtype=dtype)
        return list(arr)
    try:
        items = list(x_by_frame)
    except TypeError:
        raise ValueError(
            f"{name} is {type(x_by_frame).__name__}; expected a (F, N) array or a list of 1-D arrays"
        ) from None
    return [as_array(a, f"{name}[{i}]", shape=(None,), dtype=dtype) for i, a in enumerate(items)]


def kept_frames(frames, kept=None) -> list:
    """The values of each frame that ``kept`` (one bool mask per frame) keeps; ``frames``
    unchanged when ``kept`` is None. Raises ValueError naming ``kept`` on a length mismatch."""
    if kept is None:
        return frames
    masks = as_frames(kept, "kept", bool)
    if len(masks) != len(frames):
        raise ValueError(f"kept has {len(masks)} frames; expected {len(frames)}")
    for i, (x, m) in enumerate(zip(frames, masks, strict=True)):
        if len(m) != len(x):
            raise ValueError(f"kept[{i}] has {len(m)} values; expected {len(x)}")
    return [x[m] for x, m in zip(frames, masks, strict=True)]


def bin_edges(x_range, bin_width: float) -> np.ndarray:
    """Edges of the x segments covering ``x_range`` with segments of ``bin_width``.

    The last edge is ``x_range[0] + k * bin_width`` with the smallest k reaching ``x_range[1]``.

    Examples
    --------
    >>> bin_edges((0.0, 0.05), 0.02)
    array([0.  , 0.02, 0.04, 0.06])
    """
    bin_width = as_positive(bin_width, "bin_width")
    lo, hi = (float(v) for v in x_range)
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        raise ValueError(f"x_range is {tuple(x_range)}; expected finite (low, high) with low < high")
    # the 1e-9 guard keeps an exact multiple from gaining an empty extra segment through rounding
    n_bins = max(1, math.ceil((hi - lo) / bin_width - 1e-9))
    return lo + bin_width * np.arange(n_bins + 1)


def x_density(x_by_frame: ArrayLike | Sequence[ArrayLike], time: ArrayLike, bin_width: float = 0.01,
              x_range: tuple[float, float] | None = None,
              kept: ArrayLike | Sequence[ArrayLike] | None = None) -> xr.DataArray:
    """Number of particles per x segment at each frame.

    Parameters
    ----------
    x_by_frame : (F, N) ndarray of float, m, or list of F 1-D arrays
        x coordinate of the particle centres at each frame; frames may hold different numbers of
        particles when given as a list.
    time : (F,) ndarray of float, s
        Time of each frame.
    bin_width : float, m
        Segment length along x, > 0.
    x_range : (float, float), m, optional
        Range covered by the segments. Default: from ``floor(min x / bin_width) * bin_width`` to
        ``ceil(max x / bin_width) * bin_width`` over all frames, so segment edges fall on
        multiples of ``bin_width``.
    kept : (F, N) ndarray of bool or list of F 1-D bool arrays, optional
        Which particles to count (e.g. :func:`flowpost.evict_isolated` at each frame).

    Returns
    -------
    density : xarray.DataArray, dims (time, x)
        Counts (float64) with coordinates ``time`` (s) and ``x`` (segment centres, m); attrs
        ``units``, ``bin_width`` and ``x_edges``. Segments are half-open ``[a, b)`` except the
        last, which also holds ``x == x_range[1]`` (as ``numpy.histogram``); particles outside
        ``x_range`` are not counted.

    Examples
    --------
    >>> import numpy as np
    >>> d = x_density([np.array([0.001, 0.002, 0.015]), np.array([0.012])], [0.0, 0.1],
    ...               bin_width=0.01, x_range=(0.0, 0.02))
    >>> d.values
    array([[2., 1.],
           [0., 1.]])
    >>> d.x.values
    array([0.005, 0.015])
    """
    frames = as_frames(x_by_frame, "x_by_frame", np.float64)
    time = as_array(time, "time", shape=(None,))
    if len(time) != len(frames):
        raise ValueError(f"time has {len(time)} values; expected {len(frames)} (one per frame)")
    bin_width = as_positive(bin_width, "bin_width")
    frames = kept_frames(frames, kept)
    if x_range is None:
        nonempty = [x for x in frames if len(x)]
        if not nonempty:
            raise ValueError("x_by_frame holds no particle; give x_range to build an empty surface")
        x_range = default_x_range(min(float(x.min()) for x in nonempty),
                                  max(float(x.max()) for x in nonempty), bin_width)
    elif len(x_range) != 2:
        raise ValueError(f"x_range is {x_range!r}; expected (low, high)")
    edges = bin_edges(x_range, bin_width)
    return density_array(_count(frames, edges), time, edges, bin_width)


def default_x_range(x_lo: float, x_hi: float, bin_width: float) -> tuple[float, float]:
    """:func:`x_density`'s default range for particles from ``x_lo`` to ``x_hi`` (m): from
    ``floor(x_lo / bin_width) * bin_width`` to ``ceil(x_hi / bin_width) * bin_width``, one
    segment when they coincide.

    Examples
    --------
    >>> default_x_range(0.012, 0.047, 0.01)
    (0.01, 0.05)
    """
    bin_width = as_positive(bin_width, "bin_width")
    lo = math.floor(float(x_lo) / bin_width) * bin_width
    hi = math.ceil(float(x_hi) / bin_width) * bin_width
    if hi <= lo:
        hi = lo + bin_width
    return lo, hi


def segment_counts(x, edges) -> np.ndarray:
    """Particles of one frame per segment of ``edges`` (:func:`bin_edges`), as :func:`x_density`
    counts them: half-open ``[a, b)`` segments, the last one closed; ``x`` outside uncounted.

    For a density built one frame at a time (``flowpost.analyse`` streams the frames): stack the
    rows and pass them to :func:`density_array`.

    Examples
    --------
    >>> segment_counts(np.array([0.001, 0.002, 0.015, 0.02, 0.5]), bin_edges((0.0, 0.02), 0.01))
    array([2., 2.])
    """
    x = as_array(x, "x", shape=(None,))
    return _count([x], np.asarray(edges, dtype=np.float64))[0]


def density_array(counts, time, edges, bin_width: float) -> xr.DataArray:
    """The :func:`x_density` DataArray of ``counts`` (F, B) at ``time`` (F,) s on the segments
    of ``edges`` (B + 1,) m, ``bin_width`` m long (those :func:`bin_edges` was given)."""
    edges = as_array(edges, "edges", shape=(None,))
    time = as_array(time, "time", shape=(None,))
    counts = as_array(counts, "counts", shape=(len(time), len(edges) - 1))
    bin_width = as_positive(bin_width, "bin_width")
    centres = 0.5 * (edges[:-1] + edges[1:])
    return xr.DataArray(
        counts,
        dims=("time", "x"),
        coords={
            "time": ("time", time, {"units": "s"}),
            "x": ("x", centres, {"units": "m", "long_name": "segment centre"}),
        },
        name="x_density",
        attrs={
            "units": "1",
            "long_name": "particles per x segment",
            "bin_width": bin_width,
            "x_edges": edges,
        },
    )


def _count(frames: list[np.ndarray], edges: np.ndarray) -> np.ndarray:
    """(F, B) counts with one bincount over every frame at once."""
    n_frames, n_bins = len(frames), len(edges) - 1
    if n_frames == 0:
        return np.zeros((0, n_bins))
    lengths = np.array([len(x) for x in frames])
    x = np.concatenate(frames) if lengths.sum() else np.zeros(0)
    frame = np.repeat(np.arange(n_frames), lengths)
    # searchsorted, not floor((x - lo) / w): it agrees with the edges exactly at segment boundaries
    j = np.searchsorted(edges, x, side="right") - 1
    j[x == edges[-1]] = n_bins - 1
    inside = (j >= 0) & (j < n_bins)
    flat = frame[inside] * n_bins + j[inside]
    return np.bincount(flat, minlength=n_frames * n_bins).reshape(n_frames, n_bins).astype(float)
