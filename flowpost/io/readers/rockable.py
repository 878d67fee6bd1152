"""Rockable's ``conf<i>`` files, and the Rockable confs that ExaDEM's ``write_conf_rockable`` writes.

Rockable (richefeu/rockable, Laboratoire 3SR) saves its state every ``interConf`` as a text file
``conf<iconf>`` (``Rockable::saveConf``): a header ``Rockable dd-mm-yyyy`` (the format's date:
``29-11-2018`` and ``21-08-2022`` both occur), one keyword and its values a line (``t``, ``dt``,
``density grp rho``, ``gravity gx gy gz``, ``nDriven``, ``shapeFile``, contact-law tables, ...),
then ``Particles N`` and one row per body::

    name group cluster homothety pos(3) vel(3) acc(3) Q.w Q.x Q.y Q.z vrot(3) arot(3)

then ``Interactions``, ``Interfaces`` (not read here). Bodies are sphero-polyhedra of the shape
library ``shapeFile`` (a ``.shp`` file beside the conf: ``<`` ... ``>`` blocks, see
:func:`read_shape_library`). A body of shape S and homothety h has the core vertices
``pos + Q * (h * vertex)``, the sweep (Minkowski) radius ``h * radius``, the mass
``h^3 * volume * density[group]`` and the principal inertia ``h^2 * (I/m) * mass``
(``Particle::GlobVertex``, ``Rockable::loadConf``). The quaternion turns the body frame into the
lab frame and the angular velocity ``vrot`` is in the lab frame (Rockable's ``quat::dot``).

What :data:`SOURCE` gives :class:`flowpost.io.readers.series.SeriesRun`:

- the bodies after the first ``nDriven`` (walls, planes and other driven bodies are never
  particles), their id the index among those bodies (Rockable keeps the order of its bodies
  from one conf to the next); the time ``t`` of the conf, no step;
- one :class:`flowpost.io.ShapeRecord` for each distinct (shape, homothety, density of the
  group) among them (:meth:`RockableSource.shapes`), its vertices, sweep radius, volume and inertia
  scaled by the homothety;
- the file's own units: Rockable has none (:meth:`RockableSource.units_note` says so and
  proposes ``--axes`` from the conf's gravity).

Rows starting with ``#`` in the Particles block are comments; rows starting with ``!`` are
disabled bodies (counted in ``N``, not loaded), as in ``Rockable::loadConf``. ExaDEM's
``write_conf_rockable`` writes the bodies in the order its MPI ranks and grid cells hold them,
which changes between confs, without ids: its confs (recognised by the keywords Rockable always
writes and ExaDEM does not) get no ids, and a note says to read them one at a time.

A conf is read up to the end of its Particles block, line by line (the interactions that follow
are never loaded). Refused, each a :class:`flowpost.io.RunFileError` naming the file and the
line: a body row of other than 23 values, a value that is not a number, a non-finite position,
velocity, quaternion or angular velocity, a homothety <= 0, a quaternion not of unit norm, fewer
or more rows than ``Particles N`` says (a truncated file), ``nDriven`` larger than the block, a
missing or unreadable shape library, a shape the library does not hold, and, for the shapes of
particles (not of walls), ``preCompDone n`` (Rockable computes the mass centre, principal frame,
volume and ``I/m`` of such a shape by Monte Carlo when it loads it) or no ``volume``.
"""

from __future__ import annotations

import functools
import os
import pathlib
import re
from typing import NamedTuple

import numpy as np

from flowpost.io.readers.source import FrameData, FrameInfo, Source
from flowpost.io.schema import RunFileError, ShapeRecord

__all__ = ["SOURCE", "LibraryShape", "RockableSource", "read_shape_library"]

_HEADER = re.compile(rb"\A\s*Rockable[ \t]+(\d{1,2}-\d{1,2}-\d{4})\b")
_COMMENT = ("/", "#", "!")            # what kwParser skips to the end of the line
_ROW = ("name group cluster homothety pos(3) vel(3) acc(3) Q.w Q.x Q.y Q.z vrot(3) arot(3)")
_N_ROW = 23
_COLUMNS = ("name group cluster homothety pos.x pos.y pos.z vel.x vel.y vel.z acc.x acc.y acc.z "
            "Q.w Q.x Q.y Q.z vrot.x vrot.y vrot.z arot.x arot.y arot.z").split()
_SHAPE_KEYWORDS = {"name", "radius", "preCompDone", "volume", "I/m", "obb.extent", "obb.center",
                   "obb.e1", "obb.e2", "obb.e3", "position", "orientation", "OBBtreeLevel",
                   "MCnstep", "fibObbOption", "isSurface", "nv", "ne", "nf"}
# keywords Rockable's saveConf writes in every version and ExaDEM's write_conf_rockable never
_ROCKABLE_ONLY = ("tmax", "interConf")
_CACHE = 4                            # confs and libraries kept parsed (a series reads in order)


# -- the shape library ----------------------------------------------------------------------------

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


def _file_key(path: pathlib.Path, role: str, named_by: str = "") -> tuple[str, int, int]:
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
    key = _file_key(pathlib.Path(path), "a Rockable shape library (.shp)", named_by)
    return _library(key, named_by)


@functools.lru_cache(maxsize=_CACHE)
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
        if kw.startswith(_COMMENT):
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


# -- the conf file --------------------------------------------------------------------------------

class _Conf(NamedTuple):
    """What a conf says, its particle values (``values=True``) or only their count."""

    path: str
    version: str
    time: float | None
    gravity: np.ndarray | None
    density: dict
    n_driven: int
    driven: tuple                 # names of the driven bodies
    shape_file: str | None        # as written
    shape_line: int
    periodic: bool
    by_rockable: bool             # written by Rockable's saveConf (keeps the body order)
    n: int                        # particles (bodies after the driven ones)
    names: tuple | None           # (n,) shape names
    group: np.ndarray | None      # (n,) int64
    lines: np.ndarray | None      # (n,) int64, the row of each particle
    values: np.ndarray | None     # (n, 20) homothety pos vel acc Q vrot arot


def _conf_head(path) -> _Conf:
    return _parse_conf(_file_key(pathlib.Path(path), "a Rockable conf file"), False)


@functools.lru_cache(maxsize=_CACHE)
def _parse_conf(key: tuple[str, int, int], values: bool) -> _Conf:
    """Read a conf up to the end of its Particles block (what follows, the interactions, is
    never read): the header's keywords, then the bodies, converted in chunks (``values``)."""
    path = key[0]
    try:
        with open(path, "rb") as fh:
            return _ConfReader(path, values).read(fh)
    except OSError as exc:
        raise RunFileError(path, "", f"cannot be read ({exc.strerror or exc}); expected a "
                           "Rockable conf file") from None


class _ConfReader:
    """The state of one reading of a conf, line by line."""

    CHUNK = 4096                   # body rows converted at a time

    def __init__(self, path: str, values: bool):
        self.path, self.values = path, values
        self.head = dict(time=None, gravity=None, n_driven=0, shape_file=None, shape_line=0)
        self.density, self.periodic, self.seen = {}, False, set()
        self.names, self.groups, self.lines, self.chunks, self.driven = [], [], [], [], []
        self.pending: list[tuple[int, list[str]]] = []
        self.ended = True

    def bad(self, n, what):
        return RunFileError(self.path, f"line {n}", what)

    def rows(self, fh):
        for n, raw in enumerate(fh, 1):
            if b"\0" in raw:
                raise self.bad(n, "holds a NUL byte; expected the text of a Rockable conf file")
            self.ended = raw.endswith(b"\n")
            yield n, raw.decode("utf-8", errors="replace").split()

    def read(self, fh) -> _Conf:
        rows = self.rows(fh)
        first, top = None, 1
        for n, words in rows:
            if words:
                first, top = words, n
                break
        if first is None or len(first) < 2 or first[0] != "Rockable":
            shown = " ".join(first or [])[:40]
            raise self.bad(top, f"begins {shown!r}; expected 'Rockable dd-mm-yyyy' "
                           "(a Rockable conf file)")
        start, total = self.header(rows)
        self.block(rows, start, total)
        h = self.head
        n = len(self.names)
        if n and h["shape_file"] is None:
            raise RunFileError(self.path, "", "has no 'shapeFile' line before its Particles "
                               "block; expected the name of the shape library (.shp)")
        vals = group = lines = names = None
        if self.values:
            vals = (np.concatenate(self.chunks) if self.chunks
                    else np.zeros((0, _N_ROW - 3)))
            group = np.array(self.groups, dtype=np.int64)
            lines = np.array(self.lines, dtype=np.int64)
            names = tuple(self.names)
            _check_values(self.path, vals, lines, group)
        return _Conf(self.path, first[1], h["time"], h["gravity"], self.density, h["n_driven"],
                     tuple(self.driven), h["shape_file"], h["shape_line"], self.periodic,
                     all(k in self.seen for k in _ROCKABLE_ONLY), n, names, group, lines, vals)

    def numbers(self, n, words, count, kind=float):
        if len(words) < count + 1:
            raise self.bad(n, f"'{words[0]}' has {len(words) - 1} value(s); expected {count}")
        try:
            if any("_" in w for w in words[1: count + 1]):
                raise ValueError
            out = [kind(w) for w in words[1: count + 1]]
        except ValueError:
            what = "integer" if kind is int else "number"
            raise self.bad(n, f"'{' '.join(words[: count + 1])}': expected {count} {what}(s) "
                           f"after '{words[0]}'") from None
        if kind is float and not np.all(np.isfinite(out)):
            raise self.bad(n, f"'{' '.join(words[: count + 1])}': expected finite numbers")
        return out

    def header(self, rows) -> tuple[int, int]:
        """The keywords up to ``Particles N``: (its line, N)."""
        h = self.head
        for n, words in rows:
            if not words or words[0].startswith(_COMMENT):
                continue
            kw = words[0]
            self.seen.add(kw)
            if kw == "Particles":
                try:
                    total = int(words[1]) if len(words) == 2 and "_" not in words[1] else -1
                except ValueError:
                    total = -1
                if total < 0:
                    raise self.bad(n, f"'{' '.join(words)[:40]}'; expected 'Particles N', N the "
                                   "number of bodies")
                return n, total
            if kw == "t":
                (h["time"],) = self.numbers(n, words, 1)
            elif kw == "gravity":
                h["gravity"] = np.array(self.numbers(n, words, 3))
            elif kw == "density":
                group, rho = self.numbers(n, words, 2)
                if group != int(group) or group < 0 or not rho > 0:
                    raise self.bad(n, f"'{' '.join(words)}'; expected 'density GROUP RHO', GROUP "
                                   "an integer >= 0 and RHO > 0")
                self.density[int(group)] = rho
            elif kw == "nDriven":
                (k,) = self.numbers(n, words, 1, int)
                if k < 0:
                    raise self.bad(n, f"nDriven {k}; expected an integer >= 0")
                h["n_driven"] = k
            elif kw == "shapeFile":
                if len(words) < 2:
                    raise self.bad(n, "'shapeFile' names no file; expected 'shapeFile NAME'")
                h["shape_file"], h["shape_line"] = words[1], n
            elif kw in ("periodicity", "usePeriodicCell"):
                try:
                    self.periodic |= any(float(w) != 0 for w in words[1:4])
                except ValueError:
                    raise self.bad(n, f"'{' '.join(words)}'; expected numbers after "
                                   f"'{kw}'") from None
        raise RunFileError(self.path, "", "has no 'Particles N' line; expected the bodies' "
                           "block of a Rockable conf file")

    def block(self, rows, start: int, total: int) -> None:
        """The N rows of the block ('!' rows are disabled bodies, counted in N; '#' rows and
        blank lines are not counted), then a look at the next line."""
        counted, n, n_bodies = 0, start, 0
        n_driven = self.head["n_driven"]
        short, more = None, False
        for n, words in rows:
            if short is not None:                # a short row: is it the end of the file?
                if words:
                    more = True
                    break
                continue
            if counted == total:
                # a body row where the block should have ended: N does not count every body
                if not words or words[0].startswith(_COMMENT):
                    continue
                if len(words) == _N_ROW:
                    raise self.bad(n, f"a body row after the {total} bodies of 'Particles "
                                   f"{total}' (line {start}); expected the next block "
                                   "(Interactions)")
                break
            if not words or words[0].startswith("#"):
                continue
            counted += 1
            if words[0].startswith("!"):
                continue
            if len(words) != _N_ROW:
                short = (n, counted, len(words))
                continue
            if not self.ended:                   # Rockable ends every row, and its file
                raise self.bad(n, f"the file ends inside body {counted} of the Particles block "
                               f"(line {start}), without its end of line; truncated?")
            if n_bodies < n_driven:
                self.driven.append(words[0])
            else:
                self.names.append(words[0])
                if self.values:
                    self.pending.append((n, words))
                    if len(self.pending) == self.CHUNK:
                        self.convert()
                else:
                    self.lines.append(n)
            n_bodies += 1
        if short is not None:
            m, k, got = short
            cut = "" if more else " (the file ends there: truncated?)"
            raise self.bad(m, f"body {k} of the Particles block (line {start}) has {got} values; "
                           f"expected {_N_ROW} ({_ROW}){cut}")
        if counted < total:
            raise self.bad(n, f"the file ends after {counted} of the {total} bodies of the "
                           f"Particles block (line {start}); truncated?")
        if n_driven > n_bodies:
            raise self.bad(start, f"nDriven is {n_driven} but the block has {n_bodies} bodies; "
                           f"expected nDriven <= {n_bodies}")
        if self.values:
            self.convert()

    def convert(self) -> None:
        """The pending rows as numbers: group, cluster (integers) and the 20 values."""
        if not self.pending:
            return
        try:
            if any("_" in x for _, w in self.pending for x in w[1:]):   # float() takes 1_0
                raise ValueError
            groups = np.array([w[1] for _, w in self.pending], dtype=np.int64)
            np.array([w[2] for _, w in self.pending], dtype=np.int64)
            vals = np.array([w[3:] for _, w in self.pending], dtype=np.float64)
        except ValueError:
            m, w, col = next((m, w, j) for m, w in self.pending for j in range(1, _N_ROW)
                             if not _is_number(w[j], j <= 2))
            raise self.bad(m, f"{_COLUMNS[col]} is {w[col]!r}; expected "
                           f"{'an integer' if col <= 2 else 'a number'}") from None
        self.groups.extend(groups.tolist())
        self.lines.extend(m for m, _ in self.pending)
        self.chunks.append(vals)
        self.pending = []


def _is_number(text: str, integer: bool) -> bool:
    if "_" in text:
        return False
    try:
        int(text) if integer else float(text)
    except ValueError:
        return False
    return True


def _check_values(path, vals, lines, group):
    """Finite values where flowpost uses them, a homothety > 0, unit quaternions."""
    used = np.r_[0:7, 10:17]                     # homothety, pos, vel, Q, vrot
    bad_rows = ~np.all(np.isfinite(vals[:, used]), axis=1)
    if bad_rows.any():
        k = int(np.argmax(bad_rows))
        raise RunFileError(path, f"line {lines[k]}", "a homothety, position, velocity, "
                           "quaternion or angular velocity that is not finite; expected numbers")
    h = vals[:, 0]
    if np.any(h <= 0):
        k = int(np.argmax(h <= 0))
        raise RunFileError(path, f"line {lines[k]}", f"homothety {h[k]:g}; expected > 0")
    if np.any(group < 0):
        k = int(np.argmax(group < 0))
        raise RunFileError(path, f"line {lines[k]}", f"group {group[k]}; expected >= 0")
    norm = np.linalg.norm(vals[:, 10:14], axis=1)
    off = np.abs(norm - 1.0) > 1e-4
    if off.any():
        k = int(np.argmax(off))
        raise RunFileError(path, f"line {lines[k]}", f"quaternion (Q.w Q.x Q.y Q.z) of norm "
                           f"{norm[k]:.6g}; expected a unit quaternion")


def _library_of(conf: _Conf) -> tuple[pathlib.Path, dict[str, LibraryShape]]:
    """The conf's shape library: ``shapeFile`` relative to the conf's folder; as Rockable's
    ``loadShapes``, a file of that name in the conf's own folder first."""
    folder = pathlib.Path(conf.path).parent
    given = pathlib.Path(conf.shape_file)
    candidates = [folder / given.name, given if given.is_absolute() else folder / given]
    found = next((c for c in candidates if c.exists()), None)
    where = f"line {conf.shape_line}"
    if found is None:
        raise RunFileError(conf.path, where, f"shapeFile {conf.shape_file!r}: no such file "
                           f"(looked for {candidates[0]}" +
                           (f" and {candidates[1]})" if candidates[1] != candidates[0] else ")") +
                           "; expected the shape library (.shp) beside the conf")
    named_by = f"the shape library named by {pathlib.Path(conf.path).name} ({where}) "
    return found, read_shape_library(found, named_by)


def _record(shape: LibraryShape, h: float, rho: float | None, shp: pathlib.Path) -> ShapeRecord:
    mass = h**3 * shape.volume * rho if rho is not None else np.nan
    inertia = (h**2 * shape.inertia_mass * mass if shape.inertia_mass is not None
               else np.full(3, np.nan))
    name = shape.name if abs(h - 1.0) < 1e-12 else f"{shape.name} x{h:.6g}"
    try:
        return ShapeRecord(name, h * shape.vertices, shape.edges, shape.faces, h * shape.radius,
                           h**3 * shape.volume, inertia)
    except ValueError as exc:
        raise RunFileError(shp, f"line {shape.line} (shape {shape.name!r})", str(exc)) from None


def _check_shape(shape: LibraryShape, shp: pathlib.Path) -> None:
    where = f"line {shape.line} (shape {shape.name!r})"
    if not shape.pre_comp_done:
        raise RunFileError(shp, where, "preCompDone n: its vertices are not yet about its mass "
                           "centre in its principal frame, nor its volume and I/m computed "
                           "(Rockable does it when it loads the library); expected preCompDone "
                           "y (compute them with Rockable's shapeSurvey and save the library)")
    if shape.volume is None or not shape.volume > 0:
        raise RunFileError(shp, where, f"volume {shape.volume}; expected the volume of the "
                           "rounded body, > 0")
    if len(shape.vertices) == 0:
        raise RunFileError(shp, where, "nv 0; expected the vertices of the shape")
    if shape.inertia_mass is not None and np.any(shape.inertia_mass < 0):
        raise RunFileError(shp, where, f"I/m {' '.join(f'{x:g}' for x in shape.inertia_mass)}; "
                           "expected moments of inertia per mass >= 0")


@functools.lru_cache(maxsize=_CACHE)
def _species(key: tuple[str, int, int]):
    """(shape index (n,), ShapeRecord list, mass (n,)) of one conf's particles."""
    conf = _parse_conf(key, True)
    if conf.n == 0:
        return np.zeros(0, np.int64), [], np.zeros(0)
    shp, library = _library_of(conf)
    h = conf.values[:, 0]
    index: dict[tuple, int] = {}
    species = np.empty(conf.n, dtype=np.int64)
    records, mass = [], np.empty(conf.n)
    checked = set()
    for k, (name, hk, g) in enumerate(zip(conf.names, h.tolist(), conf.group.tolist(),
                                          strict=True)):
        shape = library.get(name)
        if shape is None:
            raise RunFileError(conf.path, f"line {conf.lines[k]}", f"shape {name!r} is not in "
                               f"{shp} (it has {', '.join(sorted(library)[:8])}"
                               f"{', ...' if len(library) > 8 else ''})")
        if name not in checked:
            _check_shape(shape, shp)
            checked.add(name)
        rho = conf.density.get(g)
        key_k = (name, hk, rho)
        s = index.get(key_k)
        if s is None:
            s = index[key_k] = len(records)
            records.append(_record(shape, hk, rho, shp))
        species[k] = s
        mass[k] = hk**3 * shape.volume * rho if rho is not None else np.nan
    return species, records, mass


def _axes_hint(gravity) -> str:
    """``--axes`` that puts flowpost's Y against the conf's gravity, as a rotation (a mirror
    would turn the bodies into their mirror images, exact only for symmetric shapes)."""
    g = None if gravity is None else np.asarray(gravity, dtype=np.float64)
    if g is None or not np.linalg.norm(g) > 0:
        return "no gravity in the conf: choose --axes FLOW,UP,LATERAL yourself"
    k = int(np.argmax(np.abs(g)))
    up = np.zeros(3)
    up[k] = -np.sign(g[k])
    others = [a for a in range(3) if a != k]
    tangent = np.abs(g[others])
    flow_axis = others[int(np.argmax(tangent))] if tangent.max() > 1e-9 * np.abs(g[k]) else others[0]
    flow = np.zeros(3)
    flow[flow_axis] = -1.0 if g[flow_axis] < 0 else 1.0
    lateral = np.cross(flow, up)               # X x Y = Z: a right-handed frame

    def name(v):
        a = int(np.argmax(np.abs(v)))
        return ("-" if v[a] < 0 else "") + "xyz"[a]

    axes = f"{name(flow)},{name(up)},{name(lateral)}"
    g_text = " ".join(f"{x:g}" for x in g)
    tilt = np.degrees(np.arccos(min(1.0, abs(g[k]) / np.linalg.norm(g))))
    along = (f"along {'-' if g[k] < 0 else '+'}{'xyz'[k]}" if tilt < 1e-6 else
             f"{tilt:.3g} degrees from {'-' if g[k] < 0 else '+'}{'xyz'[k]}, so no axis is "
             "vertical")
    flow_text = "" if tangent.max() > 1e-9 * np.abs(g[k]) else (
        f" (flow along {name(flow)} assumed: name yours first)")
    return (f"gravity {g_text} ({along}): --axes {axes} puts Y up without mirroring the "
            f"bodies{flow_text}")


class RockableSource(Source):
    """Rockable ``conf<i>`` files (and ExaDEM's ``write_conf_rockable``), see the module."""

    name = "rockable-conf"
    label = "Rockable conf file (conf<i>) with its .shp shape library"

    def sniff(self, path: pathlib.Path, head: bytes) -> bool:
        return _HEADER.match(head) is not None

    def frames(self, path: pathlib.Path) -> list[FrameInfo]:
        conf = _conf_head(path)
        return [FrameInfo(pathlib.Path(path), 0, None, conf.time, conf.n, "")]

    def read(self, info: FrameInfo) -> FrameData:
        key = _file_key(pathlib.Path(info.file), "a Rockable conf file")
        conf = _parse_conf(key, True)
        species, _, mass = _species(key)
        v = conf.values
        q = v[:, 10:14] / np.linalg.norm(v[:, 10:14], axis=1, keepdims=True)
        ids = np.arange(conf.n, dtype=np.int64) if conf.by_rockable else None
        return FrameData(position=v[:, 1:4].copy(), id=ids, velocity=v[:, 4:7].copy(),
                         angular_velocity=v[:, 14:17].copy(), orientation=q, radius=None,
                         mass=mass.copy(), shape=species.copy())

    def shapes(self, path: pathlib.Path) -> list:
        """One :class:`flowpost.io.ShapeRecord` for each distinct (shape, homothety, density of
        the group) of the conf's particles, in the order they first appear; :meth:`read`'s
        ``shape`` indexes this list. Every conf of a Rockable run gives the same list (each body
        keeps its shape, homothety and group)."""
        return list(_species(_file_key(pathlib.Path(path), "a Rockable conf file"))[1])

    def units_note(self, path: pathlib.Path) -> str:
        conf = _conf_head(path)
        return f"the conf's own (Rockable has no unit system); {_axes_hint(conf.gravity)}"

    def keeps_order(self, path: pathlib.Path) -> bool:
        """Whether the bodies of ``path`` keep their order from one conf to the next (Rockable's
        saveConf: yes; ExaDEM's write_conf_rockable, which writes no ids: no, so that a series of
        its confs cannot match its particles)."""
        return _conf_head(path).by_rockable

    def notes(self, path: pathlib.Path) -> list[str]:
        """What a user should know about how ``path`` was read, one sentence each."""
        conf = _conf_head(path)
        out = []
        if conf.n_driven:
            names = sorted(set(conf.driven))
            names = ", ".join(names[:6]) + (", ..." if len(names) > 6 else "")
            which = ("the first body ({}), a wall or driven body, is" if conf.n_driven == 1 else
                     f"the first {conf.n_driven} bodies ({{}}), walls or driven bodies, are")
            out.append(f"nDriven {conf.n_driven}: {which.format(names)} excluded; "
                       f"{conf.n} particles")
        if not conf.by_rockable:
            out.append("not written by Rockable's saveConf (no 'tmax'/'interConf': ExaDEM's "
                       "write_conf_rockable?): the bodies have no ids and their order may "
                       "change between confs, so read one conf at a time")
        if conf.n and not conf.density:
            out.append("no 'density' in the conf: masses unknown")
        if conf.periodic:
            out.append("the conf declares a periodic cell: positions are as written, not unwrapped")
        return out


#: The instance :mod:`flowpost.io.readers.series` lists.
SOURCE = RockableSource()
