"""Writing run files frame by frame (H5MD 1.1 profile, docs/schema.md).

The file is opened in HDF5's single-writer/multiple-reader (SWMR) mode: every object is created up
front, each frame only grows datasets, and the file is flushed after each frame. SWMR orders the
writes so that the file on disk is consistent at every moment; a writer killed at any point leaves a
file that :func:`flowpost.io.open_run` reads with every frame flushed before the kill, and a run
can be inspected (``flowpost info``) while it is still being written.

Within a frame the ``value`` datasets are written before the ``step``/``time`` datasets; the reader
counts frames by the shortest ``time`` dataset, so a half-written frame is never read.
"""

from __future__ import annotations

import contextlib
import os
import pathlib
from collections.abc import Mapping, Sequence

import h5py
import numpy as np
from numpy.typing import ArrayLike

from flowpost.core.checks import as_array, as_int
from flowpost.io.schema import (
    CONTACT_KEYS,
    DISSIPATION_COLUMNS,
    ENERGY_NAMES,
    H5MD_UNITS_VERSION,
    H5MD_VERSION,
    PARTICLE_GROUP,
    SCHEMA_VERSION,
    TRAJECTORY_ELEMENTS,
    ShapeRecord,
)

__all__ = ["RunWriter", "RunFileBusy", "run_lock"]

_ENERGY_GROUP = "/observables/energy"
_SEGMENT_GROUP = "/observables/dissipation_by_segment"


class RunFileBusy(FileExistsError):
    """The run file is being written by another process (see :func:`run_lock`)."""


@contextlib.contextmanager
def run_lock(path):
    """Hold ``<path>.lock`` exclusively while this process writes the run file ``path``.

    A second writer of the same run, ``flowpost simulate --resume`` while the first run still
    goes, gets :class:`RunFileBusy` at once, naming the first one's PID. Without it the second
    would replace the file under the first, whose later frames would go to a deleted file.

    The lock is an advisory ``flock``: it dies with its process, so a killed run leaves no stale
    lock, and the lock file is removed on release. Where ``fcntl`` is missing (Windows) nothing
    is locked.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not on POSIX
        yield
        return
    lock = pathlib.Path(str(path) + ".lock")
    lock.parent.mkdir(parents=True, exist_ok=True)
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise RunFileBusy(f"{path} is being written by another process (PID {pid}); wait "
                              f"for it to end, or stop it (kill -TERM {pid}), before writing "
                              "it") from None
        try:  # the holder may have removed the file just before this lock was taken
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(lock)
        os.close(fd)


def _fixed(text: str) -> np.bytes_:
    """A fixed-length ASCII string attribute value, as H5MD 1.1 requires for names, versions
    and units (h5py writes a ``str`` as a variable-length UTF-8 string)."""
    return np.bytes_(str(text).encode("ascii"))


def _create_element(group: h5py.Group, name: str, tail: tuple[int, ...], unit: str,
                    dtype=np.float64) -> h5py.Group:
    """A time-dependent H5MD element: ``step``, ``time`` and ``value`` grown one frame per chunk."""
    g = group.create_group(name)
    g.create_dataset("step", shape=(0,), maxshape=(None,), dtype=np.int64, chunks=(256,))
    g.create_dataset("time", shape=(0,), maxshape=(None,), dtype=np.float64, chunks=(256,))
    g["time"].attrs["unit"] = _fixed("s")
    chunks = (1, *tail) if tail else (256,)
    v = g.create_dataset("value", shape=(0, *tail), maxshape=(None, *tail), dtype=dtype,
                         chunks=chunks)
    v.attrs["unit"] = _fixed(unit)
    return g


def _set_attr(node, key: str, value) -> None:
    if isinstance(value, str):
        node.attrs[key] = value
    elif isinstance(value, Mapping):
        raise ValueError(f"parameters attribute {key!r} is a mapping; expected a scalar or array")
    else:
        node.attrs[key] = np.asarray(value)


class RunWriter:
    """Write a run file one output frame at a time.

    Parameters
    ----------
    path : str or path-like
        The file to create. An existing file is refused unless ``overwrite=True``.
    shapes : sequence of ShapeRecord
        The particle species (``/parameters/shapes/<k>``).
    species : (N,) array_like of int
        Index into ``shapes`` of each particle.
    mass : (N,) array_like of float, kg
        Mass of each particle.
    parameters : mapping, optional
        ``{"contact": {class: {"kn": N/m, "en2": 1, "kt": N/m, "mu": 1}}, "scene": {name: value}}``.
        Scene values are scalars or strings (attributes) or arrays (datasets; e.g.
        ``substrate_vertices`` (V, 3) m and ``substrate_triangles`` (T, 3)).
    scenario_toml : str, optional
        The complete scenario text the run was made from.
    segment_edges : (S + 1,) array_like of float, m, optional
        Edges of the X segments of ``dissipation_by_segment``; ``None`` writes no segment data.
    energy_names : sequence of str, optional
        The cumulative energies written each frame (default :data:`ENERGY_NAMES`); an empty
        sequence writes none (a run from a code that does not account energy).
    overwrite : bool
        Replace an existing file.
    creator : str
        Name written to ``/h5md/creator``.

    Examples
    --------
    >>> import tempfile, os
    >>> from flowpost.io import RunWriter, box_shape, open_run
    >>> path = os.path.join(tempfile.mkdtemp(), "run.h5")
    >>> with RunWriter(path, [box_shape(0.031, 0.008, 0.015)], species=[0, 0],
    ...                mass=[0.0063, 0.0063], energy_names=()) as w:
    ...     w.append_frame(0, 0.0, position=[[0, 0.1, 0], [0.05, 0.1, 0]],
    ...                    orientation=[[1, 0, 0, 0]] * 2, velocity=[[0, 0, 0]] * 2,
    ...                    angular_velocity=[[0, 0, 0]] * 2)
    >>> open_run(path).n_frames
    1
    """

    def __init__(
        self,
        path: str | os.PathLike,
        shapes: Sequence[ShapeRecord],
        species: ArrayLike,
        mass: ArrayLike,
        parameters: Mapping | None = None,
        scenario_toml: str = "",
        segment_edges: ArrayLike | None = None,
        energy_names: Sequence[str] = ENERGY_NAMES,
        overwrite: bool = False,
        creator: str = "flowpost",
    ) -> None:
        self.path = pathlib.Path(path)
        shapes = list(shapes)
        if not shapes or not all(isinstance(s, ShapeRecord) for s in shapes):
            raise ValueError("shapes must be a non-empty sequence of flowpost.io.ShapeRecord")
        species = as_array(species, "species", shape=(None,), dtype=np.int64)
        mass = as_array(mass, "mass", shape=(len(species),))
        if len(species) == 0:
            raise ValueError("species is empty; expected at least one particle")
        if species.min() < 0 or species.max() >= len(shapes):
            raise ValueError(
                f"species has values in {species.min()}..{species.max()}; expected 0..{len(shapes) - 1}"
            )
        if np.any(mass <= 0):
            raise ValueError("mass has values <= 0; expected positive masses in kg")
        if segment_edges is not None:
            segment_edges = as_array(segment_edges, "segment_edges", shape=(None,), min_rows=2)
            if np.any(np.diff(segment_edges) <= 0):
                raise ValueError("segment_edges is not strictly increasing")
        self.energy_names = tuple(energy_names)
        self.n_particles = len(species)
        self.n_segments = 0 if segment_edges is None else len(segment_edges) - 1
        self.n_frames = 0
        self._last_time = -np.inf

        if self.path.exists() and not overwrite:
            raise FileExistsError(f"{self.path} exists; pass overwrite=True to replace it")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = h5py.File(self.path, "w", libver="latest")
        try:
            self._create_layout(shapes, species, mass, parameters or {}, scenario_toml,
                                segment_edges, creator)
            self._file.swmr_mode = True
            self._file.flush()
        except BaseException:
            self._file.close()
            self.path.unlink(missing_ok=True)
            raise
        self._bind()

    # -- layout -------------------------------------------------------------------------------

    def _create_layout(self, shapes, species, mass, parameters, scenario_toml, segment_edges,
                       creator):
        from flowpost.core.version import __version__

        f = self._file
        f.attrs["flowpost_schema"] = SCHEMA_VERSION
        h5md = f.create_group("h5md")
        h5md.attrs["version"] = np.array(H5MD_VERSION, dtype=np.int32)
        h5md.create_group("author").attrs["name"] = _fixed("flowpost user")
        c = h5md.create_group("creator")
        c.attrs["name"] = _fixed(creator)
        c.attrs["version"] = _fixed(__version__)
        units = h5md.create_group("modules").create_group("units")
        units.attrs["version"] = np.array(H5MD_UNITS_VERSION, dtype=np.int32)
        units.attrs["system"] = _fixed("SI")

        particles = f.create_group(PARTICLE_GROUP)
        box = particles.create_group("box")
        box.attrs["dimension"] = np.int32(3)
        box.attrs["boundary"] = np.array([b"none"] * 3)
        n = len(species)
        for name, (tail, unit) in TRAJECTORY_ELEMENTS.items():
            _create_element(particles, name, (n, *tail), unit)
        particles.create_dataset("species", data=species.astype(np.int32))
        m = particles.create_dataset("mass", data=mass)
        m.attrs["unit"] = _fixed("kg")

        params = f.create_group("parameters")
        sg = params.create_group("shapes")
        for k, s in enumerate(shapes):
            g = sg.create_group(str(k))
            g.attrs["name"] = s.name
            g.create_dataset("vertices", data=s.vertices).attrs["unit"] = _fixed("m")
            g.create_dataset("edges", data=s.edges)
            g.create_dataset("faces", data=s.faces)
            g.attrs["sweep_radius"] = s.sweep_radius
            g.attrs["volume"] = s.volume
            g.attrs["principal_inertia"] = s.principal_inertia
        cg = params.create_group("contact")
        for cls, values in dict(parameters.get("contact", {})).items():
            g = cg.create_group(cls)
            missing = [k for k in CONTACT_KEYS if k not in values]
            if missing:
                raise ValueError(f"parameters['contact'][{cls!r}] lacks {missing}; expected "
                                 f"{list(CONTACT_KEYS)}")
            for key, value in values.items():
                g.attrs[key] = float(value)
        scene = params.create_group("scene")
        for key, value in dict(parameters.get("scene", {})).items():
            arr = None if isinstance(value, str) else np.asarray(value)
            if arr is not None and arr.ndim >= 1 and arr.size > 1 and key.startswith("substrate"):
                scene.create_dataset(key, data=arr)
            else:
                _set_attr(scene, key, value)
        params.create_group("scenario").attrs["toml"] = scenario_toml

        obs = f.create_group("observables")
        energy = obs.create_group("energy")
        for name in self.energy_names:
            _create_element(energy, name, (), "J")
        if segment_edges is not None:
            g = _create_element(obs, "dissipation_by_segment", (self.n_segments, 4), "J")
            g.attrs["columns"] = np.array([c.encode() for c in DISSIPATION_COLUMNS])
            g.attrs["segment_edges"] = segment_edges

    def _bind(self):
        f = self._file
        self._traj = {name: f[f"{PARTICLE_GROUP}/{name}"] for name in TRAJECTORY_ELEMENTS}
        self._energy = {name: f[f"{_ENERGY_GROUP}/{name}"] for name in self.energy_names}
        self._segments = f[_SEGMENT_GROUP] if _SEGMENT_GROUP in f else None

    # -- frames -------------------------------------------------------------------------------

    def append_frame(self, step: int, time: float, position: ArrayLike, orientation: ArrayLike,
                     velocity: ArrayLike, angular_velocity: ArrayLike,
                     energy: Mapping[str, float] | None = None,
                     dissipation_by_segment: ArrayLike | None = None) -> None:
        """Append one output frame and flush it to disk.

        Parameters
        ----------
        step : int
            Integration step number.
        time : float, s
            Simulated time; strictly increasing from frame to frame.
        position, velocity, angular_velocity : (N, 3) array_like of float
            Centre of mass (m), its velocity (m/s), angular velocity in the lab frame (rad/s).
        orientation : (N, 4) array_like of float
            Unit quaternions (w, x, y, z), body -> lab.
        energy : mapping of str to float, J, optional
            Cumulative energies, one for each of the writer's ``energy_names``.
        dissipation_by_segment : (S, 4) array_like of float, J, optional
            Cumulative dissipation per X segment, columns :data:`DISSIPATION_COLUMNS`.
        """
        if self._file is None:
            raise ValueError(f"{self.path}: the writer is closed")
        n = self.n_particles
        step = as_int(step, "step", minimum=0)
        time = float(time)
        if not np.isfinite(time) or time <= self._last_time:
            raise ValueError(f"time is {time}; expected a finite time > the previous frame's "
                             f"{self._last_time}")
        values = {
            "position": as_array(position, "position", shape=(n, 3)),
            "orientation": as_array(orientation, "orientation", shape=(n, 4)),
            "velocity": as_array(velocity, "velocity", shape=(n, 3)),
            "angular_velocity": as_array(angular_velocity, "angular_velocity", shape=(n, 3)),
        }
        energy = dict(energy or {})
        if set(energy) != set(self.energy_names):
            raise ValueError(f"energy has keys {sorted(energy)}; expected {sorted(self.energy_names)}")
        segments = None
        if self._segments is not None:
            if dissipation_by_segment is None:
                raise ValueError("dissipation_by_segment is None; this file was opened with "
                                 f"segment_edges, so expected ({self.n_segments}, 4)")
            segments = as_array(dissipation_by_segment, "dissipation_by_segment",
                                shape=(self.n_segments, 4))
        elif dissipation_by_segment is not None:
            raise ValueError("dissipation_by_segment given but the writer has no segment_edges")

        i = self.n_frames
        groups = [(self._traj[k], values[k]) for k in TRAJECTORY_ELEMENTS]
        groups += [(self._energy[k], float(energy[k])) for k in self.energy_names]
        if segments is not None:
            groups.append((self._segments, segments))
        # values first, then the step/time that make the frame count (see module docstring)
        for g, v in groups:
            g["value"].resize(i + 1, axis=0)
            g["value"][i] = v
        for g, _ in groups:
            g["step"].resize(i + 1, axis=0)
            g["step"][i] = step
            g["time"].resize(i + 1, axis=0)
            g["time"][i] = time
        self._file.flush()
        self.n_frames = i + 1
        self._last_time = time

    # -- life cycle ---------------------------------------------------------------------------

    def close(self) -> None:
        """Flush and close the file (idempotent)."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    @classmethod
    def reopen(cls, path, n_frames: int | None = None) -> RunWriter:
        """Continue writing an existing run file, keeping its first ``n_frames`` frames.

        Used to resume a killed simulation from a checkpoint. The file is rewritten through a
        temporary copy that replaces it only once complete, so a crash here loses nothing.
        Works on a file whose writer was killed (SWMR consistency flags still set).

        Parameters
        ----------
        path : path-like
            A run file written by :class:`RunWriter`.
        n_frames : int, optional
            Frames to keep (default: all complete frames).
        """
        from flowpost.io.hdf5 import count_frames, open_hdf5

        path = pathlib.Path(path)
        tmp = path.with_name(path.name + ".reopen-tmp")
        with open_hdf5(path) as src:
            available = count_frames(src, path)
            keep = available if n_frames is None else as_int(n_frames, "n_frames", minimum=0,
                                                             maximum=available)
            with h5py.File(tmp, "w", libver="latest") as dst:
                for key, value in src.attrs.items():
                    dst.attrs[key] = value
                for name in src:
                    src.copy(src[name], dst, name=name)
                times = []

                def shrink(name, obj):
                    if isinstance(obj, h5py.Dataset) and obj.maxshape and obj.maxshape[0] is None:
                        obj.resize(keep, axis=0)
                        if name.endswith("position/time"):
                            times.append(obj[keep - 1] if keep else -np.inf)

                dst.visititems(shrink)
        os.replace(tmp, path)

        self = cls.__new__(cls)
        self.path = path
        self._file = h5py.File(path, "r+", libver="latest")
        self._file.swmr_mode = True
        f = self._file
        self.energy_names = tuple(f[_ENERGY_GROUP]) if _ENERGY_GROUP in f else ()
        self.n_particles = f[f"{PARTICLE_GROUP}/species"].shape[0]
        self.n_segments = (f[f"{_SEGMENT_GROUP}/value"].shape[1] if _SEGMENT_GROUP in f else 0)
        self.n_frames = keep
        self._last_time = float(times[0]) if times else -np.inf
        self._bind()
        return self
