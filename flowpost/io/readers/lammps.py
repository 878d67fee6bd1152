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

The parts: the index of a dump and the parser of its frames,
:mod:`flowpost.io.readers.lammps_index`; the time step and units of a log or input script,
:mod:`flowpost.io.readers.lammps_script`; here, the units and column layout of a dump,
:class:`LammpsDumpRun` and :class:`LammpsSource`.
"""

from __future__ import annotations

import mmap
import os
import pathlib

import numpy as np

from flowpost.io.readers.common import check_options, species_of_spheres
from flowpost.io.readers.lammps_index import (
    DUMP_MAGIC,
    OMEGA_COLUMNS,
    ORIENTATION_SETS,
    POSITION_SETS,
    VELOCITY_COLUMNS,
    cached_index,
    index_dump,
    parse_block,
)
from flowpost.io.readers.lammps_script import script_settings
from flowpost.io.readers.source import FrameData, FrameInfo, Source
from flowpost.io.run import Run
from flowpost.io.schema import RunFileError, ShapeRecord
from flowpost.io.units import lammps_units
from flowpost.io.wording import ParameterError

__all__ = ["DUMP_MAGIC", "SOURCE", "LammpsDumpRun", "LammpsSource", "index_dump",
           "script_settings"]

# a dump smaller than this is indexed anew when opened, without a cache file beside it (a
# series of one dump a step would otherwise fill its folder with them)
_CACHE_FROM = 32 * 2**20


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
                          *((c, units.length) for s in POSITION_SETS for c in s),
                          *((c, units.velocity) for c in VELOCITY_COLUMNS),
                          *((c, units.angular_velocity) for c in OMEGA_COLUMNS)):
            if c in cols:
                self.scale[cols.index(c)] = factor
        self.position, self.scaled = next(
            ([cols.index(c) for c in s], s[0] == "xs")
            for s in POSITION_SETS if all(c in cols for c in s))
        if self.scaled and bool(idx.triclinic):
            raise RunFileError(path, f"line {idx.first_line[0] - 1}",
                               "scaled positions in a triclinic box are not supported; dump x y z")
        self.elements = {"position": self.position}
        for name, sets in (("orientation", ORIENTATION_SETS), ("velocity", (VELOCITY_COLUMNS,)),
                           ("angular_velocity", (OMEGA_COLUMNS,))):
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
                block = parse_block(mm, int(idx.atom_start[j]), int(idx.atom_stop[j]),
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
        self._dump = idx = cached_index(self.path)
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
                raise RunFileError(self.path, "", f"records its times ({what}); `dt` would "
                                                  "replace them: leave `dt` out", params=("dt",))
            if not dt > 0:
                raise ParameterError(f"`dt` is {dt}; expected a time step > 0 in s", ["dt"])
            self.time_source = f"timestep x dt {dt:g} s"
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
                                          "step: `dt=`", params=("dt",))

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
                                       "the particle radius, `radius=`, or a shape, `shape=`",
                                       params=("radius", "shape"))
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
                idx = cached_index(path, allow_empty=True)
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
