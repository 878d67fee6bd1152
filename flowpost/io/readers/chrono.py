"""Project Chrono DEM-Engine (DEME) sphere files: CSV, one file a frame.

``DEMSolver::WriteSphereFile`` with ``SetOutputFormat("CSV")`` (``DEMDynamicThread::
writeSpheresAsCsv``) writes one row per sphere (every component sphere of every clump, families
excluded by ``DisableFamilyOutput`` left out) under a header of the columns that
``SetOutputContent`` selects, always in this order::

    X,Y,Z,r                       centre and radius (always)
    absv                          ABSV: speed of the sphere's owner (the default content)
    v_x,v_y,v_z                   VEL: the owner's velocity, lab frame
    w_x,w_y,w_z                   ANG_VEL: the owner's angular velocity in its own body frame
    abs_acc                       ABS_ACC
    a_x,a_y,a_z                   ACC
    alpha_x,alpha_y,alpha_z       ANG_ACC
    family                        FAMILY
    <names>                       OWNER_WILDCARD, GEO_WILDCARD: the wildcards' names

(``QUAT``, part of the default content, adds nothing to a sphere file.) The file records no time,
no step, no ids and no masses: a series orders the files by the number in their names
(``DEMdemo_output_0004.csv``) and takes the times from a frame interval the user gives; particles
are matched by order (DEME writes them in the same order while none is added).

What is read: centres, radii and, with ``VEL``, velocities. Not read: ``absv`` (the velocity's
norm), ``w_x w_y w_z`` (body-frame angular velocities, and a sphere file has no orientations to
turn them to the lab frame), accelerations, ``family`` and wildcards. Refused: DEME's clump files
(``WriteClumpFile``: ``X,Y,Z,Qw,Qx,Qy,Qz,clump_type``, centres of clumps whose shapes the file does
not hold), rows of another width than the header, and values that are not finite numbers.
"""

from __future__ import annotations

import io
import math
import os
import pathlib

import numpy as np

from flowpost.io.readers.source import FrameData, FrameInfo, Source
from flowpost.io.schema import RunFileError

__all__ = ["COLUMNS", "DemeSphereSource", "SOURCE"]

#: The columns of a DEME sphere file, in the order ``writeSpheresAsCsv`` writes them (wildcard
#: columns, named by the user, follow).
COLUMNS = ("X", "Y", "Z", "r", "absv", "v_x", "v_y", "v_z", "w_x", "w_y", "w_z", "abs_acc",
           "a_x", "a_y", "a_z", "alpha_x", "alpha_y", "alpha_z", "family")
_REQUIRED = ("X", "Y", "Z", "r")
_VELOCITY = ("v_x", "v_y", "v_z")
_CLUMP = ("X", "Y", "Z", "Qw", "Qx", "Qy", "Qz", "clump_type")
_HEADER_MAX = 1 << 16


def _header_words(head: bytes) -> list[str] | None:
    """The comma-separated names of the first line of ``head``; ``None`` when it is not text."""
    first = head.split(b"\n", 1)[0].rstrip(b"\r")
    try:
        text = first.decode("ascii")
    except UnicodeDecodeError:
        return None
    return [w.strip() for w in text.split(",")]


def _kind(words) -> str | None:
    if words is None:
        return None
    if tuple(words[:4]) == _REQUIRED:
        return "spheres"
    if tuple(words[:8]) == _CLUMP:
        return "clumps"
    return None


class DemeSphereSource(Source):
    """DEM-Engine sphere CSV files: one frame a file; see the module's text."""

    name = "chrono-csv"
    label = "Chrono DEM-Engine sphere CSV (WriteSphereFile)"

    def sniff(self, path: pathlib.Path, head: bytes) -> bool:
        """The first line is a DEME header: ``X,Y,Z,r`` then the optional columns (a sphere
        file), or ``X,Y,Z,Qw,Qx,Qy,Qz,clump_type`` (a clump file, which :meth:`frames` refuses
        by name)."""
        return _kind(_header_words(head)) is not None

    def _header(self, path: pathlib.Path, fh) -> tuple[list[str], int]:
        """The header's names and the byte offset after it, checked."""
        raw = fh.read(_HEADER_MAX)
        end = raw.find(b"\n")
        if end < 0 and len(raw) == _HEADER_MAX:
            raise RunFileError(path, "line 1", f"header is longer than {_HEADER_MAX} bytes; "
                                               "expected a DEM-Engine sphere header (X,Y,Z,r,...)")
        words = _header_words(raw)
        kind = _kind(words)
        if kind == "clumps":
            raise RunFileError(
                path, "line 1",
                "is a DEM-Engine clump file (X,Y,Z,Qw,Qx,Qy,Qz,clump_type: WriteClumpFile): the "
                "centres of clumps whose shapes it does not hold; write the spheres instead "
                "(WriteSphereFile), whose rows flowpost reads")
        if kind is None:
            shown = ",".join(words or [])[:60]
            raise RunFileError(path, "line 1", f"header is {shown!r}; expected a DEM-Engine sphere "
                                               "header starting X,Y,Z,r")
        if len(set(words)) < len(words):
            twice = sorted({w for w in words if words.count(w) > 1})
            raise RunFileError(path, "line 1", f"header names {', '.join(twice)} twice; expected "
                                               "each column once")
        return words, (len(raw) if end < 0 else end + 1)

    def frames(self, path) -> list[FrameInfo]:
        """One frame: key 0, no step, no time; ``n`` is the number of rows after the header
        (trailing blank lines are no rows)."""
        path = pathlib.Path(path)
        with open(path, "rb") as fh:
            _, start = self._header(path, fh)
            size = os.fstat(fh.fileno()).st_size
            fh.seek(start)
            newlines = 0
            while chunk := fh.read(1 << 22):
                newlines += chunk.count(b"\n")
            # where the rows end: the last byte that is not white space
            end, trailing = size, 0
            while end > start:
                lo = max(start, end - 4096)
                fh.seek(lo)
                buf = fh.read(end - lo)
                kept = buf.rstrip(b" \t\r\n")
                trailing += buf.count(b"\n", len(kept))
                if kept:
                    end = lo + len(kept)
                    break
                end = lo
        n = 0 if end <= start else newlines - trailing + 1
        return [FrameInfo(path, 0, None, None, n, "")]

    def read(self, info: FrameInfo) -> FrameData:
        """Centres, radii and (with ``VEL``) velocities of the file's spheres."""
        import pandas as pd

        path = pathlib.Path(info.file)
        with open(path, "rb") as fh:
            words, start = self._header(path, fh)
            fh.seek(start)
            body = fh.read().rstrip(b" \t\r\n")
        k = len(words)
        chars = np.frombuffer(body, np.uint8)
        ends = np.flatnonzero(chars == 10)
        n = 0 if not body else len(ends) + 1
        if n != info.n:
            raise RunFileError(path, "", f"has {n} rows; it had {info.n} when listed (file changed?)")
        used = [words.index(c) for c in (*_REQUIRED, *_VELOCITY) if c in words]
        values = np.empty((0, k))
        if n:
            # every row as wide as the header: its commas, counted per line
            commas = np.flatnonzero(chars == 44)
            per_line = np.diff(np.searchsorted(commas, np.concatenate(([0], ends, [len(chars)]))))
            values = None
            if np.all(per_line == k - 1):
                try:
                    table = pd.read_csv(io.BytesIO(body), header=None, names=range(k),
                                        usecols=used, dtype=np.float64, engine="c",
                                        skip_blank_lines=False, na_filter=False)
                    if len(table) == n:
                        values = np.full((n, k), np.nan)
                        values[:, used] = table[used].to_numpy(dtype=np.float64)
                        if not np.isfinite(values[:, used]).all():
                            values = None
                except (ValueError, pd.errors.ParserError):
                    values = None
            if values is None:
                _name_bad_line(body, words, used, path)
        col = {c: words.index(c) for c in words}
        position = values[:, [col["X"], col["Y"], col["Z"]]]
        radius = values[:, col["r"]].copy()
        bad = np.flatnonzero(~(radius > 0))
        if len(bad):
            raise RunFileError(path, f"line {int(bad[0]) + 2}",
                               f"r is {radius[bad[0]]:g}; expected a radius > 0")
        velocity = None
        if all(c in col for c in _VELOCITY):
            velocity = values[:, [col[c] for c in _VELOCITY]]
        return FrameData(position=position, velocity=velocity, radius=radius)

    def columns(self, path) -> tuple:
        """The header's column names of the file at ``path``."""
        path = pathlib.Path(path)
        with open(path, "rb") as fh:
            return tuple(self._header(path, fh)[0])

    def units_note(self, path) -> str:
        return ("DEM-Engine records no units: the file's numbers are taken as SI (m, m/s); DEME "
                "writes 6 significant digits")


def _name_bad_line(body: bytes, words, used, path):
    """Raise the RunFileError naming the first row that is not as the header says."""
    k = len(words)
    for j, raw in enumerate(body.split(b"\n")):
        line = j + 2
        fields = raw.rstrip(b"\r").split(b",")
        if len(fields) != k:
            raise RunFileError(path, f"line {line}", f"has {len(fields)} values; expected {k} "
                                                     f"(the header's {','.join(words)[:80]})")
        for i in used:
            text = fields[i].strip().decode("ascii", "replace")
            try:
                value = float(text)
            except ValueError:
                raise RunFileError(path, f"line {line}", f"{words[i]} is {text!r}; expected a "
                                                         "number") from None
            if not math.isfinite(value):
                raise RunFileError(path, f"line {line}", f"{words[i]} is {text}; expected a finite "
                                                         "number")
    raise RunFileError(path, "line 2", "rows could not be parsed as numbers")


#: The instance :class:`flowpost.io.readers.series.SeriesRun` uses.
SOURCE = DemeSphereSource()
