"""VTK legacy files (``# vtk DataFile Version``) checked before VTK reads them: the header,
then every section and cell walked.

VTK's legacy reader trusts a file's keywords and counts (a cell that claims more points than its
array holds is read past its end), so a file is walked here first, section by section, and a
damaged one is a :class:`~flowpost.io.RunFileError` naming where. Part of the VTK reader,
:mod:`flowpost.io.readers.vtk`.
"""

from __future__ import annotations

import pathlib
import re

import numpy as np

from flowpost.io.schema import RunFileError

__all__ = ["check_legacy", "legacy_dataset"]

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


def check_legacy(path: pathlib.Path, head: bytes) -> None:
    """Walk a legacy file's sections before VTK reads it (see :class:`_LegacyWalk`)."""
    with open(path, "rb") as fh:
        data = fh.read()
    m = re.match(rb"\s*# vtk DataFile Version\s+(\d+)(?:\.(\d+))?", data)
    version = float(f"{m.group(1).decode()}.{(m.group(2) or b'0').decode()}") if m else 3.0
    binary = head.split(b"\n")[2].strip().upper() == b"BINARY"
    _LegacyWalk(path, data, binary, version).walk()


def legacy_dataset(path: pathlib.Path, head: bytes) -> str:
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

