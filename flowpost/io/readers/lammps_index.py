"""The index of a LAMMPS / LIGGGHTS ``dump custom`` text file, and the parser of its frames.

The file is indexed once (byte offset, timestep, time, atom count and first line number of each
frame, and the ids present), with ``mmap`` searches and a C parser, never loading it whole; the
index can be cached beside the dump (``<name>.fpindex.npz``, reused while the dump's size and
modification time are unchanged, :func:`cached_index`). A frame's rows are parsed on demand
(:func:`parse_block`). A damaged dump is a :class:`flowpost.io.RunFileError` naming the file and
the line. Part of the dump reader, :mod:`flowpost.io.readers.lammps` (whose text gives the
format and the columns recognised).
"""

from __future__ import annotations

import io
import mmap
import os
import pathlib

import numpy as np

from flowpost.io.schema import RunFileError

__all__ = ["DUMP_MAGIC", "OMEGA_COLUMNS", "ORIENTATION_SETS", "POSITION_SETS", "VELOCITY_COLUMNS",
           "cached_index", "index_dump", "parse_block"]

# how a LAMMPS/LIGGGHTS ``dump custom`` text file starts
DUMP_MAGIC = (b"ITEM: TIMESTEP", b"ITEM: TIME", b"ITEM: UNITS")

POSITION_SETS = (("x", "y", "z"), ("xu", "yu", "zu"), ("xs", "ys", "zs"))
ORIENTATION_SETS = (("quatw", "quati", "quatj", "quatk"),
                    ("c_orient[1]", "c_orient[2]", "c_orient[3]", "c_orient[4]"))
VELOCITY_COLUMNS = ("vx", "vy", "vz")
OMEGA_COLUMNS = ("omegax", "omegay", "omegaz")
_INDEX_VERSION = 3


class _Index:
    """Where each frame of a dump is, and what it holds."""

    def __init__(self, **arrays):
        self.__dict__.update(arrays)


def _lines(mm, pos, count, line_no, path):
    """Read ``count`` lines starting at byte ``pos``; return them (str) and the new position."""
    out = []
    for _ in range(count):
        end = mm.find(b"\n", pos)
        if end < 0:
            end = len(mm)
            if pos >= end:
                raise RunFileError(path, f"line {line_no + len(out)}",
                                   "the file ends inside a frame header (truncated frame)")
        out.append(mm[pos:end].decode("ascii", "replace").strip())
        pos = end + 1
    return out, pos


_RECOGNISED = {"id", "type", "radius", "diameter", "mass", "time",
               *(c for s in (*POSITION_SETS, *ORIENTATION_SETS, VELOCITY_COLUMNS, OMEGA_COLUMNS) for c in s)}
_SPACE = np.zeros(256, bool)
_SPACE[list(b" \t\r\n\v\f")] = True


def _count_fields(raw: bytes) -> int:
    """Whitespace-separated fields in ``raw`` (vectorised: a dump frame is megabytes)."""
    if not raw:
        return 0
    space = _SPACE[np.frombuffer(raw, np.uint8)]
    starts = ~space[1:] & space[:-1]
    return int(starts.sum()) + int(not space[0])


def parse_block(mm, start, stop, columns, first_line, path, n_rows=None) -> np.ndarray:
    """Parse the atom lines of one frame into a (n, k) float array, naming the line on error.

    Columns flowpost does not use (e.g. ``element``) are skipped, not parsed; they are NaN in the
    result. Every row must have as many values as the ATOMS header names columns."""
    import pandas as pd

    names = list(columns)
    k = len(names)
    raw = mm[start:stop]
    if n_rows == 0 or not raw.strip():
        return np.empty((0, k))
    # by position: a header may name a column twice (LIGGGHTS' examples dump "type type")
    used = [j for j, c in enumerate(names) if c in _RECOGNISED]
    n_fields = _count_fields(raw)
    if n_rows is None or n_fields == n_rows * k:
        try:
            table = pd.read_csv(io.BytesIO(raw), sep=r"\s+", header=None, names=range(k),
                                dtype=dict.fromkeys(used, np.float64), engine="c",
                                index_col=False)
            values = np.full((len(table), k), np.nan)
            for j in used:
                values[:, j] = table[j].to_numpy()
            if not np.isnan(values[:, used]).any():
                return values
        except (ValueError, pd.errors.ParserError):
            pass
    # slow path, only to say which line is wrong
    header = f"the ATOMS header (line {first_line - 1}) names {k}: {' '.join(names)}"
    for j, raw_line in enumerate(raw.splitlines()):
        fields = raw_line.split()
        line = first_line + j
        if len(fields) != k:
            raise RunFileError(path, f"line {line}", f"has {len(fields)} values; expected {k} "
                                                     f"({header}); fix the header or the rows")
        for j, (name, field) in enumerate(zip(names, fields, strict=True)):
            if j not in used:
                continue
            try:
                float(field)
            except ValueError:
                raise RunFileError(path, f"line {line}", f"column {name!r} is {field.decode()!r}; "
                                                         "expected a number") from None
    raise RunFileError(path, f"line {first_line}", "could not be parsed as numbers")


def index_dump(path, allow_empty: bool = False, last_block: list | None = None) -> _Index:
    """Index a dump file: one pass, never holding more than one frame's bytes. A dump whose
    frames all have 0 atoms is refused unless ``allow_empty`` (a file of a series, whose other
    files have the particles). ``last_block``, a list, receives the parsed rows of the last frame
    (a file of one frame need not be parsed again to be read)."""
    path = pathlib.Path(path)
    offsets, atom_start, atom_stop, n_atoms, timestep, times, first_line, frame_lines = (
        [] for _ in range(8))
    atom_time = []
    columns = None
    box = []
    ids = []
    triclinic = False
    units = ""
    with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        pos, line_no, size = 0, 1, len(mm)
        while pos < size:
            if mm[pos:pos + 1].isspace() and not mm[pos:].strip():   # trailing blank lines
                break
            frame_start, frame_line = pos, line_no
            time, step, n, frame_box = np.nan, None, None, [[np.nan, np.nan]] * 3
            header, pos = _lines(mm, pos, 1, line_no, path)
            line_no += 1
            item = header[0]
            while True:
                if not item.startswith("ITEM:"):
                    raise RunFileError(path, f"line {line_no - 1}",
                                       f"is {item[:40]!r}; expected an 'ITEM:' header")
                key = item[5:].strip()
                if key == "UNITS":
                    (value,), pos = _lines(mm, pos, 1, line_no, path)
                    if units and value != units:
                        raise RunFileError(path, f"line {line_no}", f"units are {value!r}; the "
                                                                    f"first frame's are {units!r}")
                    units = value
                    line_no += 1
                elif key == "TIME":
                    (value,), pos = _lines(mm, pos, 1, line_no, path)
                    time = _number(value, float, path, line_no)
                    line_no += 1
                elif key == "TIMESTEP":
                    (value,), pos = _lines(mm, pos, 1, line_no, path)
                    step = _number(value, int, path, line_no)
                    line_no += 1
                elif key == "NUMBER OF ATOMS":
                    (value,), pos = _lines(mm, pos, 1, line_no, path)
                    n = _number(value, int, path, line_no)
                    line_no += 1
                elif key.startswith("BOX BOUNDS"):
                    bounds, pos = _lines(mm, pos, 3, line_no, path)
                    frame_box = [_bounds(b, path, line_no + k) for k, b in enumerate(bounds)]
                    triclinic = triclinic or "xy" in key.split()
                    line_no += 3
                elif key.startswith("ATOMS"):
                    cols = tuple(key.split()[1:])
                    if columns is None:
                        columns = cols
                        _check_columns(columns, path, line_no - 1)
                    elif cols != columns:
                        raise RunFileError(path, f"line {line_no - 1}",
                                           f"ATOMS columns {' '.join(cols)!r} differ from the first "
                                           f"frame's {' '.join(columns)!r}")
                    break
                else:
                    raise RunFileError(path, f"line {line_no - 1}", f"unknown header {item!r}")
                (item,), pos = _lines(mm, pos, 1, line_no, path)
                line_no += 1
            if step is None or n is None:
                raise RunFileError(path, f"line {frame_line}",
                                   "frame lacks 'ITEM: TIMESTEP' or 'ITEM: NUMBER OF ATOMS'")
            start = pos
            nxt = mm.find(b"ITEM:", start)
            stop = size if nxt < 0 else nxt
            got = mm[start:stop].count(b"\n")
            if stop == size and stop > start and mm[stop - 1:stop] != b"\n":
                got += 1
            if got != n:
                raise RunFileError(path, f"line {line_no}", f"frame at timestep {step} has {got} atom "
                                                            f"lines; expected {n} (truncated frame?)")
            # parse every value once here, so a malformed line is reported when the file is opened
            block = parse_block(mm, start, stop, columns, line_no, path, n_rows=n)
            frame_ids = block[:, columns.index("id")].astype(np.int64)
            _check_unique(frame_ids, step, line_no, path)
            ids.append(frame_ids)
            atom_time.append(block[0, columns.index("time")] if "time" in columns and n
                             else np.nan)
            offsets.append(frame_start)
            atom_start.append(start)
            atom_stop.append(stop)
            n_atoms.append(n)
            timestep.append(step)
            times.append(time)
            first_line.append(line_no)
            frame_lines.append(frame_line)
            box.append(frame_box)
            line_no += n
            pos = stop
    if columns is None:
        raise RunFileError(path, "line 1", "holds no frame; expected 'ITEM: TIMESTEP'")
    if last_block is not None:
        last_block.append(block)
    all_ids = np.unique(np.concatenate(ids))
    if not len(all_ids) and not allow_empty:
        raise RunFileError(path, "line 1", f"all {len(ids)} frames have 0 atoms; expected "
                                           "particles in at least one frame")
    return _Index(version=_INDEX_VERSION, columns=np.array(columns), offsets=np.array(offsets),
                  atom_start=np.array(atom_start), atom_stop=np.array(atom_stop),
                  n_atoms=np.array(n_atoms), timestep=np.array(timestep, dtype=np.int64),
                  time=np.array(times, dtype=np.float64), first_line=np.array(first_line),
                  atom_time=np.array(atom_time, dtype=np.float64),
                  frame_line=np.array(frame_lines),
                  box=np.array(box, dtype=np.float64), ids=all_ids,
                  triclinic=np.array(triclinic), units=np.array(units))


def _check_unique(ids, step, first_line, path):
    """Refuse a frame with an atom id twice: which row is the particle cannot be told."""
    if len(ids) < 2:
        return
    order = np.argsort(ids, kind="stable")
    same = np.flatnonzero(ids[order][1:] == ids[order][:-1])
    if len(same):
        a, b = order[same[0]], order[same[0] + 1]
        raise RunFileError(path, f"line {first_line + b}",
                           f"atom id {ids[b]} appears twice in the frame at timestep {step} "
                           f"(lines {first_line + a} and {first_line + b}); expected unique ids "
                           "(a dump of overlapping groups, or two dumps joined?)")


def _bounds(text, path, line_no):
    """``lo hi`` (or ``lo hi tilt``) of one BOX BOUNDS line, m in the dump's units."""
    words = text.split()
    if len(words) not in (2, 3):
        raise RunFileError(path, f"line {line_no}", f"is {text!r}; expected the box bounds "
                                                    "'lo hi' (or 'lo hi tilt')")
    return [_number(w, float, path, line_no) for w in words[:2]]


def _number(text, kind, path, line_no):
    try:
        return kind(text.split()[0])
    except (ValueError, IndexError):
        raise RunFileError(path, f"line {line_no}", f"is {text!r}; expected a number") from None


def _check_columns(columns, path, line_no):
    if "id" not in columns:
        raise RunFileError(path, f"line {line_no}", "ATOMS header lacks the 'id' column")
    if not any(all(c in columns for c in s) for s in POSITION_SETS):
        raise RunFileError(path, f"line {line_no}",
                           f"ATOMS header {' '.join(columns)!r} lacks positions; expected x y z "
                           "(or xu yu zu, or xs ys zs)")


def cached_index(path, allow_empty: bool = False) -> _Index:
    """The dump's index, from ``<name>.fpindex.npz`` when it matches the dump, else made anew."""
    st = os.stat(path)
    cache = path.with_name(path.name + ".fpindex.npz")
    key = np.array([st.st_size, st.st_mtime_ns, _INDEX_VERSION], dtype=np.int64)
    if cache.exists():
        try:
            with np.load(cache, allow_pickle=False) as z:
                if np.array_equal(z["key"], key):
                    index = _Index(**{k: z[k] for k in z.files if k != "key"})
                    if not len(index.ids) and not allow_empty:
                        raise RunFileError(path, "line 1", f"all {len(index.offsets)} frames "
                                                           "have 0 atoms; expected particles in "
                                                           "at least one frame")
                    return index
        except (OSError, ValueError, KeyError):
            pass
    index = index_dump(path, allow_empty=allow_empty)
    try:  # best effort: a read-only folder just means no cache
        tmp = cache.with_name(cache.name + ".tmp.npz")
        np.savez(tmp, key=key, **index.__dict__)
        os.replace(tmp, cache)
    except OSError:
        pass
    return index
