"""Which files make a series: the formats flowpost reads as series, a file's format by content,
the frame number in a file's name, and what a user gives (one file, a list of files, a folder or
a glob pattern) turned into the files of one series (:func:`resolve_series`).

Walls are left out (:meth:`Source.role`), a folder of several series is refused unless exactly
one of them holds particles, and what was picked and left out is said (``series_note``). The run
of the files is :class:`flowpost.io.readers.series.SeriesRun`.

The formats' sources are the LAMMPS/LIGGGHTS dump reader
(:data:`flowpost.io.readers.lammps.SOURCE`) and those of the modules named in
:data:`SOURCE_MODULES`, each exposing ``SOURCE``, loaded when first needed.
"""

from __future__ import annotations

import glob
import importlib
import os
import pathlib
import re
from typing import NamedTuple

from flowpost.io.hdf5 import read_superblock
from flowpost.io.readers.lammps import SOURCE as LAMMPS_SOURCE
from flowpost.io.readers.source import Source
from flowpost.io.schema import RunFileError

__all__ = ["SOURCE_MODULES", "SeriesInput", "available_sources", "file_number", "input_anchor",
           "natural_key", "resolve_series", "series_pattern", "source_labels", "source_of"]

#: the modules of :mod:`flowpost.io.readers` whose ``SOURCE`` reads a format of particle tables
SOURCE_MODULES = ("vtk", "mercurydpm", "chrono", "rockable")

_GLOB = re.compile(r"[*?[]")
_NUMBER = re.compile(r"\d+")


def available_sources() -> list[Source]:
    """The sources of every format flowpost reads as a series, the LAMMPS/LIGGGHTS dump first;
    the modules of :data:`SOURCE_MODULES` that are not there are skipped."""
    out = [LAMMPS_SOURCE]
    for name in SOURCE_MODULES:
        module_name = f"{__package__}.{name}"
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name == module_name:
                continue
            raise
        out.append(module.SOURCE)
    return out


def source_labels(sources) -> str:
    return ", ".join(s.label or s.name for s in sources)


def source_of(path, sources=None) -> Source | None:
    """The source whose format ``path`` is in, by content (``None``: none of them)."""
    path = pathlib.Path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError as exc:
        raise RunFileError(path, "", f"cannot be read ({exc.strerror or exc})") from None
    for source in (available_sources() if sources is None else sources):
        if source.sniff(path, head):
            return source
    return None


def _number_part(name: str) -> str:
    """The part of a file name that may carry its frame number: the name without a suffix made
    of letters (``.vtu``, ``.h5``), but with a numeric one (``dump.1000``)."""
    stem, dot, suffix = name.rpartition(".")
    return stem if dot and stem and re.search(r"[A-Za-z]", suffix) else name


def file_number(name: str) -> int | None:
    """The frame number in a file name: its last number (``None``: it has none).

    Examples
    --------
    >>> file_number("dump200000.liggghts"), file_number("sim_spheres.40.vtu"), file_number("x.h5")
    (200000, 40, None)
    """
    found = _NUMBER.findall(_number_part(name))
    return int(found[-1]) if found else None


def series_pattern(name: str) -> str:
    """The series a file name belongs to: the name with its frame number replaced by ``*``.

    Examples
    --------
    >>> series_pattern("dump1000.liggghts"), series_pattern("chuteWall_12.vtu")
    ('dump*.liggghts', 'chuteWall_*.vtu')
    """
    part = _number_part(name)
    found = list(_NUMBER.finditer(part))
    if not found:
        return name
    m = found[-1]
    return name[:m.start()] + "*" + name[m.end():]


def natural_key(path: pathlib.Path):
    """Sort key of file names with their numbers compared as numbers (4000 before 200000)."""
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", pathlib.Path(path).name)]


def _side_file(path: pathlib.Path) -> bool:
    """Files flowpost writes beside a dump (its index cache), and hidden files."""
    return path.name.startswith(".") or ".fpindex.npz" in path.name


def input_anchor(path_or_paths) -> pathlib.Path:
    """The path that names a run given as ``path_or_paths``: the file or folder itself, the
    folder of a glob pattern, the common folder of several files; a folder without a name of its
    own (``.``) as an absolute path, so that outputs named after it (``<name>_analysis.nc``) have
    a name.

    Examples
    --------
    >>> str(input_anchor("post/dump*.liggghts")), str(input_anchor(["a/d1.dump", "a/d2.dump"]))
    ('post', 'a')
    """
    items = _as_list(path_or_paths)
    if len(items) == 1:
        text = os.fspath(items[0])
        if not os.path.exists(text) and _GLOB.search(text):
            parts = pathlib.Path(text).parts
            fixed = [p for p in parts[:next(k for k, p in enumerate(parts) if _GLOB.search(p))]]
            anchor = pathlib.Path(*fixed) if fixed else pathlib.Path(".")
        else:
            anchor = pathlib.Path(text)
    else:
        parents = [os.fspath(pathlib.Path(p).parent) for p in items]
        try:
            anchor = pathlib.Path(os.path.commonpath(parents))
        except ValueError:            # absolute and relative paths mixed
            anchor = pathlib.Path(os.path.commonpath([os.path.abspath(p) for p in parents]))
    if anchor.name in ("", ".", ".."):
        anchor = pathlib.Path(os.path.abspath(anchor))
    return anchor


def _as_list(path_or_paths) -> list:
    if isinstance(path_or_paths, str | bytes | os.PathLike):
        return [os.fsdecode(path_or_paths) if isinstance(path_or_paths, bytes) else path_or_paths]
    items = list(path_or_paths)
    if not items:
        raise ValueError("the run is an empty list of files; expected a file, a folder, a glob "
                         "pattern or a list of files")
    return items


class SeriesInput(NamedTuple):
    """What :func:`resolve_series` found.

    Attributes
    ----------
    path : pathlib.Path
        What names the run: the folder (or :func:`input_anchor`), or the file when there is one.
    files : tuple of pathlib.Path
        The particle files, in name order (numbers compared as numbers); one file may be a run
        file of another kind (flowpost, H5MD, one dump) for :func:`flowpost.io.open_run`.
    note : str
        Which series was picked and what was left out (walls, other files); ``""`` when nothing
        was.
    """

    path: pathlib.Path
    files: tuple
    note: str


def _kind(path: pathlib.Path, sources):
    """``"hdf5"``, the file's source, or ``None`` (no known format)."""
    try:
        if read_superblock(path) is not None:
            return "hdf5"
    except OSError as exc:
        raise RunFileError(path, "", f"cannot be read ({exc.strerror or exc})") from None
    return source_of(path, sources)


def _few(paths, k: int = 3) -> str:
    names = [p.name for p in paths]
    return ", ".join(names[:k]) + (f" and {len(names) - k} more" if len(names) > k else "")


def _left_out(by_role: dict) -> list[str]:
    """``["6 wall files (a_*.vtu, b_*.vtp)", ...]`` from ``{role: [(pattern, files), ...]}``:
    the files of other roles than particles (walls, and whatever a source calls the rest)."""
    out = []
    for role, groups in by_role.items():
        n = sum(len(files) for _, files in groups)
        word = {"walls": "wall", "members": "piece or data-set"}.get(
            role, role[:-1] if role.endswith("s") else role)
        patterns = ", ".join(dict.fromkeys(pattern for pattern, _ in groups))
        out.append(f"{n} {word} file{'s' * (n > 1)} ({patterns})")
    return out


def _groups_text(groups) -> str:
    return ", ".join(f"{pattern} ({len(files)} file{'s' * (len(files) > 1)})"
                     for pattern, files in groups)


def resolve_series(path_or_paths, sources=None) -> SeriesInput:
    """The files of the one series that ``path_or_paths`` names.

    Parameters
    ----------
    path_or_paths : path-like, str or sequence of path-like
        One file; a list of files (the shell's expansion of a pattern); a folder; or a glob
        pattern (``"post/dump*.liggghts"``, quoted so that the shell leaves it alone).
    sources : sequence of Source, optional
        The formats to recognise (default :func:`available_sources`).

    Returns
    -------
    SeriesInput

    Raises
    ------
    RunFileError
        Nothing matches; a file is missing, of no known format, of another format than the
        others, or a wall file alone; a folder is empty or holds several particle series.
    """
    pool = list(available_sources() if sources is None else sources)
    items = _as_list(path_or_paths)
    if len(items) == 1:
        text = os.fspath(items[0])
        p = pathlib.Path(text)
        if p.is_dir():
            found = _folder(p, pool)
            return found._replace(path=input_anchor(found.path))
        if p.is_file():
            return SeriesInput(p, (p,), "")
        if _GLOB.search(text):
            matches = [pathlib.Path(m) for m in glob.glob(text)]
            matches = [m for m in matches if m.is_file() and not _side_file(m)]
            if not matches:
                raise RunFileError(text, "", "matches no file; expected a pattern of the "
                                             "series' files, e.g. 'post/dump*.liggghts'")
            return _listed(matches, pool, input_anchor(text))
        raise RunFileError(text, "", "no such file or folder; expected a run file, the files "
                                     "or the folder of a series, or a glob pattern of its files")
    paths = [pathlib.Path(os.fspath(x)) for x in items]
    for p in paths:
        if p.is_dir():
            raise RunFileError(p, "", "is a folder in a list of files; expected the files of "
                                      "one series (or the folder alone)")
        if not p.is_file():
            raise RunFileError(p, "", "no such file; expected every file of the series")
    return _listed([p for p in paths if not _side_file(p)], pool, input_anchor(items))


def _listed(paths, pool, anchor) -> SeriesInput:
    """A series given file by file (a list or a glob): every file must be of one format."""
    paths = sorted(dict.fromkeys(paths), key=natural_key)
    first = None
    particles, others = [], {}
    for p in paths:
        kind = _kind(p, pool)
        if kind is None:
            raise RunFileError(p, "", f"is not a particle file of a known format; expected one "
                                      f"of: {source_labels(pool)}")
        if kind == "hdf5":
            if len(paths) > 1:
                raise RunFileError(p, "", "is an HDF5 run file; a series is made of particle "
                                          "tables (dumps, VTK, CSV, ...): open the run file alone")
            return SeriesInput(p, (p,), "")
        if first is None:
            first = (p, kind)
        elif kind is not first[1]:
            raise RunFileError(p, "", f"is a {kind.label or kind.name} file; {first[0].name} is a "
                                      f"{first[1].label or first[1].name} file: expected the "
                                      "files of one series, in one format")
        role = kind.role(p)
        if role == "particles":
            particles.append(p)
        else:
            others.setdefault(role, {}).setdefault(series_pattern(p.name), []).append(p)
    by_role = {role: list(groups.items()) for role, groups in others.items()}
    note = "left out " + ", ".join(_left_out(by_role)) if others else ""
    if not particles:
        raise RunFileError(anchor, "", f"names no particle file, only {', '.join(_left_out(by_role))}"
                                       "; expected the particle files of a series")
    if len(particles) == 1:
        return SeriesInput(particles[0], (particles[0],), note)
    return SeriesInput(anchor, tuple(particles), note)


def _folder(folder: pathlib.Path, pool) -> SeriesInput:
    """The one particle series of a folder (or of its ``post/``, LIGGGHTS' layout)."""
    entries = sorted((e for e in folder.iterdir() if e.is_file() and not _side_file(e)),
                     key=natural_key)
    groups: dict = {}           # (kind, role, pattern) -> files
    unknown = []
    kinds = {e: _kind(e, pool) for e in entries}
    # files that another file reads through (a .pvd's data sets, a .pvtu's pieces): that file
    # stands for them
    through = {m.resolve() for e, k in kinds.items() if k not in (None, "hdf5")
               for m in k.members(e)}
    if through:
        members = [e for e in entries if e.resolve() in through]
        by_role_members = [("read through another file", members)]
        entries = [e for e in entries if e.resolve() not in through]
    else:
        by_role_members = []
    for e in entries:
        kind = kinds[e]
        if kind is None:
            unknown.append(e)
        elif kind == "hdf5":
            groups.setdefault(("hdf5", "run", e.name), []).append(e)
        else:
            groups.setdefault((kind, kind.role(e), series_pattern(e.name)), []).append(e)
    particle = [(k, v) for k, v in groups.items() if k[1] == "particles"]
    runs = [(k, v) for k, v in groups.items() if k[1] == "run"]
    by_role: dict = {}
    for (_, role, pattern), files in groups.items():
        if role not in ("particles", "run"):
            by_role.setdefault(role, []).append((pattern, files))
    for _, members in by_role_members:
        pieces = {}
        for m in members:
            pieces.setdefault(series_pattern(m.name), []).append(m)
        by_role.setdefault("members", []).extend(pieces.items())
    candidates = particle or runs
    if not candidates:
        post = folder / "post"
        if post.is_dir():
            found = _folder(post, pool)
            note = f"read {post}/ (LIGGGHTS' layout: {folder}/ holds no particle file)"
            return found._replace(note="; ".join(t for t in (note, found.note) if t))
        if by_role:
            raise RunFileError(folder, "", f"holds no particle file, only "
                                           f"{', '.join(_left_out(by_role))}; expected the "
                                           "particle files of a series")
        if not entries:
            raise RunFileError(folder, "", "is an empty folder; expected the particle files of "
                                           "a series (e.g. dump*.liggghts) or a run file")
        raise RunFileError(folder, "", f"holds no particle file of a known format ({_few(entries)}"
                                       f"); expected files of one of: {source_labels(pool)}")
    if len(candidates) > 1:
        patterns = [k[2] for k, _ in candidates]
        same = [k for k, _ in candidates if patterns.count(k[2]) > 1]
        if same:
            # one name pattern, two formats: a file that does not belong
            odd = min((v for k, v in candidates if k in same), key=len)[0]
            kinds = {k[0] for k in same}
            labels = " and ".join(sorted(k.label or k.name for k in kinds if k != "hdf5"))
            raise RunFileError(odd, "", f"is not in the format of the other {same[0][2]} files "
                                        f"of {folder} ({labels} among them); expected the files "
                                        "of one series, in one format")
        raise RunFileError(folder, "", f"holds {len(candidates)} series: "
                                       f"{_groups_text([(k[2], v) for k, v in candidates])}; "
                                       "expected one: give its files, e.g. "
                                       f"'{folder / patterns[0]}'")
    (kind, _, pattern), files = candidates[0]
    for u in unknown:
        if series_pattern(u.name) == pattern:
            raise RunFileError(u, "", f"is not a {kind.label or kind.name} file like the other "
                                      f"{pattern} files of {folder}; expected every file of the "
                                      "series in its format (a damaged or truncated file?)")
    left = _left_out(by_role)
    left += [f"{len(v)} other run file ({k[2]})" for k, v in runs if candidates[0][0][1] != "run"]
    if unknown:
        left.append(f"{len(unknown)} file{'s' * (len(unknown) > 1)} of no known format "
                    f"({_few(unknown)})")
    note = ""
    if left:
        what = ("run file" if kind == "hdf5" else
                f"{len(files)} particle file{'s' * (len(files) > 1)}")
        note = f"picked the {what} {pattern}; left out " + ", ".join(left)
    if len(files) == 1:
        return SeriesInput(files[0], (files[0],), note)
    return SeriesInput(folder, tuple(files), note)
