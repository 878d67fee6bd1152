"""Rockable's shape libraries (``.shp``): ``<`` ... ``>`` blocks of sphero-polyhedra, as
Rockable's ``Shape::read`` reads them, and the file checks and caches its conf files share.

A block gives a shape's name, its Minkowski (sweep) radius, its vertices, edges and faces, and,
once ``preCompDone y``, its volume and principal inertia per mass ``I/m`` (homothety 1). Part of
the Rockable reader, :mod:`flowpost.io.readers.rockable` (whose text says how a body's
homothety scales them). A damaged library is a :class:`flowpost.io.RunFileError` naming the file
and the line.
"""

from __future__ import annotations

import functools
import os
import pathlib
from typing import NamedTuple

import numpy as np

from flowpost.io.schema import RunFileError

__all__ = ["CACHE", "COMMENT", "LibraryShape", "file_key", "read_shape_library"]

COMMENT = ("/", "#", "!")            # what kwParser skips to the end of the line
_SHAPE_KEYWORDS = {"name", "radius", "preCompDone", "volume", "I/m", "obb.extent", "obb.center",
                   "obb.e1", "obb.e2", "obb.e3", "position", "orientation", "OBBtreeLevel",
                   "MCnstep", "fibObbOption", "isSurface", "nv", "ne", "nf"}
CACHE = 4                            # confs and libraries kept parsed (a series reads in order)


class LibraryShape(NamedTuple):
    """One ``<`` ... ``>`` block of a Rockable ``.shp`` library, as written (homothety 1).

    Attributes
    ----------
    name : str
    radius : float
        Minkowski (sweep) radius.
    pre_comp_done : bool
        ``preCompDone y``: the vertices are about the mass centre, in the principal frame, and
        ``volume`` and ``I/m`` are set (Rockable computes them when it loads a ``n`` shape).
    vertices : (V, 3) ndarray of float
    edges : (E, 2) ndarray of int64
    faces : (Fc, Vmax) ndarray of int64, padded with -1
    volume : float or None
        Volume of the rounded body (``None``: not given).
    inertia_mass : (3,) ndarray of float or None
        Principal moments of inertia divided by the mass (``I/m``).
    line : int
        Line of the block's ``<``.
    """

    name: str
    radius: float
    pre_comp_done: bool
    vertices: np.ndarray
    edges: np.ndarray
    faces: np.ndarray
    volume: float | None
    inertia_mass: np.ndarray | None
    line: int


def file_key(path: pathlib.Path, role: str, named_by: str = "") -> tuple[str, int, int]:
    """(path, mtime, size) for the caches; a file that cannot be read is a RunFileError."""
    try:
        st = os.stat(path)
    except OSError as exc:
        raise RunFileError(path, "", f"{named_by}cannot be read ({exc.strerror or exc}); "
                           f"expected {role}") from None
    if not os.path.isfile(path):
        raise RunFileError(path, "", f"{named_by}is not a file; expected {role}")
    return str(path), st.st_mtime_ns, st.st_size


def _read_text(path: str, role: str, named_by: str = "") -> str:
    try:
        data = pathlib.Path(path).read_bytes()
    except OSError as exc:
        raise RunFileError(path, "", f"{named_by}cannot be read ({exc.strerror or exc}); "
                           f"expected {role}") from None
    if b"\0" in data:
        at = data.count(b"\n", 0, data.index(b"\0")) + 1
        raise RunFileError(path, f"line {at}", f"holds a NUL byte; expected the text of {role}")
    return data.decode("utf-8", errors="replace")


class _Tokens:
    """Whitespace-separated tokens with their line numbers (what C++'s ``>>`` reads)."""

    def __init__(self, text: str):
        self.tok: list[str] = []
        self.line: list[int] = []
        for n, row in enumerate(text.split("\n"), 1):
            words = row.split()
            self.tok += words
            self.line += [n] * len(words)
        self.i = 0

    def more(self) -> bool:
        return self.i < len(self.tok)

    def left(self) -> int:
        return len(self.tok) - self.i

    def next(self) -> tuple[str, int]:
        t, n = self.tok[self.i], self.line[self.i]
        self.i += 1
        return t, n

    def skip_line(self, n: int) -> None:
        while self.i < len(self.tok) and self.line[self.i] == n:
            self.i += 1


def read_shape_library(path, named_by: str = "") -> dict[str, LibraryShape]:
    """The shapes of a Rockable ``.shp`` library by name (a name defined twice: the last block,
    as Rockable's ``shapeId``).

    Parameters
    ----------
    path : str or pathlib.Path
    named_by : str
        Who names the library (``"conf12's shapeFile (line 40): "``), for the messages.

    Raises
    ------
    RunFileError
        The file cannot be read, a block is not closed by ``>``, a value is not a number, a
        count runs past the end of the file, an edge or face names a vertex it does not have.
    """
    key = file_key(pathlib.Path(path), "a Rockable shape library (.shp)", named_by)
    return _library(key, named_by)


@functools.lru_cache(maxsize=CACHE)
def _library(key: tuple[str, int, int], named_by: str) -> dict[str, LibraryShape]:
    path = key[0]
    tokens = _Tokens(_read_text(path, "a Rockable shape library (.shp)", named_by))
    shapes: dict[str, LibraryShape] = {}
    while tokens.more():
        tok, n = tokens.next()
        if tok == "<":
            shape = _shape_block(path, tokens, n)
            shapes[shape.name] = shape
    if not shapes:
        raise RunFileError(path, "", f"{named_by}holds no shape; expected '<' ... '>' blocks "
                           "of a Rockable shape library")
    return shapes


def _shape_block(path: str, tokens: _Tokens, start: int) -> LibraryShape:
    """One block after its ``<``, up to its ``>`` (Shape::read, a kwParser ending at ``>``)."""
    name, radius, pcd, volume, im = None, 0.0, False, None, None
    vertices, edges, faces = np.zeros((0, 3)), np.zeros((0, 2), np.int64), []

    def where(n):
        return f"line {n}" + (f" (shape {name!r})" if name else f" (shape block of line {start})")

    def take(kw, n, count=1, kind=float):
        if tokens.left() < count:
            raise RunFileError(path, where(n), f"the file ends inside '{kw}' (truncated?); "
                               f"expected {count} value(s), then '>'")
        out = []
        for _ in range(count):
            t, m = tokens.next()
            try:
                if "_" in t:                       # Python would take 1_0 for 10
                    raise ValueError
                v = kind(t)
            except ValueError:
                what = "an integer" if kind is int else "a number"
                hint = (f" (fewer values than '{kw}' announces?)" if t in _SHAPE_KEYWORDS
                        or t == ">" else "")
                raise RunFileError(path, where(m), f"'{kw}' value {t!r}; expected "
                                   f"{what}{hint}") from None
            if kind is float and not np.isfinite(v):
                raise RunFileError(path, where(m), f"'{kw}' value {t!r}; expected a finite number")
            out.append(v)
        return out

    def count_of(kw, n, per):
        (k,) = take(kw, n, 1, int)
        if k < 0:
            raise RunFileError(path, where(n), f"'{kw} {k}'; expected a count >= 0")
        if k * per > tokens.left():
            raise RunFileError(path, where(n), f"'{kw} {k}' announces {k} entries but the file "
                               f"ends inside them, {tokens.left()} values later (truncated?)")
        return k

    while True:
        if not tokens.more():
            raise RunFileError(path, where(start), "the shape block is not closed by '>' "
                               "(truncated?)")
        kw, n = tokens.next()
        if kw == ">":
            break
        if kw.startswith(COMMENT):
            tokens.skip_line(n)
        elif kw == "name":
            if not tokens.more():
                raise RunFileError(path, where(n), "the file ends after 'name' (truncated?)")
            name = tokens.next()[0]
        elif kw == "radius":
            (radius,) = take(kw, n)
        elif kw == "preCompDone":
            if not tokens.more():
                raise RunFileError(path, where(n), "the file ends after 'preCompDone' (truncated?)")
            pcd = tokens.next()[0][0] == "y"      # C++ reads one char
        elif kw == "volume":
            (volume,) = take(kw, n)
        elif kw == "I/m":
            im = np.array(take(kw, n, 3))
        elif kw in ("obb.extent", "obb.center", "obb.e1", "obb.e2", "obb.e3", "position"):
            take(kw, n, 3)
        elif kw == "orientation":
            take(kw, n, 4)
        elif kw in ("OBBtreeLevel", "MCnstep", "fibObbOption"):
            take(kw, n, 1, int)
        elif kw == "nv":
            k = count_of(kw, n, 3)
            vertices = np.array(take(kw, n, 3 * k)).reshape(k, 3)
        elif kw == "ne":
            k = count_of(kw, n, 2)
            edges = np.array(take(kw, n, 2 * k, int), dtype=np.int64).reshape(k, 2)
        elif kw == "nf":
            k = count_of(kw, n, 4)
            faces = []
            for _ in range(k):
                (m,) = take(kw, n, 1, int)
                if m < 3:
                    raise RunFileError(path, where(tokens.line[tokens.i - 1]),
                                       f"a face of {m} vertices; expected 3 or more")
                face = take(kw, n, m, int)
                if min(face) < 0:
                    raise RunFileError(path, where(tokens.line[tokens.i - 1]),
                                       f"a face names vertex {min(face)}; expected indices >= 0")
                faces.append(face)
        # any other word (isSurface, a keyword of a later version) is skipped, as kwParser does
    if name is None:
        raise RunFileError(path, where(start), "the shape block has no 'name'")
    if not radius >= 0:
        raise RunFileError(path, where(start), f"radius {radius}; expected >= 0")
    n_v = len(vertices)
    width = max((len(f) for f in faces), default=3)
    face_array = np.full((len(faces), width), -1, dtype=np.int64)
    for i, f in enumerate(faces):
        face_array[i, : len(f)] = f
    for label, idx in (("an edge", edges.ravel()), ("a face", face_array[face_array >= 0])):
        wrong = idx[(idx < 0) | (idx >= n_v)]
        if wrong.size:
            expected = f"0..{n_v - 1} (nv {n_v})" if n_v else "vertices first (nv 0)"
            raise RunFileError(path, where(start), f"{label} names vertex {int(wrong[0])}; "
                               f"expected {expected}")
    return LibraryShape(name, float(radius), pcd, vertices, edges, face_array,
                        None if volume is None else float(volume), im, start)
