"""VTK XML files checked before VTK reads them, and ParaView ``.pvd`` collections parsed.

VTK's XML readers allocate what a file declares (its counts, its binary blocks' headers) before
they read it, so every count and header is checked here against the file's size first; a
parallel file's pieces must all be present. A ``.pvd`` is parsed here (its ``DataSet`` elements),
not by VTK. Part of the VTK reader, :mod:`flowpost.io.readers.vtk`.
"""

from __future__ import annotations

import math
import os
import pathlib
import re
import xml.etree.ElementTree as ET
from typing import NamedTuple

import numpy as np

from flowpost.io.readers.vtk_files import file_format, read_head
from flowpost.io.schema import RunFileError

__all__ = ["DataSet", "check_xml_counts", "collection", "piece_files"]

# every count a file declares must fit in it: a point takes at least 12 bytes (3 float32),
# which no compressor shrinks by more than ~1000 (zlib's bound is 1032)
_XML_COUNT_PER_BYTE = 100
_XML_COUNT_SLACK = 10_000
_XML_COMPONENTS_MAX = 1 << 12
_PVD_MAX = 1 << 26


def _xml_root(path: pathlib.Path, data: bytes, what: str):
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise RunFileError(path, f"line {exc.position[0]}",
                           f"is not well-formed XML ({exc.msg}); expected {what}") from None
    return root


def piece_files(path: pathlib.Path) -> list[pathlib.Path]:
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


def check_xml_counts(path: pathlib.Path) -> None:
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



class DataSet(NamedTuple):
    index: int             # its place among the collection's DataSet elements
    file: pathlib.Path
    time: float | None


def collection(path: pathlib.Path) -> list[list[DataSet]]:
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
        if file_format(file, read_head(file)) == "pvd":
            raise RunFileError(path, where, f"names {name}, a collection; expected a data file")
        groups.setdefault(("t", time) if time is not None else ("k", k), []).append(
            DataSet(k, file, time))
    return list(groups.values())
