"""Input checks shared by every public function of flowpost and of the engine.

Part of the shared layer (docs/architecture.md) that both packages stand on, with
:mod:`flowpost.core.quaternion` and :mod:`flowpost.io` (the run-file schema, reader and writer): it
imports nothing of either package.

Each helper converts what it is given to the exact array type the kernels expect (contiguous float64
or int64) and raises a ``ValueError`` naming the argument, what was received and what was expected:
``centres has shape (10, 2); expected (N, 3)``. Public functions call these once, at their boundary;
kernels never re-check.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = [
    "as_alpha",
    "as_array",
    "as_finite",
    "as_indices",
    "as_points",
    "as_quaternions",
    "as_positive",
    "as_nonnegative",
    "as_fraction",
    "as_int",
    "check_same_length",
]


def _shape_text(shape: Sequence[int | str | None]) -> str:
    parts = ["N" if s is None else str(s) for s in shape]
    return "(" + ", ".join(parts) + ("," if len(parts) == 1 else "") + ")"


def as_array(
    x,
    name: str,
    shape: Sequence[int | str | None] | None = None,
    dtype=np.float64,
    finite: bool = True,
    min_rows: int = 0,
) -> np.ndarray:
    """Convert ``x`` to a C-contiguous array of ``dtype`` and check its shape.

    Parameters
    ----------
    x : array_like
        The value to check.
    name : str
        The argument's name, used in the error message.
    shape : sequence of int or None, optional
        Expected shape; ``None`` (or a string such as ``"N"``) matches any length along that axis.
    dtype : numpy dtype
        Target dtype (float64 or int64 usually).
    finite : bool
        For float arrays, reject NaN and infinity.
    min_rows : int
        Minimum length of the first axis.

    Examples
    --------
    >>> as_array([[0, 1, 2]], "centres", shape=(None, 3)).dtype
    dtype('float64')
    >>> as_array([[0, 1]], "centres", shape=(None, 3))
    Traceback (most recent call last):
    ...
    ValueError: centres has shape (1, 2); expected (N, 3)
    """
    try:
        arr = np.asarray(x)
    except Exception as exc:  # ragged lists and such
        raise ValueError(f"{name} could not be converted to an array: {exc}") from None
    if arr.dtype == object:
        raise ValueError(f"{name} is a ragged or non-numeric sequence; expected a numeric array")
    if np.issubdtype(np.dtype(dtype), np.integer):
        if arr.size and not np.issubdtype(arr.dtype, np.integer):
            if not np.issubdtype(arr.dtype, np.number) or not np.all(np.isfinite(arr)) or np.any(
                arr != np.round(arr)
            ):
                raise ValueError(f"{name} has non-integer values; expected integers")
    elif not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise ValueError(f"{name} has dtype {arr.dtype}; expected numbers")
    # np.require keeps 0-d arrays 0-d (np.ascontiguousarray would make them (1,))
    arr = np.require(arr, dtype=dtype, requirements="C")
    if shape is not None:
        ok = arr.ndim == len(shape) and all(
            not isinstance(s, int) or s == n for s, n in zip(shape, arr.shape, strict=False)
        )
        if not ok:
            raise ValueError(f"{name} has shape {arr.shape}; expected {_shape_text(shape)}")
    if arr.ndim and arr.shape[0] < min_rows:
        raise ValueError(f"{name} has {arr.shape[0]} rows; expected at least {min_rows}")
    if finite and np.issubdtype(arr.dtype, np.floating) and not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise ValueError(f"{name} has {bad} NaN or infinite values; expected finite numbers")
    return arr


def as_points(x, name: str = "points", dim: int = 3, min_rows: int = 0) -> np.ndarray:
    """``(N, dim)`` float64 array of finite coordinates.

    Examples
    --------
    >>> as_points([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], "centres").shape
    (2, 3)
    """
    return as_array(x, name, shape=(None, dim), min_rows=min_rows)


def as_quaternions(q, name: str = "orientation", tol: float = 1e-6) -> np.ndarray:
    """``(N, 4)`` unit quaternions (w, x, y, z); rejects ones whose norm is off by more than ``tol``.

    Examples
    --------
    >>> as_quaternions([[1, 0, 0, 0]]).shape
    (1, 4)
    """
    arr = as_array(q, name, shape=(None, 4))
    norms = np.linalg.norm(arr, axis=1)
    bad = np.abs(norms - 1.0) > tol
    if np.any(bad):
        i = int(np.argmax(bad))
        raise ValueError(
            f"{name}[{i}] has norm {norms[i]:.6g}; expected unit quaternions (w, x, y, z)"
        )
    return arr


def _as_scalar(x, name: str) -> float:
    try:
        value = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} is {x!r}; expected a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{name} is {value}; expected a finite number")
    return value


def as_finite(value, name: str, nan: bool = False) -> float:
    """``value`` as a float; finite, or also NaN with ``nan``."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} is {value!r}; expected a number") from None
    if np.isinf(value) or (np.isnan(value) and not nan):
        raise ValueError(f"{name} is {value}; expected a finite number{' or NaN' if nan else ''}")
    return value


def as_positive(x, name: str) -> float:
    """A finite float > 0.

    >>> as_positive(0.05, "alpha")
    0.05
    >>> as_positive(0, "alpha")
    Traceback (most recent call last):
    ...
    ValueError: alpha is 0.0; expected a number > 0
    """
    value = _as_scalar(x, name)
    if value <= 0:
        raise ValueError(f"{name} is {value}; expected a number > 0")
    return value


def as_nonnegative(x, name: str) -> float:
    """A finite float >= 0."""
    value = _as_scalar(x, name)
    if value < 0:
        raise ValueError(f"{name} is {value}; expected a number >= 0")
    return value


def as_fraction(x, name: str, low_open: bool = True, high_open: bool = False) -> float:
    """A float in (0, 1] (bounds open or closed as asked)."""
    value = _as_scalar(x, name)
    lo_ok = value > 0 if low_open else value >= 0
    hi_ok = value < 1 if high_open else value <= 1
    if not (lo_ok and hi_ok):
        lo = "(" if low_open else "["
        hi = ")" if high_open else "]"
        raise ValueError(f"{name} is {value}; expected a number in {lo}0, 1{hi}")
    return value


def as_alpha(alpha, name: str = "alpha") -> float:
    """An alpha radius, m: a number > 0, ``inf`` allowed (the convex hull)."""
    try:
        value = float(alpha)
    except (TypeError, ValueError):
        raise ValueError(f"{name} is {alpha!r}; expected a number > 0 (inf allowed)") from None
    if not value > 0:  # also catches NaN
        raise ValueError(f"{name} is {value}; expected a number > 0 (inf allowed)")
    return value


def as_int(x, name: str, minimum: int | None = None, maximum: int | None = None) -> int:
    """An integer within optional bounds (inclusive).

    >>> as_int(3, "n_neighbors", minimum=1)
    3
    """
    if isinstance(x, bool) or not isinstance(x, int | np.integer):
        if isinstance(x, float | np.floating) and float(x).is_integer():
            x = int(x)
        else:
            raise ValueError(f"{name} is {x!r}; expected an integer")
    value = int(x)
    if minimum is not None and value < minimum:
        raise ValueError(f"{name} is {value}; expected an integer >= {minimum}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name} is {value}; expected an integer <= {maximum}")
    return value


def as_indices(x, name: str, n: int) -> np.ndarray:
    """A 1-D int64 array of row indices into ``n`` rows (empty allowed).

    >>> as_indices([2, 0], "particles", 3).tolist()
    [2, 0]
    """
    a = np.asarray(x)
    if a.ndim != 1 or not (a.size == 0 or np.issubdtype(a.dtype, np.integer)):
        raise ValueError(f"{name} has shape {a.shape} and dtype {a.dtype}; expected a 1-D array "
                         f"of indices")
    if a.size and (a.min() < 0 or a.max() >= n):
        raise ValueError(f"{name} holds indices from {a.min()} to {a.max()}; expected 0 to {n - 1}")
    return a.astype(np.int64)


def check_same_length(**arrays) -> int:
    """Check that all arrays have the same first-axis length and return it.

    >>> check_same_length(centres=np.zeros((3, 3)), values=np.zeros(3))
    3
    """
    lengths = {name: len(a) for name, a in arrays.items()}
    if len(set(lengths.values())) > 1:
        text = ", ".join(f"{name} has {n}" for name, n in lengths.items())
        raise ValueError(f"lengths differ: {text}; expected the same number of rows")
    return next(iter(lengths.values())) if lengths else 0
