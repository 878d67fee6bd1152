"""Unit quaternions (w, x, y, z), body -> lab, as the run file stores them.

Scalar-first, like H5MD's convention and the paper's code; note that ``scipy.spatial.transform
.Rotation`` is scalar-last unless asked (``scalar_first=True``). All functions are vectorised over a
leading axis and take plain arrays.
"""

from __future__ import annotations

import numpy as np

__all__ = ["normalise", "multiply", "conjugate", "rotate", "to_matrix", "from_matrix",
           "from_axis_angle"]


def normalise(q) -> np.ndarray:
    """Scale quaternions to unit norm and make ``w >= 0`` (q and -q are the same rotation).

    Parameters
    ----------
    q : (..., 4) array_like
        Quaternions (w, x, y, z), any nonzero norm.

    Examples
    --------
    >>> normalise([0.0, 0.0, 0.0, -2.0])
    array([-0., -0., -0.,  1.])
    """
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n == 0):
        raise ValueError("q has a zero quaternion; expected nonzero norm")
    q = q / n
    # Sign convention: w >= 0; for w == 0, the first nonzero of (x, y, z) is positive.
    flip = q[..., 0] < 0
    zero_w = q[..., 0] == 0
    if np.any(zero_w):
        vec = q[..., 1:]
        first = np.take_along_axis(vec, np.argmax(vec != 0, axis=-1)[..., None], axis=-1)[..., 0]
        flip = flip | (zero_w & (first < 0))
    return np.where(flip[..., None], -q, q)


def multiply(a, b) -> np.ndarray:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def conjugate(q) -> np.ndarray:
    """(w, -x, -y, -z): the inverse of a unit quaternion."""
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def rotate(q, v) -> np.ndarray:
    """Rotate vectors ``v`` by unit quaternions ``q``: ``q v q*``.

    Parameters
    ----------
    q : (..., 4) array_like
        Unit quaternions (w, x, y, z).
    v : (..., 3) array_like
        Vectors; broadcast against ``q``'s leading axes.

    Examples
    --------
    A quarter turn about Z takes X to Y:

    >>> q = from_axis_angle([0, 0, 1], np.pi / 2)
    >>> np.round(rotate(q, [1.0, 0.0, 0.0]), 12) + 0.0
    array([0., 1., 0.])
    """
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    w = q[..., :1]
    u = q[..., 1:]
    # v' = v + 2 w (u x v) + 2 u x (u x v), which avoids forming the matrix.
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def to_matrix(q) -> np.ndarray:
    """(..., 3, 3) rotation matrices of unit quaternions; ``R @ v == rotate(q, v)``."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def from_matrix(m) -> np.ndarray:
    """Unit quaternions (w >= 0) of (..., 3, 3) rotation matrices (Shepperd's method)."""
    m = np.asarray(m, dtype=np.float64)
    if m.shape[-2:] != (3, 3):
        raise ValueError(f"m has shape {m.shape}; expected (..., 3, 3)")
    flat = m.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    tr = np.trace(flat, axis1=1, axis2=2)
    diag = np.stack([tr, flat[:, 0, 0], flat[:, 1, 1], flat[:, 2, 2]], axis=1)
    # Pick the largest of 4w^2, 4x^2, 4y^2, 4z^2 to divide by, for accuracy near 180 degrees.
    choice = np.argmax(diag, axis=1)
    for i, (r, c) in enumerate(zip(flat, choice, strict=True)):
        if c == 0:
            s = 2.0 * np.sqrt(1.0 + tr[i])
            out[i] = [s / 4, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
        elif c == 1:
            s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
            out[i] = [(r[2, 1] - r[1, 2]) / s, s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
        elif c == 2:
            s = 2.0 * np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
            out[i] = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s]
        else:
            s = 2.0 * np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
            out[i] = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4]
    return normalise(out).reshape(m.shape[:-2] + (4,))


def from_axis_angle(axis, angle) -> np.ndarray:
    """Unit quaternions of rotations by ``angle`` (rad) about ``axis`` (normalised here)."""
    axis = np.asarray(axis, dtype=np.float64)
    angle = np.asarray(angle, dtype=np.float64)
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    if np.any(n == 0):
        raise ValueError("axis has a zero vector; expected a direction")
    half = angle[..., None] / 2.0
    return np.concatenate([np.cos(half), np.sin(half) * axis / n], axis=-1)
