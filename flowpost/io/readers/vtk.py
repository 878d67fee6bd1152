"""VTK files of DEM codes' particles: legacy ``.vtk``, XML ``.vtu``/``.vtp``, parallel
``.pvtu``/``.pvtp`` and ParaView ``.pvd`` collections.

Most DEM codes can write their spheres for ParaView: Yade's ``VTKRecorder``
(``<fileName>spheres.<iter>.vtu``) and ``export.VTKExporter`` (``<base>-spheres-<n>.vtk``),
MercuryDPM (``<name>Particle_<n>.vtu``), LIGGGHTS' ``dump custom/vtk`` (``dump<step>.vtk``,
``.vtu``, ``.vtp``, ``.pvtu``, ``.pvtp``), ExaDEM (``exadem_<step>.pvtp`` and its folder of
pieces), MFIX-DEM (``PARTICLES_<n>.vtp`` and ``PARTICLES.pvd``). A file is recognised by its
content (:meth:`VtkSource.sniff`), never by its name, and read with VTK's own readers (the
``vtk`` package pyvista is built on: pyvista has no reader class for ``.pvtp``, so the readers
are VTK's ``vtkXML*Reader`` and ``vtkDataSetReader`` for every kind, their output wrapped by
pyvista); a ``.pvd`` is parsed here (its ``DataSet`` elements) and its files read as above.

What is read, per point (each name as the codes write it, first match wins):

===================  =================================================================
centre               the points (MercuryDPM's ``Position``, MFIX's ``coordinates``, ...)
radius               ``radius``, ``radii`` (Yade), ``Radius`` (MercuryDPM), ``RADIUS``;
                     or half of ``diameter``, ``Diameter`` (MFIX), ``DIAMETER``
velocity             ``velocity``, ``Velocity``, ``vel``, ``v`` (LIGGGHTS), ``linVelVec``
                     (Yade), ``velocity_lin`` (LIGGGHTS ``dump atom/vtk``), ``VELOCITY``
angular velocity     ``angular_velocity``, ``AngularVelocity`` (MercuryDPM), ``angVel``,
                     ``angVelVec`` (Yade), ``omega`` (LIGGGHTS), ``velocity_ang``,
                     ``Angular_velocity`` (MFIX), ``AngVelocity``, ``vrot`` (ExaDEM)
id                   ``id`` (Yade, LIGGGHTS, ExaDEM), ``Id`` (MercuryDPM), ``ID``, ``ids``,
                     ``Particle_ID`` (MFIX 21.x), ``particle`` (flowpost's own export)
mass                 ``mass``, ``Mass``, ``MASS``
orientation          ``orient`` (ExaDEM: the quaternion w, x, y, z, body to lab)
===================  =================================================================

An array of the wrong number of components is passed over (LIGGGHTS names a lone ``vx``
``vx``, not ``v``). Arrays must be point data: VTK cell data is not read.

**Walls and contacts** are never particles. A file is not read as particles when

- its name is one its code gives its walls or contacts: Yade's ``facets.<i>.vtu``,
  ``boxes.<i>.vtu``, ``pericell.<i>.vtu``, ``cracks.<i>.vtu``, ``intrs.<i>.vtp``,
  ``-facets-``/``-polyhedra-``/``-intrs-``/``-contactPoints-`` ``<n>.vtk``, MercuryDPM's
  ``Wall_<n>``/``WallDetails_<n>``/``Boundary_<n>``/``Interaction_<n>.vtu``, LIGGGHTS'
  ``*boundingBox*``, ExaDEM's ``box.vtp``, ``contact_network_<n>``, ``interface_<n>``;
- it holds no radius array and cells of one dimension or more: lines (Yade's interactions:
  contacts), triangles, polygons, strips or volumes (facets, meshes, boxes: walls), or it is a
  grid (LIGGGHTS' bounding box, a ``RECTILINEAR_GRID`` or ``.vtr``);
- it holds points only, no radius and a contact's arrays (``Overlap``, ``ContactRadius``:
  MercuryDPM's interactions).

:meth:`VtkSource.role` says ``"walls"`` for all of them: a contact file is no more a particle
file than a wall is, and the :class:`~flowpost.io.readers.source.Source` contract knows the two
roles; :meth:`VtkSource.frames` and :meth:`VtkSource.read` refuse such a file, saying which it is.

**Steps and times.** A frame's time is, in this order, the field data ``TimeValue`` (VTK's and
ParaView's convention) or ``TIME`` (VisIt's), a header comment ``<!-- time 0.01-->``
(MercuryDPM) or ``<!-- Time = 1.0E-002 sec. -->`` (MFIX), or, for a file of a ``.pvd``, its
``DataSet``'s ``timestep``. Its step is the field data ``CYCLE`` or, for a file that records no
time, the last number of its name (Yade's ``spheres.1200.vtu``, LIGGGHTS' ``dump1200.vtk``,
ExaDEM's ``exadem_0000001200.pvtp``), so that ``dt`` gives the time; except where that number
counts the files written: Yade ``VTKExporter``'s ``-<n>.vtk`` (a snapshot counter unless
``numLabel`` was given) and MercuryDPM's ``Particle_<n>.vtu`` (whose files state their time in
their comment anyway) have no step, and a series orders them by that number. A file of a ``.pvd``
takes no step from its name (the collection gives the times).

**Ids.** Where a file has none (Yade's ``VTKRecorder`` without its ``id`` recorder, MFIX), a
series matches particles by order.

Units: VTK states none; the numbers are taken as SI (m, m/s, rad/s, kg, s).

A file is checked before VTK reads it (every count it declares and every binary block's
header against its size, a legacy file's sections and cells walked, every piece of a parallel
file present): VTK trusts them, and a damaged one makes it allocate without bound or read past an
array's end. VTK's own errors are caught. A damaged file is a
:class:`~flowpost.io.RunFileError` naming it, never a traceback, a crash or a hang.

Listing a file reads it (VTK reads a file whole): its particle count, time and step are kept
while its size and modification time are unchanged, and the arrays of the last two files read,
so that listing then reading a frame reads it once. A ``.pvd``'s or a parallel file's own files
are :meth:`VtkSource.members`.

The parts, one module each: what a file is by its head and name
(:mod:`~flowpost.io.readers.vtk_files`), the checks of XML files and the parsing of ``.pvd``
collections (:mod:`~flowpost.io.readers.vtk_xml`), the walk of legacy files
(:mod:`~flowpost.io.readers.vtk_legacy`), and the particle table from a data set VTK read
(:mod:`~flowpost.io.readers.vtk_table`); here, VTK's readers, the memory of files read and
:class:`VtkSource`.
"""

from __future__ import annotations

import collections
import pathlib
import threading

import numpy as np

from flowpost.io.readers.source import FrameData, FrameInfo, Source
from flowpost.io.readers.vtk_files import GRIDS, file_format, named_role, read_head, stat_key
from flowpost.io.readers.vtk_legacy import check_legacy, legacy_dataset
from flowpost.io.readers.vtk_table import Summary, mesh_table
from flowpost.io.readers.vtk_xml import check_xml_counts, collection, piece_files
from flowpost.io.schema import RunFileError

__all__ = ["SOURCE", "VtkSource"]

_lock = threading.RLock()
_summaries: collections.OrderedDict = collections.OrderedDict()
_tables: collections.OrderedDict = collections.OrderedDict()
_SUMMARIES_KEPT = 4096
_TABLES_KEPT = 2


def _vtk_read(path: pathlib.Path, fmt: str):
    """VTK's reader of ``fmt`` on ``path``, its errors caught; the output wrapped by pyvista."""
    import pyvista as pv
    from vtkmodules import vtkIOLegacy, vtkIOXML

    reader = {"vtu": vtkIOXML.vtkXMLUnstructuredGridReader,
              "vtp": vtkIOXML.vtkXMLPolyDataReader,
              "pvtu": vtkIOXML.vtkXMLPUnstructuredGridReader,
              "pvtp": vtkIOXML.vtkXMLPPolyDataReader,
              "legacy": vtkIOLegacy.vtkDataSetReader}[fmt]()
    reader.SetFileName(str(path))
    if fmt == "legacy":
        for what in ("Scalars", "Vectors", "Normals", "Tensors", "ColorScalars", "TCoords",
                     "Fields"):
            getattr(reader, f"ReadAll{what}On")()
    with _lock, pv.vtk_verbosity("off"), \
            pv.VtkErrorCatcher(raise_errors=False, send_to_logging=False) as caught:
        reader.Update()
    errors = [e.alert for e in caught.events if e.kind == "ERROR"]
    if errors:
        message = " ".join(str(errors[0]).split())[:300]
        raise RunFileError(path, "", f"cannot be read: {message} (damaged or truncated?)")
    out = reader.GetOutput()
    if out is None:
        raise RunFileError(path, "", "cannot be read: VTK returned no data set")
    try:
        return pv.wrap(out)
    except (TypeError, ValueError, KeyError, IndexError) as exc:
        raise RunFileError(path, "", f"cannot be read: {' '.join(str(exc).split())[:200]} "
                                     "(damaged?)") from None



def _load(path: pathlib.Path, want_data: bool):
    """The summary (and, if ``want_data``, the arrays) of one VTK data file (not a ``.pvd``)."""
    head = read_head(path)
    fmt = file_format(path, head)
    if fmt == "pvd":
        raise RunFileError(path, "", "is a .pvd collection; expected a data file (.vtk, .vtu, "
                                     ".vtp, .pvtu, .pvtp)")
    pieces = piece_files(path) if fmt in ("pvtu", "pvtp") else []
    key = stat_key(path, tuple(stat_key(p) for p in pieces))
    with _lock:
        summary = _summaries.get(key)
        if summary is not None and (not want_data or summary.kind != "particles"):
            _summaries.move_to_end(key)
            return summary, None
        if want_data and key in _tables:
            _tables.move_to_end(key)
            return _summaries[key], _tables[key]
    named = named_role(path)
    if fmt in GRIDS or named is not None:
        kind, why = named or ("walls", "it is a grid (a box or a field), not points")
        summary, data = Summary(kind, why, 0, None, None), None
    else:
        if fmt == "legacy":
            dataset = legacy_dataset(path, head)
            if dataset not in ("POLYDATA", "UNSTRUCTURED_GRID"):
                summary = Summary("walls", f"it is a DATASET {dataset} (a box or a field), "
                                           "not points", 0, None, None)
                _remember(key, summary, None)
                return summary, None
            check_legacy(path, head)
        else:
            for f in (path, *pieces):
                check_xml_counts(f)
        mesh = _vtk_read(path, fmt)
        try:
            summary, data = mesh_table(path, mesh)
        except RunFileError:
            raise
        except (TypeError, ValueError, KeyError, IndexError) as exc:
            # pyvista's view of a data set VTK read without error but cannot describe (an
            # array without a name, of another length than the points, ...)
            raise RunFileError(path, "", f"cannot be read: {' '.join(str(exc).split())[:200]} "
                                         "(damaged?)") from None
    _remember(key, summary, data)
    return summary, data


def _remember(key, summary, data):
    with _lock:
        _summaries[key] = summary
        _summaries.move_to_end(key)
        while len(_summaries) > _SUMMARIES_KEPT:
            _summaries.popitem(last=False)
        if data is not None:
            _tables[key] = data
            _tables.move_to_end(key)
            while len(_tables) > _TABLES_KEPT:
                _tables.popitem(last=False)




class VtkSource(Source):
    """VTK particle files: legacy, XML, parallel XML and ParaView collections; see the module's
    text."""

    name = "vtk"
    label = "VTK (legacy .vtk, XML .vtu/.vtp, parallel .pvtu/.pvtp, ParaView .pvd)"

    def sniff(self, path, head: bytes) -> bool:
        """A legacy file (``# vtk DataFile Version``) or an XML ``<VTKFile`` of type
        ``UnstructuredGrid``, ``PolyData``, ``PUnstructuredGrid``, ``PPolyData``,
        ``Collection`` or ``RectilinearGrid`` (LIGGGHTS' bounding boxes, which are walls)."""
        try:
            file_format(pathlib.Path(path), head)
        except RunFileError:
            return False
        return True

    def role(self, path) -> str:
        """``"particles"`` or ``"walls"`` (walls, boxes and contacts: see the module's text);
        a ``.pvd`` is particles when one of its files is."""
        path = pathlib.Path(path)
        if file_format(path, read_head(path)) == "pvd":
            for group in collection(path):
                for ds in group:
                    if _load(ds.file, False)[0].kind == "particles":
                        return "particles"
            return "walls"
        if named_role(path):
            return "walls"
        return "particles" if _load(path, False)[0].kind == "particles" else "walls"

    def frames(self, path) -> list[FrameInfo]:
        """One frame for a data file; one per ``timestep`` of a ``.pvd`` (``key``: its place
        among the collection's times), whose particle files are read to count the particles."""
        path = pathlib.Path(path)
        if file_format(path, read_head(path)) != "pvd":
            summary = self._particles_summary(path)
            return [FrameInfo(path, 0, summary.step, summary.time, summary.n, "")]
        out = []
        for key, group in enumerate(collection(path)):
            parts = [ds for ds in group if _load(ds.file, False)[0].kind == "particles"]
            if not parts:
                continue
            n = sum(_load(ds.file, False)[0].n for ds in parts)
            where = f"DataSet {parts[0].index} ({parts[0].file.name})"
            out.append(FrameInfo(path, key, None, group[0].time, n, where))
        if not out:
            raise RunFileError(path, "", "lists no particle file (only walls or contacts); "
                                         "expected the collection of the particles")
        return out

    def read(self, info: FrameInfo) -> FrameData:
        """The particles of one frame: a data file's, or the particle parts of one ``timestep``
        of a ``.pvd`` (joined)."""
        path = pathlib.Path(info.file)
        if file_format(path, read_head(path)) != "pvd":
            data = self._particles(path)
            parts = [data]
        else:
            groups = collection(path)
            if not 0 <= info.key < len(groups):
                raise RunFileError(path, "", f"has {len(groups)} timesteps; frame {info.key} was "
                                             "listed (file changed?)")
            parts = [d for d in (self._particles(ds.file, quiet=True) for ds in groups[info.key])
                     if d is not None]
            data = _join(path, parts)
        n = len(data.position)
        if n != info.n:
            raise RunFileError(path, info.where, f"has {n} particles; it had {info.n} when "
                                                 "listed (file changed?)")
        return data

    def members(self, path) -> list[pathlib.Path]:
        """The files a ``.pvd`` (its ``DataSet`` files) or a ``.pvtu``/``.pvtp`` (its pieces)
        reads, which a series of the folder should leave out; ``[]`` for other files."""
        path = pathlib.Path(path)
        fmt = file_format(path, read_head(path))
        if fmt == "pvd":
            return [ds.file for group in collection(path) for ds in group]
        if fmt in ("pvtu", "pvtp"):
            return piece_files(path)
        return []

    def units_note(self, path) -> str:
        return "VTK states no units: the file's numbers are taken as SI (m, m/s, rad/s, kg, s)"

    @staticmethod
    def _particles_summary(path: pathlib.Path) -> Summary:
        summary, _ = _load(path, False)
        if summary.kind != "particles":
            raise RunFileError(path, "", f"holds {summary.kind}, not particles ({summary.why}); "
                                         "expected a particle file")
        return summary

    @staticmethod
    def _particles(path: pathlib.Path, quiet: bool = False) -> FrameData | None:
        summary, data = _load(path, True)
        if summary.kind != "particles":
            if quiet:
                return None
            raise RunFileError(path, "", f"holds {summary.kind}, not particles ({summary.why}); "
                                         "expected a particle file")
        return data


def _join(path: pathlib.Path, parts: list[FrameData]) -> FrameData:
    """The parts of one frame of a collection as one table (an array only where every part has
    it)."""
    if len(parts) == 1:
        return parts[0]
    fields = {}
    for name in FrameData._fields:
        arrays = [getattr(p, name) for p in parts]
        fields[name] = None if any(a is None for a in arrays) else np.concatenate(arrays)
    if fields["id"] is not None and len(np.unique(fields["id"])) < len(fields["id"]):
        raise RunFileError(path, "", "parts of one timestep share particle ids; expected each "
                                     "particle in one part")
    return FrameData(**fields)


#: The instance :class:`flowpost.io.readers.series.SeriesRun` uses.
SOURCE = VtkSource()
