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
  proposes ``axes`` from the conf's gravity).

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

The parts: the shape library, :mod:`flowpost.io.readers.rockable_shapes`; the conf's parsing,
:mod:`flowpost.io.readers.rockable_conf`; here, the bodies' shapes and masses and
:class:`RockableSource`.
"""

from __future__ import annotations

import functools
import pathlib
import re

import numpy as np

from flowpost.io.readers.rockable_conf import Conf, conf_head, parse_conf
from flowpost.io.readers.rockable_shapes import CACHE, LibraryShape, file_key, read_shape_library
from flowpost.io.readers.source import FrameData, FrameInfo, Source
from flowpost.io.schema import RunFileError, ShapeRecord
from flowpost.io.wording import Worded

__all__ = ["SOURCE", "LibraryShape", "RockableSource", "read_shape_library"]

_HEADER = re.compile(rb"\A\s*Rockable[ \t]+(\d{1,2}-\d{1,2}-\d{4})\b")


def _library_of(conf: Conf) -> tuple[pathlib.Path, dict[str, LibraryShape]]:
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


@functools.lru_cache(maxsize=CACHE)
def _species(key: tuple[str, int, int]):
    """(shape index (n,), ShapeRecord list, mass (n,)) of one conf's particles."""
    conf = parse_conf(key, True)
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
    """``axes`` that puts flowpost's Y against the conf's gravity, as a rotation (a mirror
    would turn the bodies into their mirror images, exact only for symmetric shapes): a template
    of :mod:`flowpost.io.wording` naming ``axes``."""
    g = None if gravity is None else np.asarray(gravity, dtype=np.float64)
    if g is None or not np.linalg.norm(g) > 0:
        return "no gravity in the conf: choose `axes=` yourself"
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
    return (f"gravity {g_text} ({along}): `axes={axes}` puts Y up without mirroring the "
            f"bodies{flow_text}")


class RockableSource(Source):
    """Rockable ``conf<i>`` files (and ExaDEM's ``write_conf_rockable``), see the module."""

    name = "rockable-conf"
    label = "Rockable conf file (conf<i>) with its .shp shape library"

    def sniff(self, path: pathlib.Path, head: bytes) -> bool:
        return _HEADER.match(head) is not None

    def frames(self, path: pathlib.Path) -> list[FrameInfo]:
        conf = conf_head(path)
        return [FrameInfo(pathlib.Path(path), 0, None, conf.time, conf.n, "")]

    def read(self, info: FrameInfo) -> FrameData:
        key = file_key(pathlib.Path(info.file), "a Rockable conf file")
        conf = parse_conf(key, True)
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
        return list(_species(file_key(pathlib.Path(path), "a Rockable conf file"))[1])

    def units_note(self, path: pathlib.Path) -> str:
        conf = conf_head(path)
        return Worded(f"the conf's own (Rockable has no unit system); {_axes_hint(conf.gravity)}",
                      ["axes"])

    def keeps_order(self, path: pathlib.Path) -> bool:
        """Whether the bodies of ``path`` keep their order from one conf to the next (Rockable's
        saveConf: yes; ExaDEM's write_conf_rockable, which writes no ids: no, so that a series of
        its confs cannot match its particles)."""
        return conf_head(path).by_rockable

    def notes(self, path: pathlib.Path) -> list[str]:
        """What a user should know about how ``path`` was read, one sentence each."""
        conf = conf_head(path)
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
