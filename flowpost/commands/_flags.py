"""The command line's flags for the library's parameters: the one table that maps them.

The readers name their parameters as Python spells them (``dt is -1; ...``, ``pass the time step:
dt (s)``) and list them in the message (``params``, :mod:`flowpost.io.wording`); a command
line user reads the flags instead (``--dt is -1; ...``, ``pass the time step: --dt S``).
:data:`FLAGS` is that mapping. :func:`flowpost.commands._input.add_input_options` defines the
options from it and gives its command :func:`in_flags`, which :func:`flowpost.cli.main` applies
where it turns an error into its one line (``args.word_error``); the runs that
:func:`~flowpost.commands._input.open_input` opens word their summary with
:func:`flag_spelling`. A command without these options keeps the library's words (its own
``--dt``, if any, is another parameter), or names those of its flags that the library's
parameters it passes share (``demo``'s ``--workers``: :func:`in_flags_of`).

Beyond the readers', :data:`FLAGS` has the parameters of the analysis, the report and the export
that those commands pass (``force``, ``workers``, ``frames``, ``allow_missing``); each is named
only by the library functions that a command having its flag calls (``info`` runs no analysis,
so names no ``workers``).

Only the parameters a message lists are reworded, and only where the message marks them; any
other word is left as the library wrote it. This module imports nothing, so that the parser
stays cheap to build.
"""

from __future__ import annotations

import shlex

__all__ = ["FLAGS", "READER_PARAMETERS", "flag_spelling", "in_flags", "in_flags_of"]

#: The library's parameter -> the option that gives it on the command line, and its metavar
#: (``None``: a switch, which takes no value).
FLAGS = {
    "dt": ("--dt", "S"),
    "frame_interval": ("--frame-interval", "S"),
    "axes": ("--axes", "FLOW,UP,LATERAL"),
    "radius": ("--radius", "M"),
    "shape": ("--box", "L,H,W"),
    "density": ("--density", "KG/M3"),
    "frames": ("--frames", "START:STOP:STEP"),
    "workers": ("--workers", "N"),
    "force": ("--force", None),
    "allow_missing": ("--allow-missing", None),
}

#: The readers' parameters: the options of :func:`flowpost.commands._input.add_input_options`.
READER_PARAMETERS = ("dt", "frame_interval", "axes", "radius", "shape", "density")


def flag_spelling(name: str, value: str | None) -> str | None:
    """A mention of parameter ``name`` in the command line's words: its flag (``value`` None),
    how to give it (``""``: flag and metavar), or the flag giving ``value``; ``None`` for a
    parameter the command line has no flag for (the library's words stay).

    Examples
    --------
    >>> flag_spelling("frame_interval", None), flag_spelling("dt", ""), flag_spelling("axes", "x,z,-y")
    ('--frame-interval', '--dt S', '--axes x,z,-y')
    >>> flag_spelling("force", ""), flag_spelling("workers", "2")      # a switch is its flag
    ('--force', '--workers 2')
    """
    if name not in FLAGS:
        return None
    flag, metavar = FLAGS[name]
    if value is None or metavar is None:
        return flag
    return f"{flag} {metavar if value == '' else shlex.quote(value)}"


def _reworded(value, spelling) -> str:
    # an OSError (FileExistsError: pass force) is raised with its words as its one argument, a
    # flowpost.io.wording.Worded text, which lists the parameters
    if not hasattr(value, "worded") and isinstance(value, BaseException) and len(value.args) == 1:
        if hasattr(value.args[0], "worded"):
            value = value.args[0]
    render = getattr(value, "worded", None)
    if callable(render) and getattr(value, "params", ()):
        return render(spelling)
    return str(value)


def in_flags(value) -> str:
    """``value`` (an error, or a text of the library) as text, the parameters it lists named by
    their flags; anything that lists none as ``str(value)``.

    Examples
    --------
    >>> from flowpost.io.wording import ParameterError, Worded
    >>> in_flags(ParameterError("`dt` is -1; expected a time step > 0 in s", ["dt"]))
    '--dt is -1; expected a time step > 0 in s'
    >>> in_flags(FileExistsError(Worded("a.nc exists; pass `force=` to overwrite it", ["force"])))
    'a.nc exists; pass --force to overwrite it'
    >>> in_flags(ValueError("dt is -1"))          # no parameters listed: not reworded
    'dt is -1'
    """
    return _reworded(value, flag_spelling)


def in_flags_of(*names: str):
    """The ``word_error`` of a command that has the flags of ``names`` only (of :data:`FLAGS`):
    :func:`in_flags` for those parameters; the library's words for any other.

    Examples
    --------
    >>> from flowpost.io.wording import ParameterError
    >>> e = ParameterError("`workers=2` fits; or pass `allow_missing=`", ["workers", "allow_missing"])
    >>> in_flags_of("workers")(e)
    '--workers 2 fits; or pass allow_missing=True'
    """
    unknown = set(names) - set(FLAGS)
    if unknown:
        raise ValueError(f"names has {sorted(unknown)}; expected parameters of FLAGS")
    mine = frozenset(names)

    def spelling(name: str, value: str | None) -> str | None:
        return flag_spelling(name, value) if name in mine else None

    def word_error(value) -> str:
        return _reworded(value, spelling)

    return word_error
