"""Numba's on-disk cache, kept in step with the kernels' sources.

Every kernel is compiled with ``cache=True``: its machine code is stored beside the source (or
under ``NUMBA_CACHE_DIR``) and loaded by later processes. Numba checks a cached entry against
its own function's source file only. A kernel that calls a kernel of another module carries the
callee's compiled code inside its own entry, so after an edit of the callee's module alone (a
``git pull`` into an editable install, a local change) the caller's entry is still loaded and
runs the old callee, silently (Numba's documentation, "Cache invalidation"; numba issue 1833).
A module-level constant imported from another file is frozen into the entry the same way.

:func:`guard_package` closes that gap for a package of kernels: it hashes the files its kernels
depend on (:func:`kernel_sources`) and keeps the hash in a stamp file in the package's cache
folder. When the hash changes, it deletes the package's cached entries, so the next call
compiles them all from today's sources. It runs once per process and package, at the import of
the package's ``_config`` (which every kernel module imports first); it costs a millisecond.

Whatever goes wrong here (Numba's cache locator changed, a read-only folder) is logged and
leaves the cache as it is: this module can only make a process compile more, never load less
fresh code than Numba alone would.
"""

from __future__ import annotations

import hashlib
import logging
import os
import pathlib
import tempfile

__all__ = ["kernel_sources", "sources_hash", "cache_folder", "guard_package", "guard_kernels",
           "STAMP", "KERNEL_PACKAGES", "SHARED_SOURCES", "ROOT"]

logger = logging.getLogger(__name__)

#: the stamp file, in the package's cache folder: the hash of the sources its entries came from
STAMP = "kernel-sources.sha256"

#: the distribution's root folder (the one above ``flowpost/``): where the paths below start
ROOT = pathlib.Path(__file__).resolve().parents[2]

#: files outside the kernel modules that the kernels' compiled code depends on, relative to
#: :data:`ROOT`: the two packages' jit options, and the schema whose gravity the engine's
#: kernels freeze (constants they import)
SHARED_SOURCES = ("flowpost/_config.py", "flowpost/engine/dem/_config.py", "flowpost/io/schema.py")

_guarded: set[pathlib.Path] = set()


#: the folders of the distribution's kernel modules (``*_kernels.py``), relative to :data:`ROOT`
KERNEL_PACKAGES = ("flowpost/geometry", "flowpost/fronts", "flowpost/engine/dem")


def kernel_sources() -> list[pathlib.Path]:
    """The files the distribution's kernels are compiled from: the ``*_kernels.py`` of every
    folder of :data:`KERNEL_PACKAGES` (one hash for all, since a kernel may call one of another
    folder) and :data:`SHARED_SOURCES`; sorted, existing files only."""
    files = set(ROOT / s for s in SHARED_SOURCES)
    for name in KERNEL_PACKAGES:
        files.update((ROOT / name).glob("*_kernels.py"))
    return sorted(f for f in files if f.is_file())


def sources_hash(files) -> str:
    """SHA-256 over each file's name (relative to its grandparent folder) and bytes."""
    h = hashlib.sha256()
    for f in files:
        f = pathlib.Path(f)
        h.update(f"{f.parent.name}/{f.name}\0".encode())
        h.update(f.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def _probe():  # a function for Numba's locator to place (only its code's first line is read)
    pass


def cache_folder(py_file) -> pathlib.Path | None:
    """Where Numba caches the kernels of ``py_file``: the first of Numba's own cache locators
    that accepts the file (``NUMBA_CACHE_DIR``, the ``__pycache__`` beside it if writable, the
    user's cache folder), as ``Dispatcher`` picks it. None if none does."""
    from numba.core.caching import CacheImpl

    for cls in CacheImpl._locator_classes:
        locator = cls.from_function(_probe, str(py_file))
        if locator is not None:
            return pathlib.Path(locator.get_cache_path())
    return None


def _entries(folder: pathlib.Path, modules) -> list[pathlib.Path]:
    """The cache files (index ``.nbi``, data ``.nbc``) of the kernels of ``modules``."""
    found = []
    for m in modules:
        found += folder.glob(f"{m}.*.nbi")
        found += folder.glob(f"{m}.*.nbc")
    return found


def guard_package(package_dir, sources=None, digest=None) -> bool:
    """Delete the cached kernels (``*_kernels.py``) of the package in ``package_dir`` if their
    sources (``sources``, default :func:`kernel_sources`; or their hash, ``digest``) changed
    since they were cached (see the module docstring); returns whether it deleted anything.
    Once per process and package; never raises."""
    package_dir = pathlib.Path(package_dir).resolve()
    if package_dir in _guarded or os.environ.get("NUMBA_DISABLE_JIT") == "1":
        return False
    _guarded.add(package_dir)
    try:
        modules = sorted(f.stem for f in package_dir.glob("*_kernels.py"))
        if not modules:
            return False
        folder = cache_folder(package_dir / f"{modules[0]}.py")
        if folder is None:
            return False
        if digest is None:
            digest = sources_hash(kernel_sources() if sources is None else sources)
        stamp = folder / STAMP
        if stamp.is_file() and stamp.read_text().strip() == digest:
            return False
        stale = _entries(folder, modules) if folder.is_dir() else []
        for f in stale:
            f.unlink(missing_ok=True)
        folder.mkdir(parents=True, exist_ok=True)
        # Written last and atomically: a process killed before this line leaves the old stamp,
        # and the next one deletes again (what is left of the entries, and any new ones).
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".stamp-")
        with os.fdopen(fd, "w") as out:
            out.write(digest + "\n")
        os.replace(tmp, stamp)
        if stale:
            logger.info("kernel sources of %s changed: %d cached entries in %s deleted",
                        package_dir.name, len(stale), folder)
        return bool(stale)
    except Exception as exc:  # the cache is an optimisation; Numba's own checks still hold
        logger.warning("could not check the kernel cache of %s: %s", package_dir, exc)
        return False


def guard_kernels() -> bool:
    """:func:`guard_package` for every folder of :data:`KERNEL_PACKAGES`; what each package's
    ``_config`` calls at its import. Returns whether it deleted anything."""
    folders = [ROOT / name for name in KERNEL_PACKAGES]
    if all(f.resolve() in _guarded for f in folders):
        return False
    try:                    # one hash for all the folders (they share it), read once
        digest = sources_hash(kernel_sources())
    except OSError as exc:
        logger.warning("could not hash the kernel sources: %s", exc)
        return False
    deleted = False
    for folder in folders:
        deleted |= guard_package(folder, digest=digest)
    return deleted
