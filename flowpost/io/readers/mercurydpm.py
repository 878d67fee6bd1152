"""MercuryDPM ``.data`` files (the XBalls format), read block by block, and their ``.ene`` energies.

A ``.data`` file holds one block per saved time step (``dataFile`` of ``FileType::ONE_FILE``, the
default; ``MULTIPLE_FILES`` writes one block to each of ``name.data.0``, ``name.data.1``, ...).
``DPMBase::outputXBallsData`` writes, for a 3-D run (``setSystemDimensions(3)``)::

    N t xmin ymin zmin xmax ymax zmax
    x y z vx vy vz r alpha beta gamma omegax omegay omegaz info      (N rows, 14 values)

(``DPMBase::outputXBallsDataParticle``, format 14): the centre, the velocity, the radius (0 for
a clump's master particle), the orientation as Euler angles (``Quaternion::getEuler``: roll,
pitch, yaw), the angular velocity in the lab frame and ``BaseParticle::getInfo`` (the species id
unless the driver set another value). A 2-D run (format 8) writes ``N t xmin ymin xmax ymax``
and rows ``x y vx vy r angle -omegaz info``. The file has no particle ids (particles are in
the particle handler's order, which is stable while none is inserted or deleted), no masses and no
units.

What is read: the centre, the velocity, the radius and the angular velocity of every particle of a
3-D run. Not read: the Euler angles (a sphere's orientation changes no analysis of flowpost, and
MercuryDPM's angles cannot be inverted at pitch = +-90 degrees) and ``info``. Refused: 2-D and 1-D
runs (flowpost's envelopes, solid fractions and volumes are 3-D), a radius that is not > 0 (a
clump's master particle, written with radius 0) and values that are not finite numbers.

The file is indexed in one pass (:meth:`MercuryDataSource.frames`: each block's header is parsed,
its rows are skipped by counting newlines with numpy, never holding more than one block's bytes),
and a block is parsed when :meth:`MercuryDataSource.read` asks for it.

The ``.ene`` file beside it (same name; ``DPMBase::writeEneTimeStep``) has one row per saved time
step, under a header line::

    time gravitEnergy traKineticEnergy rotKineticEnergy elasticEnergy centerOfMassX
    centerOfMassY centerOfMassZ [collisions]

(``collisions``, the number of interactions, in newer MercuryDPM versions), where the
gravitational energy is ``-g . sum(m x)``; :meth:`MercuryDataSource.energies` gives its energies.
"""

from __future__ import annotations

import io
import math
import mmap
import os
import pathlib
import re

import numpy as np

from flowpost.io.readers.source import FrameData, FrameInfo, Source
from flowpost.io.schema import RunFileError

__all__ = ["ENE_COLUMNS", "MercuryDataSource", "SOURCE", "read_ene"]

_HEADER_3D = "N t xmin ymin zmin xmax ymax zmax"
_HEADER_2D = "N t xmin ymin xmax ymax"
_ROW_3D = ("x", "y", "z", "vx", "vy", "vz", "r", "alpha", "beta", "gamma",
           "omegax", "omegay", "omegaz", "info")
_ROW_2D = ("x", "y", "vx", "vy", "r", "angle", "omega", "info")
_COUNT = re.compile(rb"\d+\Z")
_CHUNK_MAX = 1 << 26            # bytes scanned at once when skipping a block's rows (64 MiB)
_LINE_MAX = 4096                # the longest block header
_NOT_SPACE = re.compile(rb"\S")
_SPACE = np.zeros(256, bool)
_SPACE[list(b" \t\r\n\v\f")] = True

#: The ``.ene`` columns MercuryDPM writes, in order, and the names :meth:`energies` gives the
#: energies among them (``None``: not an energy).
ENE_COLUMNS = {
    "time": None,
    "gravitEnergy": "potential",
    "traKineticEnergy": "kinetic_translation",
    "rotKineticEnergy": "kinetic_rotation",
    "elasticEnergy": "elastic",
    "centerOfMassX": None,
    "centerOfMassY": None,
    "centerOfMassZ": None,
    "collisions": None,
}
_ENE_WORDS = {
    "potential": "gravitational potential energy, -g . sum(m x) (MercuryDPM gravitEnergy)",
    "kinetic_translation": "translational kinetic energy (MercuryDPM traKineticEnergy)",
    "kinetic_rotation": "rotational kinetic energy (MercuryDPM rotKineticEnergy)",
    "elastic": "elastic energy stored in the contacts (MercuryDPM elasticEnergy)",
}


def _is_number(word: bytes) -> bool:
    try:
        float(word)
    except ValueError:
        return False
    return True


def _header_kind(words) -> int | None:
    """The dimension (3 or 2) a block header's words say, or ``None`` when they are no header:
    6 or 8 numbers, the first a count."""
    if len(words) not in (6, 8) or not _COUNT.match(words[0]):
        return None
    if not all(_is_number(w) for w in words[1:]):
        return None
    return 3 if len(words) == 8 else 2


def _sniff(head: bytes) -> int | None:
    """The dimension of the MercuryDPM ``.data`` file whose first bytes are ``head`` (3 or 2),
    or ``None`` when it is not one: a block header, then rows of the header's width (14 or 8
    numbers) or the next header, as far as ``head`` goes."""
    lines = head.split(b"\n")
    if len(head) >= 4096:
        lines = lines[:-1]          # the last line may be cut
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        return None
    first = lines[0].split()
    dim = _header_kind(first)
    if dim is None:
        return None
    width = 14 if dim == 3 else 8
    i, n = 1, int(first[0])
    while i < len(lines):
        if n > 0:
            words = lines[i].split()
            if len(words) != width or not all(_is_number(w) for w in words):
                return None
            n -= 1
        else:
            words = lines[i].split()
            if _header_kind(words) != dim:
                return None
            n = int(words[0])
        i += 1
    return dim


def _skip_lines(mm, pos: int, n: int, size: int, guess: float):
    """The byte offset after ``n`` lines from ``pos`` and how many lines there were (fewer than
    ``n`` only at the end of the file); scans at most one block's bytes at a time."""
    found = 0
    while found < n:
        if pos >= size:
            return size, found
        want = int(min(size - pos, max(4096, (n - found) * guess * 1.25), _CHUNK_MAX))
        buf = np.frombuffer(mm[pos:pos + want], np.uint8)
        newlines = np.flatnonzero(buf == 10)
        if len(newlines) >= n - found:
            return pos + int(newlines[n - found - 1]) + 1, n
        found += len(newlines)
        if pos + want >= size:
            # a last line without its newline
            tail = buf[newlines[-1] + 1:] if len(newlines) else buf
            if len(tail) and not _SPACE[tail].all():
                found += 1
            return size, found
        pos += want
    return pos, found


def _line(mm, pos: int, size: int, path, line_no):
    """The header line starting at ``pos`` (bytes, without its newline) and the offset after it;
    a line longer than any header (a damaged or binary file) is refused."""
    end = mm.find(b"\n", pos, pos + _LINE_MAX)
    if end < 0:
        if size - pos > _LINE_MAX:
            raise RunFileError(path, f"line {line_no}", f"is longer than {_LINE_MAX} bytes; "
                                                        f"expected a block header '{_HEADER_3D}'")
        end = size
    return mm[pos:end], end + 1


def _refuse_2d(path, line_no):
    raise RunFileError(
        path, f"line {line_no}",
        f"is a MercuryDPM 2-D (or 1-D) run (block header '{_HEADER_2D}', rows of 8 values "
        f"'{' '.join(_ROW_2D)}'); flowpost analyses 3-D flows: run it with "
        "setSystemDimensions(3)")


def _parse_header(words, path, line_no):
    """(N, t) of a 3-D block header, refusing anything else with the line."""
    kind = _header_kind(words)
    if kind == 2:
        _refuse_2d(path, line_no)
    if kind is None:
        text = b" ".join(words).decode("ascii", "replace")[:60]
        hint = ""
        if len(words) == 14:
            hint = " (a row where a block header was expected: rows missing from the block above?)"
        raise RunFileError(path, f"line {line_no}",
                           f"is {text!r} ({len(words)} values); expected a block header "
                           f"'{_HEADER_3D}' (8 numbers, N a count){hint}")
    t = float(words[1])
    if not math.isfinite(t):
        raise RunFileError(path, f"line {line_no}", f"block time is {t}; expected a finite number")
    return int(words[0]), t


def _parse_rows(raw: bytes, n: int, first_line: int, path) -> np.ndarray:
    """The (n, 14) values of a block's rows, naming the line of the first bad one."""
    import pandas as pd

    k = len(_ROW_3D)
    if n == 0:
        return np.empty((0, k))
    try:
        # without na_filter, a short row or a word that is not a number raises, a long row too
        table = pd.read_csv(io.BytesIO(raw), sep=r"\s+", header=None, names=range(k),
                            dtype=np.float64, engine="c", index_col=False,
                            skip_blank_lines=False, na_filter=False)
        values = table.to_numpy(dtype=np.float64)
        if values.shape == (n, k) and np.isfinite(values).all():
            return values
    except (ValueError, pd.errors.ParserError):
        pass
    # slow path, only to say which line is wrong
    for j, raw_line in enumerate(raw.splitlines()):
        words = raw_line.split()
        line = first_line + j
        if len(words) != k:
            raise RunFileError(path, f"line {line}",
                               f"has {len(words)} values; expected {k} ({' '.join(_ROW_3D)})")
        for name, word in zip(_ROW_3D, words, strict=True):
            try:
                value = float(word)
            except ValueError:
                raise RunFileError(path, f"line {line}", f"{name} is {word.decode('ascii', 'replace')!r}; "
                                                         "expected a number") from None
            if not math.isfinite(value):
                raise RunFileError(path, f"line {line}", f"{name} is {value}; expected a finite number")
    raise RunFileError(path, f"line {first_line}", "block rows could not be parsed as numbers")


class MercuryDataSource(Source):
    """MercuryDPM ``.data`` files: one frame per block; see the module's text."""

    name = "mercurydpm-data"
    label = "MercuryDPM .data file"

    def sniff(self, path: pathlib.Path, head: bytes) -> bool:
        """A block header of 8 (3-D) or 6 (2-D) numbers whose first is a count, followed by rows
        of 14 (or 8) numbers and further headers, as far as ``head`` goes. 2-D files are
        recognised so that :meth:`frames` can refuse them by name."""
        return _sniff(head) is not None

    def frames(self, path) -> list[FrameInfo]:
        """Every block of the file: key = the byte offset of its header, time = its ``t``,
        ``where`` = its header's line."""
        path = pathlib.Path(path)
        out = []
        with open(path, "rb") as fh:
            size = os.fstat(fh.fileno()).st_size
            if size == 0:
                raise RunFileError(path, "", f"is empty; expected MercuryDPM .data blocks "
                                             f"('{_HEADER_3D}' then N rows)")
            with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
                pos, line_no, guess = 0, 1, 200.0
                while pos < size:
                    header, after = _line(mm, pos, size, path, line_no)
                    words = header.split()
                    if not words:
                        if _NOT_SPACE.search(mm, pos) is None:      # trailing blank lines
                            break
                        raise RunFileError(path, f"line {line_no}",
                                           f"is blank; expected a block header '{_HEADER_3D}'")
                    n, t = _parse_header(words, path, line_no)
                    stop, got = _skip_lines(mm, after, n, size, guess)
                    if got < n:
                        raise RunFileError(path, f"line {line_no}",
                                           f"block at t = {t:g} says {n} particles; the file ends "
                                           f"after {got} of their rows (truncated?)")
                    if n:
                        guess = max(16.0, (stop - after) / n)
                    out.append(FrameInfo(path, pos, None, t, n, f"line {line_no}"))
                    line_no += 1 + n
                    pos = stop
        if not out:
            raise RunFileError(path, "", f"holds no block; expected '{_HEADER_3D}' then N rows")
        return out

    def read(self, info: FrameInfo) -> FrameData:
        """The particles of one block: position, velocity, radius and angular velocity (lab
        frame); no ids (the file has none), no masses, no orientations."""
        path = pathlib.Path(info.file)
        line_no = int(info.where.split()[-1]) if info.where.startswith("line ") else 1
        with open(path, "rb") as fh:
            size = os.fstat(fh.fileno()).st_size
            if not 0 <= info.key < size:
                raise RunFileError(path, info.where, f"block at byte {info.key} is beyond the end "
                                                     f"of the file ({size} bytes): it changed since "
                                                     "it was indexed")
            with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
                header, after = _line(mm, info.key, size, path, line_no)
                n, _ = _parse_header(header.split(), path, line_no)
                if n != info.n:
                    raise RunFileError(path, info.where, f"block says {n} particles; it said "
                                                         f"{info.n} when indexed (file changed?)")
                stop, got = _skip_lines(mm, after, n, size, 200.0)
                if got < n:
                    raise RunFileError(path, info.where, f"block says {n} particles; the file ends "
                                                         f"after {got} of their rows (truncated?)")
                raw = mm[after:stop]
        values = _parse_rows(raw, n, line_no + 1, path)
        radius = values[:, 6].copy()
        bad = np.flatnonzero(~(radius > 0))
        if len(bad):
            j = int(bad[0])
            what = (" (MercuryDPM writes a clump's master particle with radius 0; flowpost reads "
                    "spheres)" if radius[j] == 0 else "")
            raise RunFileError(path, f"line {line_no + 1 + j}",
                               f"radius is {radius[j]:g}; expected > 0{what}")
        return FrameData(position=values[:, 0:3].copy(), velocity=values[:, 3:6].copy(),
                         angular_velocity=values[:, 10:13].copy(), radius=radius)

    def columns(self, path) -> tuple:
        """The row columns of a 3-D ``.data`` file (the format fixes them)."""
        return _ROW_3D

    def units_note(self, path) -> str:
        return ("MercuryDPM records no units: the file's numbers are taken as SI (m, s, m/s, "
                "rad/s); a run in scaled units reads in those units")

    # -- energies -------------------------------------------------------------------------------

    @staticmethod
    def ene_path(path) -> pathlib.Path:
        """Where the ``.ene`` file of the ``.data`` file ``path`` is: the same name with ``.ene``
        (``flow.data`` and ``flow.data.12`` -> ``flow.ene``)."""
        path = pathlib.Path(path)
        name = path.name
        at = name.rfind(".data")
        stem = name[:at] if at > 0 else path.stem
        return path.with_name(stem + ".ene")

    def energies(self, path):
        """The energies of the ``.ene`` file beside the ``.data`` file ``path``, or ``None`` when
        there is none.

        Returns
        -------
        xarray.Dataset over ``time`` (s, the ``.ene`` file's own times) or None
            ``potential`` (gravitEnergy), ``kinetic_translation`` (traKineticEnergy),
            ``kinetic_rotation`` (rotKineticEnergy) and ``elastic`` (elasticEnergy), in the
            file's units (J for an SI run). MercuryDPM writes a row each time it writes a
            ``.data`` block, so the times are most often the blocks' times.

        Raises
        ------
        flowpost.io.RunFileError
            The ``.ene`` file is damaged (a row of the wrong width, a value that is not a
            number, times that go back), naming it and the line.
        """
        ene = self.ene_path(path)
        if not ene.is_file():
            return None
        return read_ene(ene)


def read_ene(path):
    """A MercuryDPM ``.ene`` file as an xarray.Dataset over ``time``; see
    :meth:`MercuryDataSource.energies`."""
    import xarray as xr

    path = pathlib.Path(path)
    names = list(ENE_COLUMNS)
    columns, rows, lines = None, [], []
    with open(path, "rb") as fh:
        for line_no, raw in enumerate(fh, start=1):
            words = raw.split()
            if not words:
                continue
            if not _is_number(words[0]):
                header = [w.decode("ascii", "replace") for w in words]
                if header[0] != "time" or "traKineticEnergy" not in header:
                    raise RunFileError(path, f"line {line_no}",
                                       f"is {raw.decode('ascii', 'replace').strip()[:60]!r}; "
                                       f"expected a MercuryDPM .ene header ({' '.join(names[:5])} "
                                       "...) or a row of numbers")
                if columns is not None and header != columns:
                    raise RunFileError(path, f"line {line_no}",
                                       f"header {' '.join(header)!r} differs from the first one")
                columns = header
                continue
            if columns is None:     # a restarted run appends rows without a header
                columns = names[:len(words)] if len(words) in (8, 9) else None
                if columns is None:
                    raise RunFileError(path, f"line {line_no}",
                                       f"has {len(words)} values and no header above; expected 8 "
                                       f"or 9 ({' '.join(names)})")
            if len(words) != len(columns):
                raise RunFileError(path, f"line {line_no}", f"has {len(words)} values; expected "
                                                            f"{len(columns)} ({' '.join(columns)})")
            try:
                rows.append([float(w) for w in words])
            except ValueError:
                bad = next(w for w in words if not _is_number(w)).decode("ascii", "replace")
                raise RunFileError(path, f"line {line_no}",
                                   f"value {bad!r} is not a number") from None
            lines.append(line_no)
    if columns is None:
        raise RunFileError(path, "", "is empty; expected a MercuryDPM .ene header and rows")
    values = np.array(rows, dtype=np.float64).reshape(len(rows), len(columns))
    time = values[:, columns.index("time")]
    if not np.isfinite(time).all():
        j = int(np.flatnonzero(~np.isfinite(time))[0])
        raise RunFileError(path, f"line {lines[j]}", f"time is {time[j]}; expected a number")
    back = np.flatnonzero(np.diff(time) < 0)
    if len(back):
        j = int(back[0]) + 1
        raise RunFileError(path, f"line {lines[j]}",
                           f"time {time[j]:g} is before the row above's {time[j - 1]:g}; expected "
                           "times that do not go back (a restart appended to the file?)")
    data = {}
    for column, name in ENE_COLUMNS.items():
        if name is not None and column in columns:
            data[name] = ("time", values[:, columns.index(column)],
                          {"units": "J", "long_name": _ENE_WORDS[name]})
    return xr.Dataset(data, coords={"time": ("time", time, {"units": "s"})},
                      attrs={"source": str(path)})


#: The instance :class:`flowpost.io.readers.series.SeriesRun` uses.
SOURCE = MercuryDataSource()
