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
ExaDEM's ``exadem_0000001200.pvtp``), so that ``--dt`` gives the time; except where that number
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
"""

from __future__ import annotations

import collections
import math
import os
import pathlib
import re
import threading
import xml.etree.ElementTree as ET
from typing import NamedTuple

import numpy as np

from flowpost.io.readers.source import FrameData, FrameInfo, Source
from flowpost.io.schema import RunFileError

__all__ = ["SOURCE", "VtkSource"]

_XML_TYPES = {"UnstructuredGrid": "vtu", "PolyData": "vtp", "PUnstructuredGrid": "pvtu",
              "PPolyData": "pvtp", "Collection": "pvd", "RectilinearGrid": "vtr",
              "PRectilinearGrid": "pvtr"}
_GRIDS = ("vtr", "pvtr")
_LEGACY_MAGIC = b"# vtk DataFile Version"
_VTKFILE = re.compile(rb"<VTKFile\b[^>]*?\btype\s*=\s*[\"']([A-Za-z]+)[\"']")
_COMMENT_TIME = re.compile(
    rb"<!--\s*time\s*=?\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eEdD][-+]?\d+)?)", re.IGNORECASE)

_RADIUS = ("radius", "radii", "Radius", "RADIUS")
_DIAMETER = ("diameter", "Diameter", "DIAMETER")
_VELOCITY = ("velocity", "Velocity", "vel", "v", "linVelVec", "velocity_lin", "VELOCITY")
_OMEGA = ("angular_velocity", "AngularVelocity", "angVel", "angVelVec", "omega", "velocity_ang",
          "Angular_velocity", "AngVelocity", "vrot")
_ID = ("id", "Id", "ID", "ids", "Particle_ID", "particle")
_MASS = ("mass", "Mass", "MASS")
_ORIENT = ("orient",)
_CONTACT_ARRAYS = ("Overlap", "ContactRadius", "forceN", "absForceT")

# (name pattern, kind, what): the files codes write for their walls and contacts
_NAMED = [(re.compile(p), kind, what) for p, kind, what in (
    (r"(facets|boxes|pericell|cracks)\.\d+\.vtu$", "walls", "Yade VTKRecorder's facets, boxes, "
     "cell or cracks (*facets.<iter>.vtu, ...)"),
    (r"intrs\.\d+\.vtp$", "contacts", "Yade VTKRecorder's interactions (*intrs.<iter>.vtp)"),
    (r"-(facets|polyhedra)-\d+\.vtk$", "walls", "Yade VTKExporter's facets or polyhedra "
     "(*-facets-<n>.vtk)"),
    (r"-(intrs|contactPoints)-\d+\.vtk$", "contacts", "Yade VTKExporter's interactions "
     "(*-intrs-<n>.vtk)"),
    (r"(Wall|WallDetails|Boundary)_\d+\.vtu$", "walls", "MercuryDPM's walls or boundaries "
     "(*Wall_<n>.vtu)"),
    (r"Interaction_\d+\.vtu$", "contacts", "MercuryDPM's interactions (*Interaction_<n>.vtu)"),
    (r"boundingBox", "walls", "LIGGGHTS' simulation box (*boundingBox*)"),
    (r"^box\.vtp$", "walls", "ExaDEM's simulation box (box.vtp)"),
    (r"^(contact_network|interface)_\d+", "contacts", "ExaDEM's contact network or interfaces"),
)]
# names whose number counts the files written rather than the time steps
_COUNTERS = [re.compile(p) for p in (
    r"-spheres-\d+\.vtk$",                                              # Yade VTKExporter
    r"Particle_\d+\.vtu$",                                              # MercuryDPM
)]
_LAST_NUMBER = re.compile(r"(\d+)\D*$")

# every count a file declares must fit in it: a point takes at least 12 bytes (3 float32),
# which no compressor shrinks by more than ~1000 (zlib's bound is 1032)
_XML_COUNT_PER_BYTE = 100
_XML_COUNT_SLACK = 10_000
_XML_COMPONENTS_MAX = 1 << 12
_PVD_MAX = 1 << 26


class _Summary(NamedTuple):
    """What a file holds, without its arrays."""

    kind: str              # "particles", "walls" or "contacts"
    why: str               # for a file that is not particles: what it is
    n: int
    time: float | None
    step: int | None


_lock = threading.RLock()
_summaries: collections.OrderedDict = collections.OrderedDict()
_tables: collections.OrderedDict = collections.OrderedDict()
_SUMMARIES_KEPT = 4096
_TABLES_KEPT = 2


def _head(path: pathlib.Path, size: int = 4096) -> bytes:
    try:
        with open(path, "rb") as fh:
            return fh.read(size)
    except FileNotFoundError:
        raise RunFileError(path, "", "no such file") from None
    except IsADirectoryError:
        raise RunFileError(path, "", "is a directory; expected a VTK file") from None
    except OSError as exc:
        raise RunFileError(path, "", f"cannot be read ({exc.strerror or exc})") from None


def _format(path: pathlib.Path, head: bytes) -> str:
    """``"legacy"`` or the XML kind (``"vtu"``, ``"vtp"``, ``"pvtu"``, ``"pvtp"``, ``"pvd"``,
    ``"vtr"``, ``"pvtr"``) of a file, by content."""
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    if text.startswith(_LEGACY_MAGIC):
        return "legacy"
    if text.startswith((b"<?xml", b"<VTKFile", b"<!--")):
        m = _VTKFILE.search(head)
        if m and m.group(1).decode() in _XML_TYPES:
            return _XML_TYPES[m.group(1).decode()]
        kind = m.group(1).decode("ascii", "replace") if m else "none"
        raise RunFileError(path, "", f"is an XML file of VTKFile type {kind!r}; expected "
                                     "UnstructuredGrid, PolyData, PUnstructuredGrid, PPolyData "
                                     "or Collection")
    raise RunFileError(path, "", "is not a VTK file; expected one starting with "
                                 "'# vtk DataFile Version' (legacy) or an XML <VTKFile>")


def _stat_key(path: pathlib.Path, extra=()) -> tuple:
    try:
        st = os.stat(path)
    except OSError:
        raise RunFileError(path, "", "no such file") from None
    return (str(path.resolve()), st.st_size, st.st_mtime_ns, *extra)


def _named(path: pathlib.Path) -> tuple[str, str] | None:
    """(kind, what) for a file named as its code names walls or contacts."""
    for pattern, kind, what in _NAMED:
        if pattern.search(path.name):
            return kind, f"it is named like {what}"
    return None


def _name_step(path: pathlib.Path) -> int | None:
    if any(p.search(path.name) for p in _COUNTERS):
        return None
    m = _LAST_NUMBER.search(path.name)
    return int(m.group(1)) if m else None


def _xml_root(path: pathlib.Path, data: bytes, what: str):
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise RunFileError(path, f"line {exc.position[0]}",
                           f"is not well-formed XML ({exc.msg}); expected {what}") from None
    return root


def _pieces(path: pathlib.Path) -> list[pathlib.Path]:
    """The piece files a ``.pvtu``/``.pvtp`` names, each checked to exist."""
    size = os.path.getsize(path)
    if size > _PVD_MAX:
        raise RunFileError(path, "", f"is {size} bytes; expected a parallel VTK summary file "
                                     "(a few kB)")
    root = _xml_root(path, path.read_bytes(), "a parallel VTK file (<VTKFile type=\"P...\">)")
    sources = [p.get("Source") for p in root.iter("Piece")]
    if not sources:
        raise RunFileError(path, "", "names no <Piece Source=...>; expected one piece file per "
                                     "process")
    out = []
    for k, src in enumerate(sources):
        if not src:
            raise RunFileError(path, f"Piece {k}", "has no Source attribute; expected the "
                                                   "piece's file name")
        piece = path.parent / src
        if not piece.is_file():
            raise RunFileError(path, f"Piece {k}", f"names {src}, which does not exist beside "
                                                   "it; expected every piece file")
        out.append(piece)
    return out


def _check_xml_counts(path: pathlib.Path) -> None:
    """Every count an XML file declares fits in its size (VTK allocates what they say)."""
    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        whole = fh.read()
    end = whole.find(b"<AppendedData")
    data = whole if end < 0 else whole[:end]
    # a value takes at least a byte; compressed, a point's 12 bytes at least 1/1032 of that
    compressed = re.search(rb"<VTKFile\b[^>]*\bcompressor\s*=", data) is not None
    n_bound = (_XML_COUNT_PER_BYTE if compressed else 1) * size + _XML_COUNT_SLACK
    entry_bound = (1100 if compressed else 1) * size + _XML_COUNT_SLACK
    largest = 0
    for tag in re.finditer(rb"<(Piece|DataArray|PDataArray|Array)\b([^>]*)>", data):
        element = tag.group(1).decode()
        comps = 1
        for name, value in re.findall(rb"(Number\w+)\s*=\s*[\"']([^\"']*)[\"']", tag.group(2)):
            text = value.strip()
            if not text.isdigit():
                raise RunFileError(path, element, f"{name.decode()} is "
                                                  f"{text[:40].decode('ascii', 'replace')!r}; "
                                                  "expected a non-negative integer")
            count = int(text)
            if name == b"NumberOfComponents":
                if count > _XML_COMPONENTS_MAX:
                    raise RunFileError(path, element, f"NumberOfComponents is {count}; expected "
                                                      f"at most {_XML_COMPONENTS_MAX}")
                comps = count
            else:
                if count > n_bound:
                    raise RunFileError(path, element, f"{name.decode()} is {count} in a file of "
                                                      f"{size} bytes; expected a count that fits "
                                                      "in the file (truncated or damaged?)")
                largest = max(largest, count)
        if largest * comps > entry_bound:
            raise RunFileError(path, element, f"declares {largest} tuples of {comps} components "
                                              f"in a file of {size} bytes; expected counts that "
                                              "fit in the file (truncated or damaged?)")
    _check_xml_blocks(path, whole, entry_bound)


def _attributes(text: bytes) -> dict:
    return {k.decode(): v for k, v in re.findall(rb"(\w+)\s*=\s*[\"']([^\"']*)[\"']", text)}


def _check_xml_blocks(path: pathlib.Path, data: bytes, entry_bound: int) -> None:
    """Every binary block's header (VTK allocates the sizes it says before it decodes them) fits
    in the file: inline ``format="binary"`` and ``format="appended"`` arrays, raw or base64,
    compressed or not."""
    import base64
    import binascii

    size = len(data)
    root = re.search(rb"<VTKFile\b([^>]*)>", data)
    attrs = _attributes(root.group(1)) if root else {}
    hs = 8 if attrs.get("header_type") == b"UInt64" else 4
    word = np.dtype(f"{'>' if attrs.get('byte_order') == b'BigEndian' else '<'}u{hs}")
    compressed = "compressor" in attrs
    limit = 8 * entry_bound

    def check(blob: bytes, encoded: bool, where: str):
        def words(count: int) -> np.ndarray:
            nbytes = count * hs
            if encoded:
                chars = -(-nbytes // 3) * 4
                text = blob[:chars].strip()
                text = text + b"=" * (-len(text) % 4)
                try:
                    raw = base64.b64decode(text, validate=False)
                except (binascii.Error, ValueError):
                    raise RunFileError(path, where, "binary data is not base64; expected VTK's "
                                                    "encoded blocks") from None
            else:
                raw = blob[:nbytes]
            if len(raw) < nbytes:
                raise RunFileError(path, where, "binary data ends inside its block header "
                                                "(truncated?)")
            return np.frombuffer(raw[:nbytes], word).astype(np.float64)

        room = len(blob) * (3 / 4 if encoded else 1)
        if not compressed:
            (nbytes,) = words(1)
            if nbytes > min(room, limit):
                raise RunFileError(path, where, f"binary block says {int(nbytes)} bytes, more "
                                                "than the file holds (truncated or damaged?)")
            return
        nb, bs, last = words(3)
        if nb > size or bs > limit or last > bs or (nb - 1) * bs + (last or bs) > limit:
            raise RunFileError(path, where, f"compressed block header says {int(nb)} blocks of "
                                            f"{int(bs)} bytes, more than the file can hold "
                                            "(truncated or damaged?)")
        if nb and words(3 + int(nb))[3:].sum() > room:
            raise RunFileError(path, where, "compressed blocks are longer than the file "
                                            "(truncated or damaged?)")

    appended = data.find(b"<AppendedData")
    head = data if appended < 0 else data[:appended]
    start = encoded_appended = None
    if appended >= 0:
        tag = re.compile(rb"<AppendedData\b([^>]*)>").match(data, appended)
        underscore = data.find(b"_", tag.end()) if tag else -1
        if underscore < 0:
            raise RunFileError(path, "AppendedData", "has no '_' before its data; expected "
                                                     "VTK's appended data (truncated?)")
        start = underscore + 1
        encoded_appended = _attributes(tag.group(1)).get("encoding", b"raw") != b"raw"
    for k, tag in enumerate(re.finditer(rb"<DataArray\b([^>]*)>", head)):
        a = _attributes(tag.group(1))
        fmt = a.get("format", b"ascii")
        where = f"DataArray {a.get('Name', b'').decode('ascii', 'replace') or k}"
        if fmt == b"binary":
            end = head.find(b"<", tag.end())
            check(head[tag.end():end if end >= 0 else len(head)].strip(), True, where)
        elif fmt == b"appended":
            if start is None:
                raise RunFileError(path, where, "is appended, but the file has no "
                                                "<AppendedData>; expected one (truncated?)")
            offset = a.get("offset", b"").strip()
            if not offset.isdigit() or start + int(offset) >= size:
                raise RunFileError(path, where, f"offset {offset[:20].decode('ascii', 'replace')!r}"
                                                " lies outside the appended data (truncated?)")
            check(data[start + int(offset):], encoded_appended, where)


_LEGACY_SIZES = {"bit": 0, "unsigned_char": 1, "char": 1, "signed_char": 1, "unsigned_short": 2,
                 "short": 2, "unsigned_int": 4, "int": 4, "unsigned_long": 8, "long": 8,
                 "float": 4, "double": 8, "vtkidtype": 4, "vtktypeint64": 8, "vtktypeuint64": 8,
                 "vtktypeint32": 4, "vtktypeuint32": 4, "vtktypeint16": 2, "vtktypeuint16": 2,
                 "vtktypeint8": 1, "vtktypeuint8": 1}
_CELL_SECTIONS = (b"VERTICES", b"LINES", b"POLYGONS", b"TRIANGLE_STRIPS", b"CELLS")
_CELL_TYPE_MAX = 100


class _LegacyWalk:
    """A walk through a legacy file's sections, checking that each is where and as long as its
    keywords say, and that its cells are consistent: VTK's legacy reader trusts all of it (a
    cell that claims more points than its array holds, in particular, is read past its end)."""

    def __init__(self, path: pathlib.Path, data: bytes, binary: bool, version: float):
        self.path, self.data, self.binary, self.version = path, data, binary, version
        self.pos = 0
        self.n_points = 0
        self.size = len(data)

    def fail(self, where: str, problem: str):
        raise RunFileError(self.path, where, problem)

    def line(self) -> list[bytes] | None:
        """The words of the next non-blank line, or None at the end."""
        while self.pos < self.size:
            end = self.data.find(b"\n", self.pos)
            end = self.size if end < 0 else end
            words = self.data[self.pos:end].split()
            self.pos = end + 1
            if words:
                return words
        return None

    def count(self, word: bytes, what: str) -> int:
        if not word.isdigit():
            self.fail(what, f"count is {word[:20].decode('ascii', 'replace')!r}; expected an "
                            "integer")
        value = int(word)
        if value > 2 * self.size + 1000:
            self.fail(what, f"declares {value} values in a file of {self.size} bytes; expected "
                            "counts that fit in the file (truncated or damaged?)")
        return value

    def itemsize(self, word: bytes, what: str) -> int:
        name = word.decode("ascii", "replace").lower()
        if name not in _LEGACY_SIZES:
            self.fail(what, f"data type is {name[:30]!r}; expected a numeric type (string arrays "
                            "are not read: write them in an XML file or leave them out)")
        return _LEGACY_SIZES[name]

    def values(self, count: int, itemsize: int, what: str, dtype=None):
        """Skip (or, with ``dtype``, return) ``count`` values of the section ``what``."""
        if self.binary:
            nbytes = (count + 7) // 8 if itemsize == 0 else count * itemsize
            if self.pos + nbytes > self.size:
                self.fail(what, f"holds {count} values of {max(itemsize, 1)} bytes past the end "
                                "of the file (truncated?)")
            raw = self.data[self.pos:self.pos + nbytes]
            self.pos += nbytes
            if dtype is None:
                return None
            return np.frombuffer(raw, dtype=np.dtype(dtype).newbyteorder(">")).astype(np.int64)
        if dtype is None:
            return self.skip_words(count, what)
        words = self.data[self.pos:].split(None, count)
        if len(words) < count:
            self.fail(what, f"holds {len(words)} values; expected {count} (truncated?)")
        try:
            out = np.array(words[:count], dtype=np.int64)
        except ValueError:
            self.fail(what, "holds a value that is not an integer; expected cell point ids")
        self.pos = self.size - len(words[count]) if len(words) > count else self.size
        return out

    def skip_words(self, count: int, what: str):
        """ASCII: move past ``count`` whitespace-separated values (VTK's reader parses them)."""
        found = 0
        while found < count:
            if self.pos >= self.size:
                self.fail(what, f"holds {found} values; expected {count} (truncated?)")
            sub = self.data[self.pos:self.pos + (1 << 22)]
            if self.pos + len(sub) < self.size:          # end the chunk on white space
                cut = max(sub.rfind(c) for c in (b" ", b"\n", b"\t", b"\r"))
                sub = sub[:cut + 1] if cut > 0 else sub
            words = sub.split(None, count - found)
            if len(words) > count - found:
                self.pos += len(sub) - len(words[-1])
                return
            found += len(words)
            self.pos += len(sub)

    def lines(self, count: int, what: str) -> None:
        """ASCII: move past ``count`` lines (the strings of a string array)."""
        for _k in range(count):
            end = self.data.find(b"\n", self.pos)
            if end < 0:
                self.fail(what, "ends inside a string array (truncated?)")
            self.pos = end + 1

    def metadata(self) -> None:
        """Skip a METADATA block: its lines up to a blank one."""
        while self.pos < self.size:
            end = self.data.find(b"\n", self.pos)
            end = self.size if end < 0 else end
            line = self.data[self.pos:end]
            self.pos = end + 1
            if not line.strip():
                return

    def cells(self, kw: bytes, words: list[bytes]) -> None:
        what = kw.decode()
        if len(words) < 3:
            self.fail(what, f"has {len(words) - 1} counts; expected 2")
        n, total = self.count(words[1], what), self.count(words[2], what)
        if self.version >= 5:
            arrays = {}
            for name in (b"OFFSETS", b"CONNECTIVITY"):
                line = self.line()
                if not line or line[0].upper() != name or len(line) < 2:
                    self.fail(what, f"is not followed by {name.decode()}; expected the version "
                                    "5 cell layout")
                dtype = {8: "i8", 4: "i4"}.get(self.itemsize(line[1], name.decode()))
                if dtype is None:
                    self.fail(name.decode(), "type is not a 4- or 8-byte integer")
                arrays[name] = self.values(n if name == b"OFFSETS" else total,
                                           int(dtype[1]), name.decode(), dtype)
            offsets, conn = arrays[b"OFFSETS"], arrays[b"CONNECTIVITY"]
            if n and (offsets[0] != 0 or offsets[-1] != total or (np.diff(offsets) < 0).any()):
                self.fail("OFFSETS", f"offsets do not rise from 0 to {total}; expected the "
                                     "start of each cell in CONNECTIVITY")
            ids = conn
        else:
            flat = self.values(total, 4, what, "i4")
            if n and flat.size == 2 * n and (flat[0::2] == 1).all():
                ids = flat[1::2]
            else:
                k, cells, ends = 0, 0, []
                while k < total and cells < n:
                    size = int(flat[k])
                    if size < 0 or k + 1 + size > total:
                        self.fail(what, f"cell {cells} claims {size} points past the end of the "
                                        f"section; expected {n} cells in {total} values")
                    ends.append((k + 1, k + 1 + size))
                    k += 1 + size
                    cells += 1
                if cells != n or k != total:
                    self.fail(what, f"holds {cells} cells in {k} values; expected {n} cells in "
                                    f"{total} values")
                mask = np.ones(total, bool)
                mask[[a - 1 for a, _ in ends]] = False
                ids = flat[mask]
        if ids.size and (ids.min() < 0 or ids.max() >= self.n_points):
            self.fail(what, f"names point {int(ids.max() if ids.max() >= self.n_points else ids.min())}"
                            f" of {self.n_points}; expected point ids below {self.n_points}")

    def walk(self) -> None:
        for _ in range(3):                      # version, title, ASCII/BINARY
            end = self.data.find(b"\n", self.pos)
            self.pos = self.size if end < 0 else end + 1
        words = self.line()
        if not words or words[0].upper() != b"DATASET":
            self.fail("DATASET", "expected the DATASET line after the header")
        attached = None                         # the count of POINT_DATA / CELL_DATA
        while (words := self.line()) is not None:
            kw = words[0].upper()
            what = kw.decode("ascii", "replace")[:30]
            if kw == b"POINTS":
                if len(words) < 3:
                    self.fail(what, "expected 'POINTS n type'")
                self.n_points = self.count(words[1], what)
                self.values(3 * self.n_points, self.itemsize(words[2], what), what)
            elif kw in _CELL_SECTIONS:
                self.cells(kw, words)
            elif kw == b"CELL_TYPES":
                n = self.count(words[1] if len(words) > 1 else b"", what)
                types = self.values(n, 4, what, "i4") if self.binary else None
                if types is None:
                    self.skip_words(n, what)
                elif types.size and (types.min() < 0 or types.max() > _CELL_TYPE_MAX):
                    self.fail(what, "holds a cell type that VTK does not have")
            elif kw in (b"POINT_DATA", b"CELL_DATA"):
                attached = self.count(words[1] if len(words) > 1 else b"", what)
            elif kw == b"METADATA":
                self.metadata()
            elif kw == b"FIELD":
                n_arrays = self.count(words[2] if len(words) > 2 else b"", what)
                for _k in range(n_arrays):
                    line = self.line()
                    if line is None:
                        self.fail(what, "ends before its arrays (truncated?)")
                    if line[0] == b"NULL_ARRAY":
                        continue
                    while line is not None and line[0].upper() == b"METADATA":
                        self.metadata()
                        line = self.line()
                    if line is None or len(line) < 4:
                        self.fail(what, "expected an array line 'name components tuples type'")
                    comps, tuples = (self.count(line[1], what), self.count(line[2], what))
                    if comps * tuples > 2 * self.size + 1000:
                        self.fail(what, f"declares an array of {comps} x {tuples} values in a "
                                        f"file of {self.size} bytes (truncated or damaged?)")
                    if line[3].lower() in (b"string", b"utf8_string") and not self.binary:
                        self.lines(comps * tuples, what)     # one string a line
                        continue
                    self.values(comps * tuples, self.itemsize(line[3], what), what)
            elif kw in (b"SCALARS", b"VECTORS", b"NORMALS", b"TENSORS", b"TENSORS6",
                        b"TEXTURE_COORDINATES", b"COLOR_SCALARS", b"GLOBAL_IDS", b"PEDIGREE_IDS",
                        b"LOOKUP_TABLE"):
                if kw != b"LOOKUP_TABLE" and attached is None:
                    self.fail(what, "comes before POINT_DATA or CELL_DATA; expected attribute "
                                    "data after its count")
                if len(words) < 3:
                    self.fail(what, f"expected '{what} name type'")
                if kw == b"LOOKUP_TABLE":
                    n = self.count(words[2], what)
                    self.values(4 * n, 1, what) if self.binary else self.skip_words(4 * n, what)
                elif kw == b"COLOR_SCALARS":
                    comps = self.count(words[2], what)
                    self.values(comps * attached, 1, what) if self.binary else \
                        self.skip_words(comps * attached, what)
                else:
                    comps = {b"VECTORS": 3, b"NORMALS": 3, b"TENSORS": 9, b"TENSORS6": 6}.get(kw, 1)
                    if kw == b"SCALARS" and len(words) > 3:
                        comps = self.count(words[3], what)
                    if kw == b"TEXTURE_COORDINATES":
                        comps = self.count(words[2], what)
                        words = [words[0], words[1], words[3] if len(words) > 3 else b"?"]
                    size = self.itemsize(words[2], what)
                    if kw == b"SCALARS":
                        mark = self.pos
                        line = self.line()
                        if line is None or line[0].upper() != b"LOOKUP_TABLE":
                            self.pos = mark     # VTK accepts SCALARS without a lookup table
                    self.values(comps * attached, size, what)
            else:
                self.fail(what, "is not a section of a legacy POLYDATA or UNSTRUCTURED_GRID "
                                "file (damaged?)")


def _check_legacy(path: pathlib.Path, head: bytes) -> None:
    """Walk a legacy file's sections before VTK reads it (see :class:`_LegacyWalk`)."""
    with open(path, "rb") as fh:
        data = fh.read()
    m = re.match(rb"\s*# vtk DataFile Version\s+(\d+)(?:\.(\d+))?", data)
    version = float(f"{m.group(1).decode()}.{(m.group(2) or b'0').decode()}") if m else 3.0
    binary = head.split(b"\n")[2].strip().upper() == b"BINARY"
    _LegacyWalk(path, data, binary, version).walk()


def _legacy_dataset(path: pathlib.Path, head: bytes) -> str:
    """The ``DATASET`` type of a legacy file, its header checked."""
    lines = head.split(b"\n")
    if len(lines) < 4:
        raise RunFileError(path, "line 1", "ends inside the legacy header; expected the version, "
                                           "a title, ASCII or BINARY and a DATASET line")
    mode = lines[2].strip().upper()
    if mode not in (b"ASCII", b"BINARY"):
        raise RunFileError(path, "line 3", f"is {lines[2].strip()[:40].decode('ascii', 'replace')!r}"
                                           "; expected ASCII or BINARY")
    for line in lines[3:12]:
        words = line.split()
        if not words:
            continue
        if words[0].upper() == b"DATASET" and len(words) >= 2:
            return words[1].decode("ascii", "replace").upper()
        break
    raise RunFileError(path, "line 4", "has no DATASET line after the header; expected e.g. "
                                       "'DATASET POLYDATA' or 'DATASET UNSTRUCTURED_GRID'")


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


def _cell_dimensions(mesh) -> set[int]:
    """The dimensions (0 vertices, 1 lines, 2 faces, 3 volumes) of the mesh's cells."""
    from vtkmodules import vtkCommonDataModel as dm

    vtk_obj = mesh
    if isinstance(vtk_obj, dm.vtkPolyData):
        dims = set()
        for count, dim in ((vtk_obj.GetNumberOfVerts(), 0), (vtk_obj.GetNumberOfLines(), 1),
                           (vtk_obj.GetNumberOfPolys(), 2), (vtk_obj.GetNumberOfStrips(), 2)):
            if count:
                dims.add(dim)
        return dims
    if mesh.n_cells == 0:
        return set()
    # vtkCellTypeUtilities since VTK 9.6, vtkCellTypes before
    utilities = getattr(dm, "vtkCellTypeUtilities", dm.vtkCellTypes)
    return {utilities.GetDimension(int(t)) for t in np.unique(np.asarray(mesh.celltypes))}


def _find(data, names, components):
    """The first of ``names`` in ``data`` with ``components`` components: (name, array)."""
    for name in names:
        if name in data.keys():
            a = np.asarray(data[name])
            if a.dtype.kind not in "fiub":
                continue
            comps = 1 if a.ndim == 1 else a.shape[1]
            if comps == components and a.ndim <= 2:
                return name, a
    return None, None


def _field_value(mesh, names):
    fd = mesh.field_data
    for name in names:
        if name in fd.keys():
            a = np.asarray(fd[name]).ravel()
            if a.size and a.dtype.kind in "fiu":
                return name, a[0]
    return None, None


def _finite(path, name, a, expected="a finite number"):
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.flatnonzero(bad.reshape(len(a), -1).any(axis=1))[0])
        raise RunFileError(path, f"array {name!r}", f"point {i} is {a[i]}; expected {expected}")


def _table(path: pathlib.Path, mesh) -> tuple[_Summary, FrameData | None]:
    """The summary of a read file and, for particles, its arrays, checked."""
    pd = mesh.point_data
    n = int(mesh.n_points)
    time = step = None
    name, value = _field_value(mesh, ("TimeValue", "TIME"))
    if name is not None:
        time = float(value)
        if not math.isfinite(time):
            raise RunFileError(path, f"field data {name!r}", f"is {time}; expected a finite time")
    else:
        m = _COMMENT_TIME.search(_head(path, 4096))
        if m:
            time = float(m.group(1).replace(b"D", b"E").replace(b"d", b"e"))
    name, value = _field_value(mesh, ("CYCLE",))
    if name is not None and float(value).is_integer():
        step = int(value)
    elif time is None:
        step = _name_step(path)

    r_name, radius = _find(pd, _RADIUS, 1)
    d_name, diameter = (None, None) if r_name else _find(pd, _DIAMETER, 1)
    named = _named(path)
    kind, why = "particles", ""
    if named:
        kind, why = named
    elif r_name is None and d_name is None:
        dims = _cell_dimensions(mesh)
        if dims - {0}:
            if dims <= {0, 1}:
                kind, why = "contacts", "it holds lines (contacts between centres) and no radius"
            else:
                kind, why = "walls", ("it holds triangles, polygons or volumes (walls or "
                                      "meshes) and no radius array")
        elif any(c in pd.keys() for c in _CONTACT_ARRAYS) and _find(pd, _VELOCITY, 3)[0] is None:
            kind, why = "contacts", "it holds points with contact arrays (Overlap, ...)"
    if kind != "particles":
        return _Summary(kind, why, n, time, step), None

    position = np.asarray(mesh.points, dtype=np.float64).reshape(n, 3)
    _finite(path, "points", position, "a finite position")
    if r_name is not None:
        radius = radius.astype(np.float64)
    elif d_name is not None:
        radius = 0.5 * diameter.astype(np.float64)
        r_name = d_name
    if radius is not None:
        bad = np.flatnonzero(~(radius > 0) | ~np.isfinite(radius))
        if len(bad):
            raise RunFileError(path, f"array {r_name!r}", f"point {int(bad[0])} is "
                                                          f"{radius[bad[0]]:g}; expected > 0")
    arrays = {}
    for key, names, comps in (("velocity", _VELOCITY, 3), ("angular_velocity", _OMEGA, 3),
                              ("mass", _MASS, 1), ("orientation", _ORIENT, 4)):
        name, a = _find(pd, names, comps)
        if name is not None:
            a = a.astype(np.float64)
            _finite(path, name, a)
            arrays[key] = a
    if "mass" in arrays and (arrays["mass"] < 0).any():
        i = int(np.flatnonzero(arrays["mass"] < 0)[0])
        raise RunFileError(path, "array 'mass'", f"point {i} is {arrays['mass'][i]:g}; "
                                                 "expected a mass >= 0")
    if "orientation" in arrays:
        q = arrays["orientation"]
        norm = np.linalg.norm(q, axis=1)
        bad = np.flatnonzero(np.abs(norm - 1.0) > 1e-3)
        if len(bad):
            raise RunFileError(path, "array 'orient'", f"point {int(bad[0])} has a quaternion of "
                                                       f"norm {norm[bad[0]]:g}; expected 1")
        arrays["orientation"] = q / norm[:, None]
    ids = None
    id_name, raw = _find(pd, _ID, 1)
    if id_name is not None:
        if raw.dtype.kind == "f":
            _finite(path, id_name, raw, "an integer id")
            if (raw != np.round(raw)).any() or (np.abs(raw) > 2**53).any():
                i = int(np.flatnonzero((raw != np.round(raw)) | (np.abs(raw) > 2**53))[0])
                raise RunFileError(path, f"array {id_name!r}", f"point {i} is {float(raw[i]):g}; "
                                                               "expected an integer id")
        elif raw.dtype.kind == "u" and raw.size and raw.max() > np.iinfo(np.int64).max:
            i = int(np.argmax(raw))
            raise RunFileError(path, f"array {id_name!r}", f"point {i} is {raw[i]}; expected an "
                                                           "id below 2^63")
        ids = raw.astype(np.int64)
        order = np.argsort(ids, kind="stable")
        twice = np.flatnonzero(np.diff(ids[order]) == 0)
        if len(twice):
            a, b = sorted(order[twice[0]:twice[0] + 2])
            raise RunFileError(path, f"array {id_name!r}", f"id {ids[a]} appears twice (points "
                                                           f"{a} and {b}); expected unique ids")
    data = FrameData(position=position, id=ids, velocity=arrays.get("velocity"),
                     angular_velocity=arrays.get("angular_velocity"),
                     orientation=arrays.get("orientation"), radius=radius,
                     mass=arrays.get("mass"))
    return _Summary("particles", "", n, time, step), data


def _load(path: pathlib.Path, want_data: bool):
    """The summary (and, if ``want_data``, the arrays) of one VTK data file (not a ``.pvd``)."""
    head = _head(path)
    fmt = _format(path, head)
    if fmt == "pvd":
        raise RunFileError(path, "", "is a .pvd collection; expected a data file (.vtk, .vtu, "
                                     ".vtp, .pvtu, .pvtp)")
    pieces = _pieces(path) if fmt in ("pvtu", "pvtp") else []
    key = _stat_key(path, tuple(_stat_key(p) for p in pieces))
    with _lock:
        summary = _summaries.get(key)
        if summary is not None and (not want_data or summary.kind != "particles"):
            _summaries.move_to_end(key)
            return summary, None
        if want_data and key in _tables:
            _tables.move_to_end(key)
            return _summaries[key], _tables[key]
    named = _named(path)
    if fmt in _GRIDS or named is not None:
        kind, why = named or ("walls", "it is a grid (a box or a field), not points")
        summary, data = _Summary(kind, why, 0, None, None), None
    else:
        if fmt == "legacy":
            dataset = _legacy_dataset(path, head)
            if dataset not in ("POLYDATA", "UNSTRUCTURED_GRID"):
                summary = _Summary("walls", f"it is a DATASET {dataset} (a box or a field), "
                                            "not points", 0, None, None)
                _remember(key, summary, None)
                return summary, None
            _check_legacy(path, head)
        else:
            for f in (path, *pieces):
                _check_xml_counts(f)
        mesh = _vtk_read(path, fmt)
        try:
            summary, data = _table(path, mesh)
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


class _DataSet(NamedTuple):
    index: int             # its place among the collection's DataSet elements
    file: pathlib.Path
    time: float | None


def _collection(path: pathlib.Path) -> list[list[_DataSet]]:
    """The ``DataSet`` elements of a ``.pvd``, grouped by ``timestep`` (the parts of a frame),
    in the file's order."""
    size = os.path.getsize(path)
    if size > _PVD_MAX:
        raise RunFileError(path, "", f"is {size} bytes; expected a .pvd collection of at most "
                                     f"{_PVD_MAX} bytes")
    root = _xml_root(path, path.read_bytes(), 'a ParaView collection (<VTKFile type="Collection">)')
    if root.tag != "VTKFile" or root.get("type") != "Collection":
        raise RunFileError(path, "", f"root element is <{root.tag} type={root.get('type')!r}>; "
                                     'expected <VTKFile type="Collection">')
    groups: dict = {}
    for k, ds in enumerate(root.iter("DataSet")):
        where = f"DataSet {k}"
        name = ds.get("file")
        if not name:
            raise RunFileError(path, where, "has no file attribute; expected the file of the "
                                            "frame")
        stamp = ds.get("timestep")
        time = None
        if stamp is not None:
            try:
                time = float(stamp)
            except ValueError:
                raise RunFileError(path, where, f"timestep is {stamp[:40]!r}; expected a "
                                                "number") from None
            if not math.isfinite(time):
                raise RunFileError(path, where, f"timestep is {stamp}; expected a finite time")
        file = path.parent / name
        if not file.is_file():
            raise RunFileError(path, where, f"names {name}, which does not exist beside it; "
                                            "expected every file of the collection")
        if _format(file, _head(file)) == "pvd":
            raise RunFileError(path, where, f"names {name}, a collection; expected a data file")
        groups.setdefault(("t", time) if time is not None else ("k", k), []).append(
            _DataSet(k, file, time))
    return list(groups.values())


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
            _format(pathlib.Path(path), head)
        except RunFileError:
            return False
        return True

    def role(self, path) -> str:
        """``"particles"`` or ``"walls"`` (walls, boxes and contacts: see the module's text);
        a ``.pvd`` is particles when one of its files is."""
        path = pathlib.Path(path)
        if _format(path, _head(path)) == "pvd":
            for group in _collection(path):
                for ds in group:
                    if _load(ds.file, False)[0].kind == "particles":
                        return "particles"
            return "walls"
        if _named(path):
            return "walls"
        return "particles" if _load(path, False)[0].kind == "particles" else "walls"

    def frames(self, path) -> list[FrameInfo]:
        """One frame for a data file; one per ``timestep`` of a ``.pvd`` (``key``: its place
        among the collection's times), whose particle files are read to count the particles."""
        path = pathlib.Path(path)
        if _format(path, _head(path)) != "pvd":
            summary = self._particles_summary(path)
            return [FrameInfo(path, 0, summary.step, summary.time, summary.n, "")]
        out = []
        for key, group in enumerate(_collection(path)):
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
        if _format(path, _head(path)) != "pvd":
            data = self._particles(path)
            parts = [data]
        else:
            groups = _collection(path)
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
        fmt = _format(path, _head(path))
        if fmt == "pvd":
            return [ds.file for group in _collection(path) for ds in group]
        if fmt in ("pvtu", "pvtp"):
            return _pieces(path)
        return []

    def units_note(self, path) -> str:
        return "VTK states no units: the file's numbers are taken as SI (m, m/s, rad/s, kg, s)"

    @staticmethod
    def _particles_summary(path: pathlib.Path) -> _Summary:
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
