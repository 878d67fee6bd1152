"""How the library's messages name the parameters of the readers (``dt``, ``radius``, ...).

The readers are called from Python (``open_run(path, dt=1e-5)``) and from the command line
(``flowpost info PATH --dt 1e-5``); a message that tells a user which parameter to fix names it as
Python spells it, and carries the names as data, so that the command line can name its flags
instead (:mod:`flowpost.commands._flags`) without guessing which words of the text are names.

Such a message is written once, as a template in which each mention of a parameter is marked
between backticks:

- `` `dt` ``: the parameter itself, ``dt`` (``--dt`` on the command line);
- `` `dt=` ``: how to pass it, ``dt (s)`` (``--dt S``; :data:`PASS_AS`);
- `` `axes=x,z,-y` ``: passing that value, ``axes='x,z,-y'`` (``--axes x,z,-y``); a number is
  passed as it is: `` `workers=2` ``, ``workers=2`` (``--workers 2``).

Only the names listed in a message's ``params`` are replaced; any other text, backticks included,
is left as it is. A message is a :class:`ParameterError` (a ``ValueError``), a
:class:`flowpost.io.RunFileError` given ``params``, or a :class:`Worded` text (a ``str``: a note of
a run, such as its summary's hint of what to pass).

This module imports nothing of flowpost, so that every layer of :mod:`flowpost.io` can use it.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable

__all__ = ["PASS_AS", "ParameterError", "Spelling", "Worded", "spell", "worded"]

#: How to pass each parameter, in Python: the words of a `` `name=` `` mention.
PASS_AS = {
    "dt": "dt (s)",
    "frame_interval": "frame_interval (s)",
    "radius": "radius (m)",
    "density": "density (kg/m^3)",
    "shape": "shape (e.g. box_shape(L, H, W))",
    "axes": "axes (e.g. 'x,z,y')",
    "frames": "frames (e.g. '0:100:5')",
    "workers": "workers (a number of processes)",
    "force": "force=True",
    "allow_missing": "allow_missing=True",
}

#: ``spelling(name, value)``: the words for a mention of parameter ``name``: ``value`` is ``None``
#: for the parameter itself, ``""`` for how to pass it, else the value to pass; ``None`` returned
#: keeps the library's words (a parameter the caller has no other name for).
Spelling = Callable[[str, str | None], str | None]

_MENTION = re.compile(r"`([a-z_]+)(?:=([^`]*))?`")
_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def _python(name: str, value: str | None) -> str:
    if value is None:
        return name
    if value == "":
        return PASS_AS.get(name, name)
    return f"{name}={value if _NUMBER.fullmatch(value) else repr(value)}"


def spell(template: str, params: Iterable[str], spelling: Spelling | None = None) -> str:
    """``template`` with its mentions of ``params`` in words: ``spelling``'s, else Python's.

    Examples
    --------
    >>> spell("`dt` is -1; pass the time step: `dt=`", ["dt"])
    'dt is -1; pass the time step: dt (s)'
    >>> spell("`dt` is -1", ["dt"], lambda name, value: "--" + name)
    '--dt is -1'
    >>> spell("`radius` alone", [])      # a name not in params stays as written
    '`radius` alone'
    >>> spell("`workers=2` fits", ["workers"])
    'workers=2 fits'
    """
    names = frozenset(params)

    def one(m: re.Match) -> str:
        name, value = m[1], m[2]
        if name not in names:
            return m[0]
        text = spelling(name, value) if spelling is not None else None
        return text if text is not None else _python(name, value)

    return _MENTION.sub(one, template)


class Worded(str):
    """A text that names parameters: the ``str`` is its Python wording (see the module).

    Parameters
    ----------
    template : str
        The text with its mentions of ``params`` marked (module docstring).
    params : iterable of str
        The parameters it names.

    Examples
    --------
    >>> hint = Worded("the time step, `dt=`", ["dt"])
    >>> hint, hint.worded(lambda name, value: "--dt S")
    ('the time step, dt (s)', 'the time step, --dt S')
    """

    template: str
    params: tuple[str, ...]

    def __new__(cls, template: str, params: Iterable[str] = ()):
        params = tuple(params)
        text = super().__new__(cls, spell(template, params))
        text.template, text.params = template, params
        return text

    def __getnewargs__(self):
        return self.template, self.params

    def worded(self, spelling: Spelling | None = None) -> str:
        """The text with ``spelling``'s words for its parameters (Python's by default)."""
        return spell(self.template, self.params, spelling)


class ParameterError(ValueError):
    """A value given to a reader that is wrong, or missing, or not for this input; the message
    names the parameters (``params``) as Python spells them (see the module).

    Parameters
    ----------
    template : str
        The message with its mentions of ``params`` marked.
    params : iterable of str
        The parameters it names.

    Examples
    --------
    >>> e = ParameterError("`dt` is -1; expected a time step > 0 in s", ["dt"])
    >>> str(e), e.params
    ('dt is -1; expected a time step > 0 in s', ('dt',))
    """

    def __init__(self, template: str, params: Iterable[str] = ()) -> None:
        self.template = template
        self.params = tuple(params)
        super().__init__(spell(template, self.params))

    def __reduce__(self):
        # one process's error reaches another (a worker's) with its parameters
        return type(self), (self.template, self.params)

    def worded(self, spelling: Spelling | None = None) -> str:
        """The message with ``spelling``'s words for its parameters (Python's by default)."""
        return spell(self.template, self.params, spelling)


def worded(value, spelling: Spelling | None = None) -> str:
    """``value`` (a :class:`Worded` text, a :class:`ParameterError`, a
    :class:`flowpost.io.RunFileError`, or anything else) as text, its parameters in
    ``spelling``'s words where it names any; anything else as ``str(value)``."""
    render = getattr(value, "worded", None)
    if callable(render) and getattr(value, "params", ()):
        return render(spelling)
    return str(value)
