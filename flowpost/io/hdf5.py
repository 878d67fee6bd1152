"""Opening HDF5 files so that a damaged one fails fast with a message, never hangs.

HDF5's single-writer/multiple-reader (SWMR) read mode retries every metadata read whose checksum
fails, with growing sleeps in between (100 attempts by default): on a damaged file that is a hang of
a minute or more. A reader needs SWMR only for a file that a writer has open (or had open when it
was killed), which the superblock's consistency flags say. So :func:`open_hdf5` reads the superblock
itself first, and

- refuses a file whose recorded end (the superblock's end-of-file address) lies beyond its size on
  disk: a truncated copy, whose missing bytes HDF5 would otherwise read as zeros;
- opens in SWMR mode only when the SWMR-write flag is set, with a bounded number of metadata read
  attempts (:data:`SWMR_READ_ATTEMPTS`), else in plain read mode (one attempt: a bad checksum is an
  error at once);
- turns every exception HDF5 raises into a :class:`RunFileError` naming the file.

:func:`hdf5_errors` does the same for reads after opening (a damaged dataset found on access).
The readers' small helpers on an open file live here too: :func:`count_frames`,
:func:`require` and :func:`read_attrs`.
"""

from __future__ import annotations

import contextlib
import ctypes
import pathlib
import struct
import sys
from typing import NamedTuple

from flowpost.io.schema import PARTICLE_GROUP, RunFileError

__all__ = ["SWMR_READ_ATTEMPTS", "Superblock", "count_frames", "hdf5_errors", "open_hdf5",
           "read_attrs", "read_superblock", "require"]

SIGNATURE = b"\x89HDF\r\n\x1a\n"
SWMR_READ_ATTEMPTS = 16
# superblock v3 file consistency flags (HDF5 file format spec, "Superblock Version 3")
_FLAG_WRITE = 0x01
_FLAG_SWMR_WRITE = 0x04
_UNDEFINED = 0xFFFFFFFFFFFFFFFF


class Superblock(NamedTuple):
    """What :func:`read_superblock` finds at the start of an HDF5 file (addresses in bytes)."""

    version: int
    offset: int            # where the superblock starts (after a user block)
    flags: int             # file consistency flags
    base_address: int
    end_address: int       # the end-of-file address: the file's size as HDF5 recorded it
    size_of_lengths: int = 8

    @property
    def swmr_write(self) -> bool:
        """A writer has the file open in SWMR mode (or was killed while it had)."""
        return self.version >= 3 and bool(self.flags & _FLAG_SWMR_WRITE)


def read_superblock(path) -> Superblock | None:
    """The superblock of the HDF5 file at ``path``, or ``None`` when it has no HDF5 signature.

    The signature is searched at byte 0, 512, 1024, 2048, ... (HDF5 allows a user block before it).

    Raises
    ------
    RunFileError
        The signature is there but the superblock is cut short or of an unknown version.
    """
    path = pathlib.Path(path)
    with open(path, "rb") as fh:
        size = fh.seek(0, 2)
        offset = 0
        while offset + len(SIGNATURE) <= size:
            fh.seek(offset)
            if fh.read(len(SIGNATURE)) == SIGNATURE:
                head = fh.read(96)
                return _parse_superblock(path, offset, head)
            offset = 512 if offset == 0 else offset * 2
    return None


def _parse_superblock(path, offset, head) -> Superblock:
    def cut():
        return RunFileError(path, "", f"the HDF5 superblock at byte {offset} is cut short "
                                      "(truncated file); expected a complete HDF5 file")

    if not head:
        raise cut()
    version = head[0]
    if version in (0, 1):
        # version, free-space v, root-group v, reserved, shared-header v, sizeof offsets,
        # sizeof lengths, reserved, leaf K (2), internal K (2), flags (4)
        if len(head) < 16:
            raise cut()
        size_o, size_l = head[5], head[6]
        flags = struct.unpack_from("<I", head, 12)[0]
        pos = 16 + (4 if version == 1 else 0)
    elif version in (2, 3):
        if len(head) < 4:
            raise cut()
        size_o, size_l = head[1], head[2]
        flags = head[3]
        pos = 4
    else:
        raise RunFileError(path, "", f"the HDF5 superblock version is {version}; expected 0..3 "
                                     "(the file is damaged, or written by an unknown HDF5)")
    if size_o not in (2, 4, 8) or size_l not in (2, 4, 8):
        raise RunFileError(path, "", f"the HDF5 superblock gives {size_o}-byte addresses and "
                                     f"{size_l}-byte lengths; expected 2, 4 or 8 (the file is "
                                     "damaged)")
    fmt = {2: "<H", 4: "<I", 8: "<Q"}[size_o]
    # base address, then (v0/1) free-space address or (v2/3) extension address, then end of file
    if len(head) < pos + 3 * size_o:
        raise cut()
    base = struct.unpack_from(fmt, head, pos)[0]
    end = struct.unpack_from(fmt, head, pos + 2 * size_o)[0]
    return Superblock(version, offset, flags, base, end, size_l)


def _set_read_attempts(fapl, attempts: int) -> bool:
    """Bound HDF5's SWMR metadata read attempts on a file-access property list (h5py does not
    wrap ``H5Pset_metadata_read_attempts``; it is called in the HDF5 library h5py loaded)."""
    lib = _hdf5_library()
    if lib is None:
        return False
    fn = lib.H5Pset_metadata_read_attempts
    fn.argtypes = [ctypes.c_int64, ctypes.c_uint]
    fn.restype = ctypes.c_int
    return fn(fapl.id, attempts) >= 0


_LIBRARY: list = []


def _hdf5_library():
    if not _LIBRARY:
        lib = None
        with contextlib.suppress(OSError):
            if sys.platform.startswith("linux"):
                with open("/proc/self/maps") as fh:
                    paths = {line.split()[-1] for line in fh if "libhdf5" in line
                             and "libhdf5_hl" not in line and line.split()[-1].startswith("/")}
                for p in sorted(paths):
                    candidate = ctypes.CDLL(p)
                    if hasattr(candidate, "H5Pset_metadata_read_attempts"):
                        lib = candidate
                        break
            if lib is None:
                lib = ctypes.CDLL(None)
                if not hasattr(lib, "H5Pset_metadata_read_attempts"):
                    lib = None
        _LIBRARY.append(lib)
    return _LIBRARY[0]


def check_hdf5_file(path) -> Superblock:
    """Check that ``path`` is a complete HDF5 file (it exists, has a superblock, and is not shorter
    than its recorded end); return its superblock."""
    path = pathlib.Path(path)
    if not path.exists():
        raise RunFileError(path, "", "no such file")
    if path.is_dir():
        raise RunFileError(path, "", "is a directory; expected an HDF5 run file")
    sb = read_superblock(path)
    if sb is None:
        raise RunFileError(path, "", "is not an HDF5 file; expected an HDF5 run file "
                                     "(H5MD profile, see docs/schema.md)")
    size = path.stat().st_size
    if sb.end_address != _UNDEFINED and sb.offset + sb.base_address + sb.end_address > size:
        recorded = sb.offset + sb.base_address + sb.end_address
        raise RunFileError(path, "", f"is truncated: HDF5 recorded {recorded} bytes but the file "
                                     f"has {size}; copy the file again")
    check_global_heaps(path, sb.size_of_lengths)
    return sb


_GCOL = b"GCOL\x01\x00\x00\x00"


def check_global_heaps(path, size_of_lengths: int = 8) -> None:
    """Walk every global heap collection of the file (where HDF5 keeps variable-length strings)
    as HDF5 does, and refuse one that would send HDF5 into an endless loop.

    Global heaps carry no checksum, and HDF5 (up to at least 2.0) loops forever on a collection
    whose object sizes do not add up (an object of size 0 that does not advance the walk). The
    collections are found by their signature and version (8 bytes)."""
    import mmap

    fmt = {2: "<H", 4: "<I", 8: "<Q"}[size_of_lengths]
    header = 8 + size_of_lengths              # signature, version, reserved, collection size
    object_header = 8 + size_of_lengths       # index, refcount, reserved, size
    with open(path, "rb") as fh:
        if fh.seek(0, 2) == 0:
            return
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            at = mm.find(_GCOL)
            while at >= 0:
                _check_collection(path, mm, at, fmt, header, object_header, size_of_lengths)
                at = mm.find(_GCOL, at + 1)


def _check_collection(path, mm, at, fmt, header, object_header, size_l):
    def bad(why):
        return RunFileError(path, "", f"its global heap at byte {at} is damaged ({why}); HDF5 "
                                      "cannot read the file's variable-length strings")

    if at + header > len(mm):
        raise bad("cut short")
    size = struct.unpack_from(fmt, mm, at + 8)[0]
    end = at + size
    if size < header or end > len(mm):
        raise bad(f"it claims {size} bytes")
    p = at + header
    while p < end:
        if p + object_header > end:       # too small for an object: free space (as HDF5 does)
            break
        index = struct.unpack_from("<H", mm, p)[0]
        length = struct.unpack_from(fmt, mm, p + 8)[0]
        step = object_header + ((length + 7) & ~7) if index > 0 else length
        if step <= 0 or p + step > end:
            raise bad(f"object {index} at byte {p} has size {length}")
        p += step


def open_hdf5(path):
    """Open an HDF5 file read-only, safely (see the module docstring); returns an ``h5py.File``.

    Raises
    ------
    RunFileError
        Missing, not HDF5, truncated, or damaged; the message names the file and what is wrong.
    """
    import h5py

    path = pathlib.Path(path)
    sb = check_hdf5_file(path)
    with hdf5_errors(path, "", "cannot be opened by HDF5"):
        if not sb.swmr_write:
            return h5py.File(path, "r")
        fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
        fapl.set_fclose_degree(h5py.h5f.CLOSE_STRONG)
        if not _set_read_attempts(fapl, SWMR_READ_ATTEMPTS):
            # no way to bound the retries: refuse rather than risk a hang
            raise RunFileError(path, "", "is marked as being written (SWMR) and this HDF5 "
                                         "cannot bound its read retries; wait for the writer to "
                                         "finish, or run 'h5clear -s' on a copy")
        fid = h5py.h5f.open(bytes(path), h5py.h5f.ACC_RDONLY | h5py.h5f.ACC_SWMR_READ, fapl=fapl)
        return h5py.File(fid)


@contextlib.contextmanager
def hdf5_errors(path, where: str = "", what: str = "cannot be read"):
    """Turn any exception from HDF5 inside the block into a :class:`RunFileError` naming ``path``
    and ``where`` (a :class:`RunFileError` passes through unchanged)."""
    try:
        yield
    except RunFileError:
        raise
    except Exception as exc:   # h5py raises OSError, RuntimeError, KeyError, ValueError, ...
        text = str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)
        detail = text.strip().splitlines()[0] if text.strip() else type(exc).__name__
        raise RunFileError(path, where, f"{what}: the file is damaged (HDF5: {detail})") from exc


def check_stored(path, dataset, n_frames: int) -> None:
    """Check that the first ``n_frames`` entries along axis 0 of ``dataset`` are stored in the
    file: every chunk they fall in is allocated and lies inside the file. A missing chunk would
    read as the fill value (zeros) and a chunk beyond the end as zeros too: both are errors here.
    """
    import numpy as np

    if n_frames <= 0 or dataset.shape == () or dataset.size == 0:
        return
    size = pathlib.Path(path).stat().st_size
    with hdf5_errors(path, dataset.name, "cannot be read"):
        if dataset.chunks is None:
            offset = dataset.id.get_offset()
            if offset is None:
                raise RunFileError(path, dataset.name, "was never written (its data would read "
                                                       "as zeros); the file is damaged")
            if offset + dataset.id.get_storage_size() > size:
                raise RunFileError(path, dataset.name, "lies beyond the end of the file "
                                                       "(truncated)")
            return
        step = dataset.chunks[0]
        covered = np.zeros(-(-n_frames // step), bool)
        beyond = []

        def visit(info):
            k = info.chunk_offset[0] // step
            if k < len(covered):
                covered[k] = True
                if info.byte_offset + info.size > size:
                    beyond.append(info.chunk_offset[0])

        dataset.id.chunk_iter(visit)
    if beyond:
        raise RunFileError(path, dataset.name, f"frame {min(beyond)} lies beyond the end of the "
                                               "file (truncated); copy the file again")
    if not covered.all():
        first = int(np.argmin(covered)) * step
        raise RunFileError(path, dataset.name, f"frame {first} was never written (it would read "
                                               "as zeros); the file is damaged")


def count_frames(f, path, check: bool = True) -> int:
    """Complete frames in an open run file: the shortest ``time`` (and ``value``) dataset of the
    time-dependent elements (the writer writes ``time`` last in each frame)."""
    import h5py

    lengths = []
    elements = []

    def visit(name, obj):
        if isinstance(obj, h5py.Group) and "time" in obj and "value" in obj:
            lengths.append(min(obj["time"].shape[0], obj["value"].shape[0]))
            elements.append(obj)

    with hdf5_errors(path, "", "cannot be read"):
        f.visititems(visit)
    if not lengths:
        raise RunFileError(path, PARTICLE_GROUP, "no time-dependent element (step/time/value)")
    n = min(lengths)
    if check:
        for g in elements:
            for key in ("step", "time", "value"):
                if key in g:
                    check_stored(path, g[key], n)
    return n


def require(f, path, where: str, group: bool = False):
    """The dataset (or, with ``group``, the group) at ``where`` in the open file ``f``; a
    :class:`RunFileError` naming the file and the path when it is missing or of the other kind."""
    import h5py

    if where not in f:
        raise RunFileError(path, where, "missing; expected by the flowpost run-file schema")
    node = f[where]
    if not isinstance(node, h5py.Group if group else h5py.Dataset):
        raise RunFileError(path, where, f"is not {'a group' if group else 'a dataset'}")
    return node


def read_attrs(node) -> dict:
    """The attributes of an HDF5 object as Python values: bytes decoded to str, string arrays to
    lists of str, NumPy scalars to Python scalars."""
    import numpy as np

    out = {}
    for k, v in node.attrs.items():
        if isinstance(v, bytes):
            v = v.decode()
        elif isinstance(v, np.ndarray) and v.dtype.kind in "SO":
            v = [x.decode() if isinstance(x, bytes) else x for x in v.tolist()]
        elif isinstance(v, np.generic):
            v = v.item()
        out[k] = v
    return out
