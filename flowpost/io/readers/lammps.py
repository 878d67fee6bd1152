"""LAMMPS / LIGGGHTS ``dump custom`` text files, read frame by frame.

A dump is a sequence of frames::

    ITEM: TIME                  (optional: dump_modify time yes)
    0.0125
    ITEM: TIMESTEP
    2500
    ITEM: NUMBER OF ATOMS
    6300
    ITEM: BOX BOUNDS ff ff ff   (3 lines of lo hi [tilt])
    ...
    ITEM: ATOMS id type x y z vx vy vz radius omegax omegay omegaz ...
    <one line per atom, columns in the header's order>

The file is indexed once (byte offset, timestep, time, atom count and first line number of each
frame, and the ids present), with ``mmap`` searches and a C parser, never loading it whole; the
index is kept in memory and cached beside the dump (``<name>.fpindex.npz``, reused while the dump's
size and modification time are unchanged). Each frame is then parsed on demand; atoms are sorted
by id. The particles of the run are the union of the ids of all frames; a particle absent from a
frame (inserted later, or deleted on leaving the domain) has NaN values there and
``Frame.present`` says which are present.

Recognised columns: ``id`` (required), ``type``, positions ``x y z`` (or unwrapped ``xu yu zu``, or
scaled ``xs ys zs`` in an orthogonal box), ``vx vy vz``, ``omegax omegay omegaz``, ``radius`` or
``diameter``, ``mass``, orientations ``quatw quati quatj quatk`` or ``c_orient[1..4]`` (w, x, y, z),
and a per-atom ``time`` column if the dump has no TIME item. Other columns are ignored.
"""

from __future__ import annotations

import io
import mmap
import os
import pathlib

import numpy as np

from flowpost.io.readers.common import check_options, species_of_spheres
from flowpost.io.readers.source import FrameData, FrameInfo, Source
from flowpost.io.run import Run
from flowpost.io.schema import RunFileError, ShapeRecord
from flowpost.io.units import lammps_units

__all__ = ["DUMP_MAGIC", "SOURCE", "LammpsDumpRun", "LammpsSource", "index_dump",
           "script_settings"]

# how a LAMMPS/LIGGGHTS ``dump custom`` text file starts
DUMP_MAGIC = (b"ITEM: TIMESTEP", b"ITEM: TIME", b"ITEM: UNITS")

_POSITION_SETS = (("x", "y", "z"), ("xu", "yu", "zu"), ("xs", "ys", "zs"))
_ORIENTATION_SETS = (("quatw", "quati", "quatj", "quatk"),
                     ("c_orient[1]", "c_orient[2]", "c_orient[3]", "c_orient[4]"))
_VELOCITY = ("vx", "vy", "vz")
_OMEGA = ("omegax", "omegay", "omegaz")
_INDEX_VERSION = 3
# a dump smaller than this is indexed anew when opened, without a cache file beside it (a
# series of one dump a step would otherwise fill its folder with them)
_CACHE_FROM = 32 * 2**20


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
               *(c for s in (*_POSITION_SETS, *_ORIENTATION_SETS, _VELOCITY, _OMEGA) for c in s)}
_SPACE = np.zeros(256, bool)
_SPACE[list(b" \t\r\n\v\f")] = True


def _count_fields(raw: bytes) -> int:
    """Whitespace-separated fields in ``raw`` (vectorised: a dump frame is megabytes)."""
    if not raw:
        return 0
    space = _SPACE[np.frombuffer(raw, np.uint8)]
    starts = ~space[1:] & space[:-1]
    return int(starts.sum()) + int(not space[0])


def _parse_block(mm, start, stop, columns, first_line, path, n_rows=None) -> np.ndarray:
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
            block = _parse_block(mm, start, stop, columns, line_no, path, n_rows=n)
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
    if not any(all(c in columns for c in s) for s in _POSITION_SETS):
        raise RunFileError(path, f"line {line_no}",
                           f"ATOMS header {' '.join(columns)!r} lacks positions; expected x y z "
                           "(or xu yu zu, or xs ys zs)")


def _cached_index(path, allow_empty: bool = False) -> _Index:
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


def _script_files(folder: pathlib.Path) -> list[pathlib.Path]:
    return [folder / "log.lammps", folder / "log.liggghts",
            *sorted(folder.glob("in.*")), *sorted(folder.glob("*.in"))]


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _read_script(path: pathlib.Path) -> dict:
    """The ``timestep`` and ``units`` one log or input script states (see :func:`script_settings`);
    ``{}`` when it states no timestep."""
    steps, units, unresolved, variables = [], set(), [], {}
    pending = None          # a ``timestep ${v}`` line, waiting for the log's echo of it
    with open(path, errors="replace") as fh:
        for line in fh:
            words = line.split("#", 1)[0].split()
            if not words:
                continue
            if pending is not None:
                if words[0] == "timestep" and len(words) >= 2 and _is_number(words[1]):
                    steps.append(float(words[1]))        # the echo, variables substituted
                    pending = None
                    continue
                unresolved.append(pending)
                pending = None
            if words[0] == "timestep" and len(words) >= 2:
                if _is_number(words[1]):
                    steps.append(float(words[1]))
                else:
                    pending = words[1]
            elif words[0] == "units" and len(words) >= 2 and not words[1].startswith("$"):
                units.add(words[1])
            elif words[0] == "variable" and len(words) >= 4 and words[2] in ("equal", "index",
                                                                             "string"):
                variables.setdefault(words[1], []).append(words[3:])
    if pending is not None:
        unresolved.append(pending)
    unclear = False
    for text in unresolved:
        # an input script's ``timestep ${dt}`` (or ``$d``) with ``variable dt equal 1e-5``
        # defined once, as one number
        name = text[2:-1] if text.startswith("${") and text.endswith("}") else (
            text[1:] if len(text) == 2 and text.startswith("$") else None)
        values = variables.get(name, [])
        if len(values) == 1 and len(values[0]) == 1 and _is_number(values[0][0]):
            steps.append(float(values[0][0]))
        else:
            unclear = True
    if not steps and not unclear:
        return {}
    distinct = set(steps)
    return {"file": path, "timestep": distinct.pop() if len(distinct) == 1 and not unclear
            else None, "units": units.pop() if len(units) == 1 else None}


def script_settings(dump_path) -> dict:
    """``timestep`` and ``units`` stated by a LAMMPS/LIGGGHTS log or input script near a dump.

    Looks, in this order, at ``log.lammps``, ``log.liggghts``, ``in.*`` and ``*.in`` in the dump's
    folder, then in the folder above it (LIGGGHTS writes its dumps in ``post/`` below the folder
    of its log and input script), and returns the settings of the first file that states a
    timestep (and its units, if stated): ``{"file": Path, "name": str, "timestep": float | None,
    "units": str | None}`` (``name`` is the file's name, ``../log.liggghts`` for the folder
    above), or ``{}``.

    A log echoes each input line, and after a line with a variable the line as substituted:
    ``timestep ${dt}`` followed by ``timestep 1e-06`` states 1e-06. A variable defined once as a
    number (``variable dt equal 1e-6``) is substituted too. A file that sets two different
    timesteps, or one through a variable it does not resolve, gives no timestep: which one
    applies to the dump cannot be told.

    Examples
    --------
    >>> import tempfile
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> (folder / "post").mkdir()
    >>> _ = (folder / "log.liggghts").write_text("variable dt equal 1e-6\\ntimestep ${dt}\\n"
    ...                                          "timestep 1e-06\\nrun 1000\\n")
    >>> s = script_settings(folder / "post" / "dump1000.liggghts")
    >>> s["timestep"], s["name"]
    (1e-06, '../log.liggghts')
    """
    folder = pathlib.Path(dump_path).parent
    above = folder.resolve().parent
    places = [(folder, "")] + ([(above, "../")] if above != folder.resolve() else [])
    for place, prefix in places:
        for candidate in _script_files(place):
            if not candidate.is_file() or candidate.stat().st_size > 50_000_000:
                continue
            settings = _read_script(candidate)
            if settings:
                settings["name"] = prefix + candidate.name
                return settings
    return {}


def _unit_style(path, idx, script) -> tuple:
    """The unit style of a dump (its ``ITEM: UNITS``, else the script's ``units``, else SI) and
    the words of ``info``'s ``units`` row (``""`` for SI)."""
    stated = str(idx.units) if "units" in idx.__dict__ else ""
    where, source = "ITEM: UNITS", "the dump's ITEM: UNITS"
    if not stated and script.get("units"):
        stated, where = script["units"], ""
        source = f"'units' in {script['name']}"
    if not stated:
        return lammps_units("si"), ""
    try:
        units = lammps_units(stated)
    except ValueError as exc:
        raise RunFileError(script["file"] if not where else path, where, str(exc)) from None
    return units, ("" if units.style == "si" else
                   f"LAMMPS units {units.style} (from {source}), converted to SI")


class _Layout:
    """Which columns of a dump hold what, and the factors that take them to SI."""

    def __init__(self, columns: tuple, units, path, idx):
        cols = self.columns = columns
        self.scale = np.ones(len(cols))
        for c, factor in (("radius", units.length), ("diameter", units.length),
                          ("mass", units.mass), ("time", units.time),
                          *((c, units.length) for s in _POSITION_SETS for c in s),
                          *((c, units.velocity) for c in _VELOCITY),
                          *((c, units.angular_velocity) for c in _OMEGA)):
            if c in cols:
                self.scale[cols.index(c)] = factor
        self.position, self.scaled = next(
            ([cols.index(c) for c in s], s[0] == "xs")
            for s in _POSITION_SETS if all(c in cols for c in s))
        if self.scaled and bool(idx.triclinic):
            raise RunFileError(path, f"line {idx.first_line[0] - 1}",
                               "scaled positions in a triclinic box are not supported; dump x y z")
        self.elements = {"position": self.position}
        for name, sets in (("orientation", _ORIENTATION_SETS), ("velocity", (_VELOCITY,)),
                           ("angular_velocity", (_OMEGA,))):
            for s in sets:
                if all(c in cols for c in s):
                    self.elements[name] = [cols.index(c) for c in s]
                    break
        self.id = cols.index("id")

    def rows(self, path, idx, j, block=None) -> np.ndarray:
        """Frame ``j``'s atom rows, in the file's order, scaled positions unscaled, in SI
        (``block``: the frame's rows as parsed, if at hand)."""
        if block is None:
            with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0,
                                                   access=mmap.ACCESS_READ) as mm:
                block = _parse_block(mm, int(idx.atom_start[j]), int(idx.atom_stop[j]),
                                     self.columns, int(idx.first_line[j]), path,
                                     n_rows=int(idx.n_atoms[j]))
        else:
            block = block.copy()
        if self.scaled:
            box = idx.box[j]
            for axis, c in enumerate(self.position):
                lo, hi = box[axis]
                block[:, c] = lo + block[:, c] * (hi - lo)
        if np.any(self.scale != 1.0):
            block = block * self.scale
        return block


class LammpsDumpRun(Run):
    """A LAMMPS/LIGGGHTS ``dump custom`` file; see the module docstring and :class:`Run`."""

    format = "lammps-dump"

    def __init__(self, path, dt: float | None = None, shape: ShapeRecord | None = None,
                 radius: float | None = None, density: float | None = None,
                 require_time: bool = True, axes=None):
        self.path = pathlib.Path(path)
        check_options(radius=radius, density=density, dt=dt)
        self._configure(axes, dt=dt, shape=shape, radius=radius, density=density)
        self._dump = idx = _cached_index(self.path)
        self.columns = tuple(str(c) for c in idx.columns)
        cols = self.columns
        self.n_frames = len(idx.offsets)
        self.ids = idx.ids
        self.n_particles = len(self.ids)
        self.step = idx.timestep
        self._script = script_settings(self.path) if dt is None else {}
        self.units, self.units_note = _unit_style(self.path, idx, self._script)
        self._layout = _Layout(cols, self.units, self.path, idx)
        self.time = self._times(dt, require_time)
        back = np.flatnonzero(np.diff(self.time) <= 0)
        if len(back):
            j = int(back[0]) + 1
            raise RunFileError(self.path, f"line {idx.frame_line[j]}",
                               f"the frame at timestep {self.step[j]} has time {self.time[j]:g} s, "
                               f"not after the previous frame's {self.time[j - 1]:g} s (timestep "
                               f"{self.step[j - 1]}); expected increasing times (two dumps "
                               "joined, or a restart that went back?)")
        self._cols = self._layout.elements
        self._cache = (None, None)
        self._static(shape, radius, density)
        self.parameters = {"contact": {}}
        self.scene = {}
        self.scenario = ""
        self.schema_version = "lammps dump"
        self.creator = ("LAMMPS/LIGGGHTS dump", "")

    def _times(self, dt, require_time):
        idx = self._dump
        recorded = None
        if np.all(np.isfinite(idx.time)):
            recorded, what = idx.time * self.units.time, "ITEM: TIME"
        elif "time" in self.columns and np.all(np.isfinite(idx.atom_time)):
            recorded, what = idx.atom_time * self.units.time, "time column"
        if dt is not None:
            dt = float(dt)
            if recorded is not None:
                raise RunFileError(self.path, "", f"records its times ({what}); --dt would "
                                                  "replace them: leave --dt out")
            if not dt > 0:
                raise ValueError(f"--dt is {dt}; expected a time step > 0 in s")
            self.time_source = f"timestep x --dt {dt:g} s"
            return idx.timestep * dt
        if recorded is not None:
            self.time_source = what
            return recorded
        step = self._script.get("timestep")
        if step is not None:
            seconds = step * self.units.time
            self.time_source = f"timestep x {seconds:g} s (timestep {step:g} in " \
                               f"{self._script['name']})"
            return idx.timestep * seconds
        self.time_source = ""
        if not require_time:
            return np.full(self.n_frames, np.nan)
        beside = (f"; {self._script['name']} sets the timestep through a variable or more "
                  "than once" if self._script else "")
        raise RunFileError(self.path, "", "has no time (no 'ITEM: TIME', no 'time' column, no "
                                          "log.lammps or input script stating 'timestep' beside "
                                          f"it or in the folder above{beside}); pass the time "
                                          "step: --dt S")

    def _static(self, shape, radius, density):
        """Species, shapes and masses from the first frame each particle appears in."""
        cols = self.columns
        n = self.n_particles
        rad = np.full(n, np.nan)
        mass = np.full(n, np.nan)
        seen = np.zeros(n, bool)
        want = [c for c in ("radius", "diameter", "mass") if c in cols]
        for j in range(self.n_frames):
            if seen.all() or not want:
                break
            block, where = self._atoms(j)
            new = ~seen[where]
            rows, at = block[new], where[new]
            if "radius" in cols:
                rad[at] = rows[:, cols.index("radius")]
            elif "diameter" in cols:
                rad[at] = rows[:, cols.index("diameter")] / 2
            if "mass" in cols:
                mass[at] = rows[:, cols.index("mass")]
            seen[at] = True
        if shape is not None:
            if not isinstance(shape, ShapeRecord):
                raise ValueError("shape must be a flowpost.io.ShapeRecord (e.g. box_shape(L, H, W))")
            self.species = np.zeros(n, np.int64)
            self.shapes = [shape]
            volume = np.full(n, shape.volume)
        else:
            if np.all(np.isnan(rad)):
                if radius is None:
                    raise RunFileError(self.path, f"line {self._dump.first_line[0] - 1}",
                                       "the ATOMS header has no radius or diameter column; pass "
                                       "the particle radius (--radius M) or a shape (--box L,H,W)")
                rad[:] = float(radius)
            volume = 4.0 / 3.0 * np.pi * rad**3
        if np.all(np.isnan(mass)) and density is not None:
            mass = float(density) * volume
        self.mass = mass
        if shape is None:
            self.species, self.shapes = species_of_spheres(rad, mass)

    # -- frames -------------------------------------------------------------------------------

    def _atoms(self, j: int):
        """Frame ``j``'s rows (in SI) sorted by id, and each row's particle index."""
        if self._cache[0] == j:
            return self._cache[1]
        block = self._layout.rows(self.path, self._dump, j)
        block = block[np.argsort(block[:, self._layout.id], kind="stable")]
        where = np.searchsorted(self.ids, block[:, self._layout.id].astype(np.int64))
        self._cache = (j, (block, where))
        return block, where

    def has(self, name: str) -> bool:
        return name in self._cols

    def _read_element(self, name: str, j: int):
        cols = self._cols.get(name)
        if cols is None:
            return None
        block, where = self._atoms(j)
        out = np.full((self.n_particles, len(cols)), np.nan)
        out[where] = block[:, cols]
        return out

    @property
    def particles_per_frame(self) -> np.ndarray:
        return np.asarray(self._dump.n_atoms, dtype=np.int64)

    def _present(self, j: int):
        if self._dump.n_atoms[j] == self.n_particles:
            return None
        mask = np.zeros(self.n_particles, bool)
        mask[self._atoms(j)[1]] = True
        return mask


class LammpsSource(Source):
    """LAMMPS/LIGGGHTS ``dump custom`` files as frames of a series: LIGGGHTS' one file a step
    (``dump ... custom 1000 post/dump*.liggghts ...``), LAMMPS' ``dump.*``, or several dumps of
    several frames each (a run and its restarts). Each file is indexed and parsed as
    :class:`LammpsDumpRun` reads one; values are in SI (the dump's ``ITEM: UNITS``, else the
    ``units`` of the log or input script beside it or in the folder above, else SI)."""

    name = "lammps"
    label = "LAMMPS/LIGGGHTS text dump"

    def __init__(self):
        self._file = None          # (stamp, index, layout, units note) of the last file indexed
        self._parsed = None        # (stamp, frame, rows) of its last frame, parsed when indexed
        self._scripts = {}         # folder stamp -> script settings

    def sniff(self, path, head: bytes) -> bool:
        return head.lstrip().startswith(DUMP_MAGIC)

    def _script(self, path: pathlib.Path) -> dict:
        folder = path.parent.resolve()
        stamp = (str(folder), os.stat(folder).st_mtime_ns, os.stat(folder.parent).st_mtime_ns)
        if stamp not in self._scripts:
            if len(self._scripts) > 8:
                self._scripts.clear()
            self._scripts[stamp] = script_settings(path)
        return self._scripts[stamp]

    def _indexed(self, path):
        """The index, column layout and units note of ``path`` (the last file's are kept)."""
        path = pathlib.Path(path)
        st = os.stat(path)
        stamp = (str(path), st.st_size, st.st_mtime_ns)
        if self._file is None or self._file[0] != stamp:
            self._parsed = None
            if st.st_size >= _CACHE_FROM:
                idx = _cached_index(path, allow_empty=True)
            else:
                last = []
                idx = index_dump(path, allow_empty=True, last_block=last)
                self._parsed = (stamp, len(idx.offsets) - 1, last[0])
            units, note = _unit_style(path, idx, self._script(path))
            columns = tuple(str(c) for c in idx.columns)
            self._file = (stamp, idx, _Layout(columns, units, path, idx), units, note)
        return self._file[1:]

    def columns(self, path) -> tuple:
        """The ATOMS columns of the dump at ``path``."""
        return self._indexed(path)[1].columns

    def unit_style(self, path) -> str:
        """The LAMMPS unit style the values of ``path`` were converted from (``"si"``: none)."""
        return self._indexed(path)[2].style

    def units_note(self, path) -> str:
        return self._indexed(path)[3]

    def frames(self, path) -> list[FrameInfo]:
        path = pathlib.Path(path)
        idx, layout, units, _ = self._indexed(path)
        out = []
        for j in range(len(idx.offsets)):
            time = (idx.time[j] if np.isfinite(idx.time[j]) else
                    idx.atom_time[j] if np.isfinite(idx.atom_time[j]) else None)
            out.append(FrameInfo(path, j, int(idx.timestep[j]),
                                 None if time is None else float(time) * units.time,
                                 int(idx.n_atoms[j]), f"line {int(idx.frame_line[j])}"))
        return out

    def read(self, info: FrameInfo) -> FrameData:
        idx, layout, _, _ = self._indexed(info.file)
        parsed = None
        if self._parsed is not None and self._parsed[:2] == (self._file[0], int(info.key)):
            parsed, self._parsed = self._parsed[2], None      # read once: not kept
        block = layout.rows(pathlib.Path(info.file), idx, int(info.key), block=parsed)
        cols = layout.columns

        def pick(name):
            c = layout.elements.get(name)
            return None if c is None else block[:, c]

        radius = (block[:, cols.index("radius")] if "radius" in cols else
                  block[:, cols.index("diameter")] / 2 if "diameter" in cols else None)
        return FrameData(position=block[:, layout.position],
                         id=block[:, layout.id].astype(np.int64),
                         velocity=pick("velocity"), angular_velocity=pick("angular_velocity"),
                         orientation=pick("orientation"), radius=radius,
                         mass=block[:, cols.index("mass")] if "mass" in cols else None)


#: the source of LAMMPS/LIGGGHTS dumps in a series (flowpost.io.readers.series)
SOURCE = LammpsSource()
