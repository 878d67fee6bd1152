"""flowpost.core.kernel_cache: a cached kernel never runs the old code of a module it calls.

Numba checks a cached entry against its own function's file only; a caller's entry holds its
callee's compiled code. Each test runs real processes on a small package of two kernel modules
(``_one_kernels.f`` calls ``_two_kernels.g``), edits the callee's module alone, and reads what
the caller returns in a new process.
"""

from __future__ import annotations

import os
import pathlib
import sys
import textwrap

import pytest

from flowpost.core import kernel_cache
from tests._progress import run_watched

ROOT = pathlib.Path(__file__).resolve().parents[1]

CALLER = """\
from numba import njit

from ._two_kernels import g


@njit(cache=True)
def f():
    return g()
"""

CALLEE = """\
from numba import njit


@njit(cache=True)
def g():
    return {value}
"""

RUN = """\
import pathlib, sys
sys.path.insert(0, {tmp!r})
pkg = pathlib.Path({tmp!r}) / "pkg"
if {guard}:
    from flowpost.core.kernel_cache import guard_package
    guard_package(pkg, sources=sorted(pkg.glob("*.py")))
from pkg._one_kernels import f
print(f())
"""


def _package(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "_one_kernels.py").write_text(CALLER)
    (pkg / "_two_kernels.py").write_text(CALLEE.format(value=1))
    return pkg


def _edit_callee(pkg, value):
    f = pkg / "_two_kernels.py"
    before = f.stat().st_mtime_ns
    f.write_text(CALLEE.format(value=value))
    # Numba's own stamp of the callee's file is (mtime, size): make the edit visible to it even
    # on a coarse clock, as any real edit is.
    os.utime(f, ns=(before + 2_000_000_000, before + 2_000_000_000))


def _call(tmp_path, env, guard):
    out = run_watched([sys.executable, "-c", RUN.format(tmp=str(tmp_path), guard=guard)],
                      env=env, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    return int(out.stdout.split()[-1])


def _env(cache_dir=None):
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    return env


@pytest.mark.parametrize("where", ["beside the source", "NUMBA_CACHE_DIR"])
def test_an_edit_of_the_callee_alone_reaches_the_cached_caller(tmp_path, where):
    pkg = _package(tmp_path)
    beside = where == "beside the source"
    env = _env(None if beside else tmp_path / "cache")
    folder = pkg / "__pycache__" if beside else tmp_path / "cache"
    assert _call(tmp_path, env, guard=True) == 1
    assert sorted(folder.rglob("_one_kernels.*.nbi")), "the caller's entry was not cached"
    _edit_callee(pkg, 2)
    assert _call(tmp_path, env, guard=True) == 2
    # The entries compiled from the new sources are kept: the same text again (a new mtime),
    # and a third process loads them instead of compiling (the hash, not the clock, decides).
    entries = {p: p.stat().st_mtime_ns for p in folder.rglob("_one_kernels.*.nb*")}
    assert entries
    _edit_callee(pkg, 2)
    assert _call(tmp_path, env, guard=True) == 2
    assert {p: p.stat().st_mtime_ns for p in folder.rglob("_one_kernels.*.nb*")} == entries


def test_without_the_guard_numba_runs_the_old_callee(tmp_path):
    """Why the guard exists: the same edit, no guard, and the caller's cached entry still
    returns the old callee's value."""
    pkg = _package(tmp_path)
    env = _env(tmp_path / "cache")
    assert _call(tmp_path, env, guard=False) == 1
    _edit_callee(pkg, 2)
    got = _call(tmp_path, env, guard=False)
    if got == 2:
        pytest.skip("this Numba tracks the callees of a cached kernel: the guard is not needed")
    assert got == 1


def test_the_packages_stamp_their_cache_and_drop_entries_of_other_sources(tmp_path):
    """Importing a package's ``_config`` (what every kernel module does first) writes the
    stamp of today's sources; an entry cached under another stamp is deleted."""
    cache = tmp_path / "cache"
    env = _env(cache)
    code = textwrap.dedent("""\
        import pathlib, sys
        from flowpost.core.kernel_cache import cache_folder, STAMP
        import flowpost.engine.dem, flowpost.geometry
        for name in ("flowpost.geometry", "flowpost.engine.dem"):
            pkg = pathlib.Path(sys.modules[name].__file__).parent
            print(cache_folder(pkg / "_contact_kernels.py" if name == "flowpost.engine.dem"
                               else pkg / "_alpha_kernels.py"))
        """)
    out = run_watched([sys.executable, "-c", code], env=env, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    folders = [pathlib.Path(line) for line in out.stdout.split()]
    assert all(cache in f.parents for f in folders)
    # plant an entry under a wrong stamp in each folder, and one of a module not ours
    for f in folders:
        f.mkdir(parents=True, exist_ok=True)
        (f / kernel_cache.STAMP).write_text("0" * 64 + "\n")
    eng, fp = folders[1], folders[0]
    (eng / "_contact_kernels.all_forces-1.py311.nbi").write_bytes(b"old")
    (fp / "_alpha_kernels.boundary_faces-1.py311.nbc").write_bytes(b"old")
    (eng / "unrelated.thing-1.py311.nbi").write_bytes(b"keep")
    load = "import flowpost.engine.dem._config, flowpost._config"
    out = run_watched([sys.executable, "-c", load], env=env, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert not (eng / "_contact_kernels.all_forces-1.py311.nbi").exists()
    assert not (fp / "_alpha_kernels.boundary_faces-1.py311.nbc").exists()
    assert (eng / "unrelated.thing-1.py311.nbi").read_bytes() == b"keep"
    expected = kernel_cache.sources_hash(kernel_cache.kernel_sources())
    for f in folders:
        assert (f / kernel_cache.STAMP).read_text().strip() == expected


def test_the_hash_covers_every_kernel_module_and_the_constants_they_import():
    files = {p.relative_to(ROOT).as_posix() for p in kernel_cache.kernel_sources()}
    kernels = {p.relative_to(ROOT).as_posix() for pkg in kernel_cache.KERNEL_PACKAGES
               for p in (ROOT / pkg).glob("*_kernels.py")}
    assert kernels and kernels <= files
    # the guard deletes the entries of the kernel modules of KERNEL_PACKAGES' folders: all of them
    assert kernels == {p.relative_to(ROOT).as_posix()
                       for p in (ROOT / "flowpost").rglob("*_kernels.py")}
    assert {"flowpost/engine/dem/_config.py", "flowpost/_config.py", "flowpost/io/schema.py"} <= files
    # every module of the packages that compiles a kernel is one of the hashed files
    jitted = {p.relative_to(ROOT).as_posix() for p in (ROOT / "flowpost").rglob("*.py")
              if "@njit(" in p.read_text()}
    assert jitted <= files


def test_a_change_of_one_byte_changes_the_hash(tmp_path):
    a = tmp_path / "pkg" / "_a_kernels.py"
    a.parent.mkdir()
    a.write_text("x = 1\n")
    h1 = kernel_cache.sources_hash([a])
    a.write_text("x = 2\n")
    assert kernel_cache.sources_hash([a]) != h1
