"""What a VTK file is, told by its first bytes and its name: legacy or which XML kind, and
whether its code names it as walls or contacts; the step a file's name gives.

Part of the VTK reader, :mod:`flowpost.io.readers.vtk` (whose text says which names and which
kinds are read, and why).
"""

from __future__ import annotations

import os
import pathlib
import re

from flowpost.io.schema import RunFileError

__all__ = ["COMMENT_TIME", "GRIDS", "file_format", "name_step", "named_role", "read_head",
           "stat_key"]

_XML_TYPES = {"UnstructuredGrid": "vtu", "PolyData": "vtp", "PUnstructuredGrid": "pvtu",
              "PPolyData": "pvtp", "Collection": "pvd", "RectilinearGrid": "vtr",
              "PRectilinearGrid": "pvtr"}
GRIDS = ("vtr", "pvtr")
_LEGACY_MAGIC = b"# vtk DataFile Version"
_VTKFILE = re.compile(rb"<VTKFile\b[^>]*?\btype\s*=\s*[\"']([A-Za-z]+)[\"']")
COMMENT_TIME = re.compile(
    rb"<!--\s*time\s*=?\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eEdD][-+]?\d+)?)", re.IGNORECASE)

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


def read_head(path: pathlib.Path, size: int = 4096) -> bytes:
    try:
        with open(path, "rb") as fh:
            return fh.read(size)
    except FileNotFoundError:
        raise RunFileError(path, "", "no such file") from None
    except IsADirectoryError:
        raise RunFileError(path, "", "is a directory; expected a VTK file") from None
    except OSError as exc:
        raise RunFileError(path, "", f"cannot be read ({exc.strerror or exc})") from None


def file_format(path: pathlib.Path, head: bytes) -> str:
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


def stat_key(path: pathlib.Path, extra=()) -> tuple:
    try:
        st = os.stat(path)
    except OSError:
        raise RunFileError(path, "", "no such file") from None
    return (str(path.resolve()), st.st_size, st.st_mtime_ns, *extra)


def named_role(path: pathlib.Path) -> tuple[str, str] | None:
    """(kind, what) for a file named as its code names walls or contacts."""
    for pattern, kind, what in _NAMED:
        if pattern.search(path.name):
            return kind, f"it is named like {what}"
    return None


def name_step(path: pathlib.Path) -> int | None:
    if any(p.search(path.name) for p in _COUNTERS):
        return None
    m = _LAST_NUMBER.search(path.name)
    return int(m.group(1)) if m else None

