"""Units of other codes' files, converted to SI (docs/architecture.md, "Frame of reference and
units": m, s, kg, rad).

Two sources:

- H5MD ``unit`` attributes, in the H5MD units module's grammar: unit symbols with an optional
  integer power, separated by spaces, optionally led by a number (``"nm"``, ``"nm ps-1"``,
  ``"1e-9 m"``, ``"kg m2 s-2"``). Common spellings from other writers are accepted too: ``"nm/ps"``,
  ``"Å"``, ``"A"``/``"angstrom"`` (ångström), ``"amu"``/``"u"``/``"Da"``, ``"g/mol"``.
- LAMMPS/LIGGGHTS unit styles (``units real`` in the input script, ``ITEM: UNITS`` in a dump):
  ``si``, ``cgs``, ``real``, ``metal``, ``micro``, ``nano``, ``electron``. ``lj`` is refused: its
  quantities have no dimension, and flowpost's analyses need metres and seconds.
"""

from __future__ import annotations

import re
from typing import NamedTuple

__all__ = ["LAMMPS_UNITS", "LammpsUnits", "lammps_units", "parse_unit", "si_factor"]

_AVOGADRO = 6.02214076e23
_AMU = 1e-3 / _AVOGADRO          # kg: one gram per mole, per particle

# symbol -> (SI factor, dimension (length, time, mass))
_BASE = {
    "m": (1.0, (1, 0, 0)),
    "s": (1.0, (0, 1, 0)),
    "g": (1e-3, (0, 0, 1)),
    "rad": (1.0, (0, 0, 0)),
    "1": (1.0, (0, 0, 0)),
    "A": (1e-10, (1, 0, 0)),
    "\u00c5": (1e-10, (1, 0, 0)),    # Å, the letter
    "\u212b": (1e-10, (1, 0, 0)),    # Å, the ångström sign
    "angstrom": (1e-10, (1, 0, 0)),
    "Angstrom": (1e-10, (1, 0, 0)),
    "u": (_AMU, (0, 0, 1)),
    "amu": (_AMU, (0, 0, 1)),
    "Da": (_AMU, (0, 0, 1)),
    "mol": (_AVOGADRO, (0, 0, 0)),   # particles per mole, so "g/mol" is one particle's mass
    "min": (60.0, (0, 1, 0)),
    "h": (3600.0, (0, 1, 0)),
}
_PREFIX = {"f": 1e-15, "p": 1e-12, "n": 1e-9, "u": 1e-6, "µ": 1e-6, "μ": 1e-6, "m": 1e-3,
           "c": 1e-2, "d": 1e-1, "k": 1e3}
_PREFIXABLE = ("m", "s", "g")
_FACTOR = re.compile(r"^(?P<sym>[^\d+-]+?)(?P<pow>[+-]?\d+)?$")

DIMENSIONS = {
    "length": (1, 0, 0),
    "time": (0, 1, 0),
    "mass": (0, 0, 1),
    "velocity": (1, -1, 0),
    "angular velocity": (0, -1, 0),
    "dimensionless": (0, 0, 0),
}


def _symbol(sym: str):
    if sym in _BASE:
        return _BASE[sym]
    if len(sym) > 1 and sym[0] in _PREFIX and sym[1:] in _PREFIXABLE:
        f, dim = _BASE[sym[1:]]
        return _PREFIX[sym[0]] * f, dim
    return None


def parse_unit(text: str) -> tuple[float, tuple[int, int, int]]:
    """The SI factor and the (length, time, mass) dimension of a unit string.

    Raises
    ------
    ValueError
        A symbol is unknown; the message names it.

    Examples
    --------
    >>> factor, dim = parse_unit("nm ps-1")
    >>> round(factor, 9), dim
    (1000.0, (1, -1, 0))
    >>> round(parse_unit("Å/fs")[0], 6)
    100000.0
    """
    if isinstance(text, bytes):
        text = text.decode("utf-8", "replace")
    s = str(text).strip()
    if not s:
        return 1.0, (0, 0, 0)
    # the lenient "a/b c" of other writers: everything after a '/' is in the denominator
    num, _, den = s.partition("/")
    factor, dim = 1.0, [0, 0, 0]
    for part, sign in ((num, 1), (den, -1)):
        for token in part.replace("*", " ").split():
            try:
                value = float(token)
            except ValueError:
                pass
            else:
                if sign < 0 and value == 0:
                    raise ValueError(f"unit {text!r} divides by zero")
                factor *= value if sign > 0 else 1.0 / value
                continue
            m = _FACTOR.match(token.replace("^", ""))
            found = _symbol(m.group("sym")) if m else None
            if found is None:
                raise ValueError(f"unit {text!r} has the symbol {token!r}; expected SI symbols "
                                 "with prefixes (m, nm, s, ps, fs, kg, g, rad) or Å, amu")
            p = int(m.group("pow") or 1) * sign
            factor *= found[0] ** p
            dim = [d + p * e for d, e in zip(dim, found[1], strict=True)]
    return factor, tuple(dim)


def si_factor(text, quantity: str) -> float:
    """The factor taking values in unit ``text`` to SI for a ``quantity`` of :data:`DIMENSIONS`.

    Raises
    ------
    ValueError
        Unknown symbol, or a unit of another dimension (e.g. ``"s"`` for a length).

    Examples
    --------
    >>> si_factor("nm", "length")
    1e-09
    """
    factor, dim = parse_unit(text)
    if dim != DIMENSIONS[quantity]:
        raise ValueError(f"unit {text!r} is not a unit of {quantity}")
    return factor


class LammpsUnits(NamedTuple):
    """SI factors of one LAMMPS unit style."""

    style: str
    length: float    # m
    time: float      # s
    mass: float      # kg

    @property
    def velocity(self) -> float:
        return self.length / self.time

    @property
    def angular_velocity(self) -> float:
        return 1.0 / self.time


# LAMMPS documentation, "units" command
LAMMPS_UNITS = {
    "si": LammpsUnits("si", 1.0, 1.0, 1.0),
    "cgs": LammpsUnits("cgs", 1e-2, 1.0, 1e-3),
    "real": LammpsUnits("real", 1e-10, 1e-15, _AMU),
    "metal": LammpsUnits("metal", 1e-10, 1e-12, _AMU),
    "micro": LammpsUnits("micro", 1e-6, 1e-6, 1e-15),
    "nano": LammpsUnits("nano", 1e-9, 1e-9, 1e-21),
    "electron": LammpsUnits("electron", 5.29177210903e-11, 1e-15, _AMU),
}


def lammps_units(style: str) -> LammpsUnits:
    """The SI factors of LAMMPS unit ``style``.

    Raises
    ------
    ValueError
        ``lj`` (dimensionless) or an unknown style.

    Examples
    --------
    >>> round(lammps_units("real").velocity, 6)
    100000.0
    """
    key = str(style).strip().lower()
    if key == "lj":
        raise ValueError("units lj are dimensionless; flowpost needs physical units (rerun with "
                         "units si, or convert the dump to SI)")
    if key not in LAMMPS_UNITS:
        raise ValueError(f"units {style!r} is not a LAMMPS unit style flowpost knows; expected "
                         f"one of {', '.join(LAMMPS_UNITS)}")
    return LAMMPS_UNITS[key]
