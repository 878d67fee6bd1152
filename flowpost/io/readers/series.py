"""A run from a series of files: one file a frame (or a few files of several frames each).

Most DEM codes write their particles as one table a frame: LIGGGHTS ``post/dump1000.liggghts``,
Yade ``sim_spheres.1000.vtu``, MercuryDPM ``chuteParticle_12.vtu``, Chrono
``DEMdemo_output_0004.csv``, Rockable ``conf12``. Each format's reader is a
:class:`~flowpost.io.readers.source.Source`; this module does the rest once for all of them:

- :func:`resolve_series` turns what a user gives (one file, a list of files, a folder, or a
  glob pattern) into the files of one series: walls are left out (:meth:`Source.role`), a folder
  of several series is refused unless exactly one of them holds particles, and what was picked
  and left out is said (``series_note``).
- :class:`SeriesRun` orders the frames by the step or time each records, else by the number in
  the file name; matches particles by id (the union of the ids of every frame; a particle absent
  from a frame is NaN there and ``Frame.present`` marks the others), else by their order (the
  count must not change); takes the times recorded, else steps x ``dt`` (given, or the
  ``timestep`` of a LAMMPS/LIGGGHTS log or input script beside the files or in the folder above
  them), else, for a series that records neither step nor time, frame index x
  ``frame_interval``. It holds one frame's table in memory at a time.

The formats' sources are the LAMMPS/LIGGGHTS dump reader
(:data:`flowpost.io.readers.lammps.SOURCE`) and those of the modules named in
:data:`SOURCE_MODULES`, each exposing ``SOURCE``, loaded when first needed.

Which files make the series (:func:`resolve_series`, :func:`available_sources`, frame numbers
in names) is :mod:`flowpost.io.readers.series_files`; its names are offered here too.
"""

from __future__ import annotations

import os
import pathlib

import numpy as np

from flowpost.io.readers.common import check_options, species_of_spheres
from flowpost.io.readers.lammps import script_settings
from flowpost.io.readers.series_files import (
    SOURCE_MODULES,
    SeriesInput,
    available_sources,
    file_number,
    input_anchor,
    natural_key,
    resolve_series,
    series_pattern,
    source_labels,
    source_of,
)
from flowpost.io.readers.source import FrameData, FrameInfo, Source
from flowpost.io.run import Run
from flowpost.io.schema import RunFileError, ShapeRecord
from flowpost.io.units import lammps_units
from flowpost.io.wording import ParameterError, Worded

__all__ = ["SOURCE_MODULES", "SeriesInput", "SeriesRun", "available_sources", "file_number",
           "input_anchor", "resolve_series", "series_pattern", "source_of"]

_ELEMENTS = {"velocity": 3, "angular_velocity": 3, "orientation": 4}


# -- the run --------------------------------------------------------------------------------------


def _checked(data: FrameData, info: FrameInfo) -> FrameData:
    """The frame's arrays as float64/int64 of consistent lengths, naming the file otherwise."""
    pos = np.asarray(data.position, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise RunFileError(info.file, info.where, f"has positions of shape {pos.shape}; "
                                                  "expected (n, 3)")
    n = len(pos)
    out = {"position": pos}
    for name, k in (*_ELEMENTS.items(), ("radius", 0), ("mass", 0), ("id", 0), ("shape", 0)):
        value = getattr(data, name)
        if value is None:
            out[name] = None
            continue
        value = np.asarray(value, dtype=np.int64 if name in ("id", "shape") else np.float64)
        want = (n, k) if k else (n,)
        if value.shape != want:
            raise RunFileError(info.file, info.where, f"has {name} of shape {value.shape}; "
                                                      f"expected {want} for its {n} particles")
        out[name] = value
    ids = out["id"]
    if ids is not None and n > 1:
        order = np.argsort(ids, kind="stable")
        same = np.flatnonzero(ids[order][1:] == ids[order][:-1])
        if len(same):
            raise RunFileError(info.file, info.where, f"particle id {ids[order][same[0]]} "
                                                      "appears twice; expected unique ids")
    return FrameData(**out)


def _at(info: FrameInfo) -> str:
    return info.file.name + (f" ({info.where})" if info.where else "")


class SeriesRun(Run):
    """A run read from a series of files (see the module docstring and :class:`Run`).

    Make one with :func:`flowpost.io.open_run` (a folder, a glob pattern or several files).

    Parameters
    ----------
    path : path-like
        What names the run (its folder, :func:`input_anchor`); the files are ``files``.
    files : sequence of path-like
        The series' particle files, all of one format (as :func:`resolve_series` gives them).
    dt : float, s, optional
        Time step, for a series that records steps but no times (time = step x dt).
    frame_interval : float, s, optional
        Time between consecutive frames, for a series that records neither step nor time (time
        = frame index x frame_interval, 0 at its first frame).
    shape : ShapeRecord, optional
        Shape of every particle (oriented bodies); default the source's shapes, else spheres.
    radius : float, m, optional
        Sphere radius where the files record none.
    density : float, kg/m^3, optional
        Masses from the volumes where the files record none.
    require_time : bool
        Refuse a series whose times cannot be known; ``False`` gives NaN times.
    axes : str, optional
        See :func:`flowpost.io.run.parse_axes`.
    sources : sequence of Source, optional
        The formats to recognise (default :func:`available_sources`).
    note : str
        What :func:`resolve_series` picked and left out (``series_note``).

    Attributes
    ----------
    files : list of pathlib.Path
        The files, in name order.
    source : Source
        Their format's reader.
    ids : (N,) ndarray of int64 or None
        The particles' ids (the union over the frames), or ``None`` when the files have none
        (particles matched by their order).
    series_note : str
        Which series of a folder was picked, and what was left out.
    ordered_by : str
        What put the frames in order: ``"time"``, ``"step"`` or ``"file number"``.
    time_hint : Worded
        What to pass when the series' times are not known (``"the time step, dt (s)"`` or
        ``"the time between frames, frame_interval (s)"``; ``flowpost info`` says its flags).
    """

    format = "series"

    def __init__(self, path, files, dt: float | None = None, frame_interval: float | None = None,
                 shape: ShapeRecord | None = None, radius: float | None = None,
                 density: float | None = None, require_time: bool = True, axes=None,
                 sources=None, note: str = ""):
        self.path = pathlib.Path(path)
        check_options(radius=radius, density=density, dt=dt)
        if frame_interval is not None and not float(frame_interval) > 0:
            raise ParameterError(f"`frame_interval` is {frame_interval}; expected the time "
                                 "between frames > 0 in s", ["frame_interval"])
        if shape is not None and not isinstance(shape, ShapeRecord):
            raise ValueError("shape must be a flowpost.io.ShapeRecord (e.g. box_shape(L, H, W))")
        self.files = sorted((pathlib.Path(os.fspath(f)) for f in files), key=natural_key)
        if not self.files:
            raise RunFileError(self.path, "", "holds no file; expected the files of a series")
        self._configure(axes, files=tuple(str(f.resolve()) for f in self.files), dt=dt,
                        frame_interval=frame_interval, shape=shape, radius=radius,
                        density=density, sources=None if sources is None else tuple(sources))
        self.source = self._one_source(list(available_sources() if sources is None else sources))
        self.series_note = "; ".join(t for t in (note, *self.source.notes(self.files[0])) if t)
        self.label = self.source.label or self.source.name
        self.units_note = self.source.units_note(self.files[0])
        columns = getattr(self.source, "columns", None)
        self.columns = tuple(columns(self.files[0])) if callable(columns) else ()
        infos = []
        # every frame is read once, file after file (a file's index is at hand while its
        # frames are read), before the frames are put in order
        counts = self._scan(self._read_all(infos), shape, radius, density)
        if self.ids is None and len(self.files) > 1 and not self.source.keeps_order(self.files[0]):
            raise RunFileError(self.files[1], "", f"has no particle ids and its "
                                                  f"{self.label} writer does not keep the "
                                                  "particles' order from file to file: its "
                                                  "particles cannot be matched to those of "
                                                  f"{self.files[0].name}; expected one file "
                                                  "alone, or a format with ids")
        order = self._ordered(infos)
        self._infos = [infos[k] for k in order]
        self._counts = np.asarray(counts, dtype=np.int64)[order]
        self.n_frames = len(self._infos)
        self._cache = (None, None, None)
        self.time = self._times(dt, frame_interval, require_time)
        self.parameters = {"contact": {}}
        self.scene = {}
        self.scenario = ""
        self.schema_version = "series"
        self.creator = (self.label, "")

    # -- opening ------------------------------------------------------------------------------

    def _one_source(self, pool) -> Source:
        first = None
        for f in self.files:
            if not f.is_file():
                raise RunFileError(f, "", "no such file; expected every file of the series")
            source = source_of(f, pool)
            if source is None:
                raise RunFileError(f, "", f"is not a particle file of a known format; expected "
                                          f"one of: {source_labels(pool)}")
            if first is None:
                first = source
            elif source is not first:
                raise RunFileError(f, "", f"is a {source.label or source.name} file; "
                                          f"{self.files[0].name} is a {first.label or first.name}"
                                          " file: expected the files of one series, in one format")
            role = source.role(f)
            if role != "particles":
                word = {"walls": "wall"}.get(role, role)
                raise RunFileError(f, "", f"is a {word} file; expected particle files (walls are "
                                          "not particles)")
        return first

    def _read_all(self, infos: list):
        """``(info, data)`` of every frame of every file, in the files' order; the infos are
        appended to ``infos`` as they are listed."""
        for f in self.files:
            found = [i._replace(file=pathlib.Path(i.file)) for i in self.source.frames(f)]
            if not found:
                raise RunFileError(f, "", f"holds no frame; expected a {self.label} file with "
                                          "particles")
            infos.extend(found)
            for info in found:
                yield info, _checked(self.source.read(info), info)

    def _ordered(self, infos: list[FrameInfo]) -> list[int]:
        """The frames' order: by their recorded time, else step, else file number."""
        if all(i.time is not None for i in infos):
            what, keys = "time", [float(i.time) for i in infos]
        elif all(i.step is not None for i in infos):
            what, keys = "step", [int(i.step) for i in infos]
        else:
            what, keys = "file number", []
            within: dict = {}
            several = len({i.file for i in infos}) > 1
            for i in infos:
                number = file_number(i.file.name)
                if number is None and several:
                    raise RunFileError(i.file, "", "records no step or time and its name has no "
                                                   "number; expected frame numbers in the file "
                                                   "names (e.g. output_0004.csv) to order the "
                                                   "frames by")
                k = within[i.file] = within.get(i.file, -1) + 1
                keys.append((number or 0, k))
        order = sorted(range(len(infos)), key=keys.__getitem__)
        for a, b in zip(order, order[1:], strict=False):
            if keys[a] == keys[b]:
                if what == "file number":
                    value = f"{keys[a][0]} in its name"
                else:
                    value = f"{keys[a]:g} s" if what == "time" else str(keys[a])
                raise RunFileError(infos[b].file, infos[b].where,
                                   f"holds a frame at the same {what} {value} as {_at(infos[a])}"
                                   f"; expected one frame per {what} (a file given twice, or a "
                                   "restart that wrote the frame again?)")
        self.ordered_by = what
        return order

    def _scan(self, frames, shape, radius, density) -> list[int]:
        """The particles (ids), their sizes and masses from every ``(info, data)`` of
        ``frames``, one frame at a time; returns each frame's particle count."""
        counts = []
        has_ids, elements, first, previous = None, None, None, None
        known = np.empty(0, np.int64)
        statics = {k: [] for k in ("id", "radius", "mass", "shape")}
        n_fixed = None
        for info, data in frames:
            n = len(data.position)
            counts.append(n)
            if n == 0:
                continue
            these = {k for k in _ELEMENTS if getattr(data, k) is not None}
            if elements is None:
                elements, first, has_ids = these, info, data.id is not None
            elif these != elements:
                words = {k: ", ".join(sorted(s)) or "no velocities or orientations"
                         for k, s in (("here", these), ("there", elements))}
                raise RunFileError(info.file, info.where,
                                   f"has {words['here']}; {_at(first)} has {words['there']}: "
                                   "expected the same values in every file of the series")
            elif (data.id is not None) != has_ids:
                raise RunFileError(info.file, info.where,
                                   f"has {'particle ids' if data.id is not None else 'no ids'};"
                                   f" {_at(first)} has {'ids' if has_ids else 'none'}: expected "
                                   "ids in every file of the series, or in none")
            if has_ids:
                new = ~np.isin(data.id, known, assume_unique=True)
                if not new.any():
                    previous = info
                    continue
                rows = np.flatnonzero(new)
                known = np.union1d(known, data.id[rows])
            else:
                if n_fixed is not None:
                    if n != n_fixed:
                        raise RunFileError(info.file, info.where,
                                           f"has {n} particle{'s' * (n != 1)}; {_at(previous)} "
                                           f"has {n_fixed}: "
                                           "without particle ids the particles of two frames "
                                           "are matched by their order, which needs the same "
                                           "count in every file (write the particle ids)")
                    previous = info
                    continue
                n_fixed, rows = n, np.arange(n)
            previous = info
            statics["id"].append(data.id[rows] if has_ids else rows)
            for k in ("radius", "mass", "shape"):
                value = getattr(data, k)
                fill = -1 if k == "shape" else np.nan
                statics[k].append(np.full(len(rows), fill) if value is None else value[rows])
        if first is None:
            raise RunFileError(self.path, "", f"all {len(counts)} frames of its "
                                              f"{len(self.files)} files have 0 particles; "
                                              "expected particles in at least one frame")
        self._elements = elements
        ids = np.concatenate(statics["id"])
        order = np.argsort(ids, kind="stable")
        self.ids = ids[order] if has_ids else None
        self.n_particles = len(ids)
        self._static(*(np.concatenate(statics[k])[order] for k in ("radius", "mass", "shape")),
                     shape, radius, density)
        return counts

    def _static(self, rad, mass, index, shape, radius, density):
        n = self.n_particles
        first = self.files[0]
        shapes = None if shape is not None else self.source.shapes(first)
        if shape is not None:
            self.species = np.zeros(n, np.int64)
            self.shapes = [shape]
            volume = np.full(n, shape.volume)
        elif shapes is not None:
            bad = (index < 0) | (index >= len(shapes))
            if bad.any():
                raise RunFileError(first, "", f"gives a shape index {index[bad][0]} for a "
                                              f"particle; expected 0 .. {len(shapes) - 1} (the "
                                              "shapes of the series)")
            self.species, self.shapes = index.astype(np.int64), list(shapes)
            volume = np.array([s.volume for s in self.shapes])[self.species]
        else:
            missing = ~np.isfinite(rad)
            if missing.any():
                if radius is None:
                    raise RunFileError(first, "", f"records no radius for {int(missing.sum())} of "
                                                  f"the {n} particles; pass the particle radius, "
                                                  "`radius=`, or a shape, `shape=`", ("radius", "shape"))
                rad = np.where(missing, float(radius), rad)
            if not np.all(rad > 0):
                raise RunFileError(first, "", f"records a particle radius {rad[~(rad > 0)][0]:g}; "
                                              "expected radii > 0 m")
            volume = 4.0 / 3.0 * np.pi * rad**3
        if np.all(np.isnan(mass)) and density is not None:
            mass = float(density) * volume
        self.mass = mass
        if shape is None and shapes is None:
            self.species, self.shapes = species_of_spheres(rad, mass)

    def _times(self, dt, frame_interval, require_time) -> np.ndarray:
        infos = self._infos
        steps = [i.step for i in infos]
        numbers = [file_number(i.file.name) for i in infos]
        one_a_file = len({i.file for i in infos}) == len(infos)
        if all(s is not None for s in steps):
            self.step = np.array(steps, dtype=np.int64)
        elif one_a_file and all(k is not None for k in numbers):
            self.step = np.array(numbers, dtype=np.int64)
        else:
            self.step = np.arange(len(infos), dtype=np.int64)
        recorded = all(i.time is not None for i in infos)
        has_steps = all(s is not None for s in steps)
        self.time_hint = (Worded("the time step, `dt=`", ["dt"]) if has_steps or recorded else
                          Worded("the time between frames, `frame_interval=`", ["frame_interval"]))
        if dt is not None and frame_interval is not None:
            raise ParameterError("`dt` and `frame_interval` are two ways to give the times; "
                                 "expected one of them", ["dt", "frame_interval"])
        if recorded:
            if dt is not None or frame_interval is not None:
                name = "dt" if dt is not None else "frame_interval"
                raise RunFileError(self.path, "", f"records its times in every file; `{name}` "
                                                  f"would replace them: leave `{name}` out", [name])
            self.time_source = "each file's recorded time"
            return np.array([i.time for i in infos], dtype=np.float64)
        if has_steps:
            if frame_interval is not None:
                raise RunFileError(self.path, "", "records the step of every frame; give the "
                                                  "time step, `dt=`, not `frame_interval` (time = "
                                                  "step x dt)", ("dt", "frame_interval"))
            if dt is not None:
                self.time_source = f"timestep x dt {float(dt):g} s"
                return self.step * float(dt)
            script = script_settings(self.files[0])
            if script.get("timestep") is not None:
                style = script.get("units")
                unit_style = getattr(self.source, "unit_style", None)
                if not style and callable(unit_style):
                    style = unit_style(self.files[0])
                try:
                    units = lammps_units(style or "si")
                except ValueError as exc:
                    raise RunFileError(script["file"], "", str(exc)) from None
                seconds = script["timestep"] * units.time
                self.time_source = (f"timestep x {seconds:g} s (timestep {script['timestep']:g} "
                                    f"in {script['name']})")
                return self.step * seconds
            self.time_source = ""
            if not require_time:
                return np.full(self.n_frames, np.nan)
            beside = (f"; {script['name']} sets the timestep through a variable or more than "
                      "once" if script else "")
            raise RunFileError(self.path, "", "records steps but no time (no log.lammps, "
                                              "log.liggghts or input script stating 'timestep' "
                                              f"beside its files or in the folder above{beside});"
                                              " pass the time step: `dt=`", ["dt"])
        if dt is not None:
            raise RunFileError(self.path, "", "records neither the step nor the time of its "
                                              "frames, so `dt` (time = step x dt) cannot apply; "
                                              "pass the time between frames: `frame_interval=`",
                               ("dt", "frame_interval"))
        if frame_interval is not None:
            self.time_source = (f"frame index x frame_interval {float(frame_interval):g} s "
                                "(the files record no step or time)")
            return np.arange(self.n_frames) * float(frame_interval)
        self.time_source = ""
        if not require_time:
            return np.full(self.n_frames, np.nan)
        raise RunFileError(self.path, "", "records neither the step nor the time of its frames; pass "
                                          "the time between frames: `frame_interval=`", ["frame_interval"])

    # -- frames -------------------------------------------------------------------------------

    def _load(self, j: int):
        """Frame ``j``'s table and each row's particle index (the last frame read is kept)."""
        if self._cache[0] == j:
            return self._cache[1], self._cache[2]
        info = self._infos[j]
        data = _checked(self.source.read(info), info)
        n = len(data.position)
        if n != self._counts[j]:
            raise RunFileError(info.file, info.where, f"has {n} particles; it had "
                                                      f"{self._counts[j]} when the series was "
                                                      "opened (the file changed: open it again)")
        if self.ids is None:
            where = np.arange(n)
        else:
            where = np.searchsorted(self.ids, data.id) if n else np.empty(0, np.int64)
            if n and (np.any(where >= len(self.ids)) or np.any(self.ids[where] != data.id)):
                raise RunFileError(info.file, info.where, "has particle ids it did not have when "
                                                          "the series was opened (the file "
                                                          "changed: open it again)")
        self._cache = (j, data, where)
        return data, where

    def has(self, name: str) -> bool:
        return name == "position" or name in self._elements

    def _read_element(self, name: str, j: int):
        if not self.has(name):
            return None
        data, where = self._load(j)
        k = 3 if name == "position" else _ELEMENTS[name]
        out = np.full((self.n_particles, k), np.nan)
        value = getattr(data, name)
        if value is not None:
            out[where] = value
        return out

    @property
    def particles_per_frame(self) -> np.ndarray:
        return self._counts.copy()

    def _present(self, j: int):
        if self._counts[j] == self.n_particles:
            return None
        mask = np.zeros(self.n_particles, bool)
        mask[self._load(j)[1]] = True
        return mask

    @property
    def file_size(self) -> int:
        """Total size of the series' files on disk, bytes."""
        return sum(f.stat().st_size for f in self.files)

    @property
    def code_energy(self):
        """The energies the code wrote beside the series (MercuryDPM's ``.ene``), an
        xarray.Dataset over the code's own times in J; ``None`` when it wrote none. The
        analyses recompute the energies from the frames (:func:`flowpost.energy.energy_series`),
        so that every run is measured one way; this is the code's own account beside it."""
        if not hasattr(self, "_code_energy"):
            self._code_energy = self.source.energies(self.files[0])
        return self._code_energy

    def frame_file(self, i: int) -> FrameInfo:
        """Where frame ``i`` comes from: its file, the frame in the file, step, time, count."""
        return self._infos[self._index(i)]
