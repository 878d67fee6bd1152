"""Rockable's ``conf<i>`` files (and ExaDEM's ``write_conf_rockable`` confs) parsed: the header's
keywords, then the Particles block, one row per body, checked.

A conf is read up to the end of its Particles block, line by line (the interactions that follow
are never loaded); the bodies' values are converted in chunks. What is refused, and what the
values mean, is in the text of the Rockable reader, :mod:`flowpost.io.readers.rockable`.
"""

from __future__ import annotations

import functools
import pathlib
from typing import NamedTuple

import numpy as np

from flowpost.io.readers.rockable_shapes import CACHE, COMMENT, file_key
from flowpost.io.schema import RunFileError

__all__ = ["Conf", "conf_head", "parse_conf"]

_ROW = ("name group cluster homothety pos(3) vel(3) acc(3) Q.w Q.x Q.y Q.z vrot(3) arot(3)")
_N_ROW = 23
_COLUMNS = ("name group cluster homothety pos.x pos.y pos.z vel.x vel.y vel.z acc.x acc.y acc.z "
            "Q.w Q.x Q.y Q.z vrot.x vrot.y vrot.z arot.x arot.y arot.z").split()
# keywords Rockable's saveConf writes in every version and ExaDEM's write_conf_rockable never
_ROCKABLE_ONLY = ("tmax", "interConf")


class Conf(NamedTuple):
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


def conf_head(path) -> Conf:
    return parse_conf(file_key(pathlib.Path(path), "a Rockable conf file"), False)


@functools.lru_cache(maxsize=CACHE)
def parse_conf(key: tuple[str, int, int], values: bool) -> Conf:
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

    def read(self, fh) -> Conf:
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
        return Conf(self.path, first[1], h["time"], h["gravity"], self.density, h["n_driven"],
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
            if not words or words[0].startswith(COMMENT):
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
                if not words or words[0].startswith(COMMENT):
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
