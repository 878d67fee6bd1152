"""The ``timestep`` and ``units`` a LAMMPS / LIGGGHTS log or input script near a dump states
(:func:`script_settings`), for a dump that records no time and states no units.

Part of the dump reader, :mod:`flowpost.io.readers.lammps`.
"""

from __future__ import annotations

import pathlib

__all__ = ["script_settings"]

def _script_files(folder: pathlib.Path) -> list[pathlib.Path]:
    return [folder / "log.lammps", folder / "log.liggghts",
            *sorted(folder.glob("in.*")), *sorted(folder.glob("*.in"))]


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _read_script(path: pathlib.Path) -> dict:
    """The ``timestep`` and ``units`` one log or input script states (see :func:`script_settings`);
    ``{}`` when it states no timestep."""
    steps, units, unresolved, variables = [], set(), [], {}
    pending = None          # a ``timestep ${v}`` line, waiting for the log's echo of it
    with open(path, errors="replace") as fh:
        for line in fh:
            words = line.split("#", 1)[0].split()
            if not words:
                continue
            if pending is not None:
                if words[0] == "timestep" and len(words) >= 2 and _is_number(words[1]):
                    steps.append(float(words[1]))        # the echo, variables substituted
                    pending = None
                    continue
                unresolved.append(pending)
                pending = None
            if words[0] == "timestep" and len(words) >= 2:
                if _is_number(words[1]):
                    steps.append(float(words[1]))
                else:
                    pending = words[1]
            elif words[0] == "units" and len(words) >= 2 and not words[1].startswith("$"):
                units.add(words[1])
            elif words[0] == "variable" and len(words) >= 4 and words[2] in ("equal", "index",
                                                                             "string"):
                variables.setdefault(words[1], []).append(words[3:])
    if pending is not None:
        unresolved.append(pending)
    unclear = False
    for text in unresolved:
        # an input script's ``timestep ${dt}`` (or ``$d``) with ``variable dt equal 1e-5``
        # defined once, as one number
        name = text[2:-1] if text.startswith("${") and text.endswith("}") else (
            text[1:] if len(text) == 2 and text.startswith("$") else None)
        values = variables.get(name, [])
        if len(values) == 1 and len(values[0]) == 1 and _is_number(values[0][0]):
            steps.append(float(values[0][0]))
        else:
            unclear = True
    if not steps and not unclear:
        return {}
    distinct = set(steps)
    return {"file": path, "timestep": distinct.pop() if len(distinct) == 1 and not unclear
            else None, "units": units.pop() if len(units) == 1 else None}


def script_settings(dump_path) -> dict:
    """``timestep`` and ``units`` stated by a LAMMPS/LIGGGHTS log or input script near a dump.

    Looks, in this order, at ``log.lammps``, ``log.liggghts``, ``in.*`` and ``*.in`` in the dump's
    folder, then in the folder above it (LIGGGHTS writes its dumps in ``post/`` below the folder
    of its log and input script), and returns the settings of the first file that states a
    timestep (and its units, if stated): ``{"file": Path, "name": str, "timestep": float | None,
    "units": str | None}`` (``name`` is the file's name, ``../log.liggghts`` for the folder
    above), or ``{}``.

    A log echoes each input line, and after a line with a variable the line as substituted:
    ``timestep ${dt}`` followed by ``timestep 1e-06`` states 1e-06. A variable defined once as a
    number (``variable dt equal 1e-6``) is substituted too. A file that sets two different
    timesteps, or one through a variable it does not resolve, gives no timestep: which one
    applies to the dump cannot be told.

    Examples
    --------
    >>> import tempfile
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> (folder / "post").mkdir()
    >>> _ = (folder / "log.liggghts").write_text("variable dt equal 1e-6\\ntimestep ${dt}\\n"
    ...                                          "timestep 1e-06\\nrun 1000\\n")
    >>> s = script_settings(folder / "post" / "dump1000.liggghts")
    >>> s["timestep"], s["name"]
    (1e-06, '../log.liggghts')
    """
    folder = pathlib.Path(dump_path).parent
    above = folder.resolve().parent
    places = [(folder, "")] + ([(above, "../")] if above != folder.resolve() else [])
    for place, prefix in places:
        for candidate in _script_files(place):
            if not candidate.is_file() or candidate.stat().st_size > 50_000_000:
                continue
            settings = _read_script(candidate)
            if settings:
                settings["name"] = prefix + candidate.name
                return settings
    return {}
