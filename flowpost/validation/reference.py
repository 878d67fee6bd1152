"""The paper's numbers for its reference simulation, each with where it is stated.

They live in ``flowpost/validation/paper_reference.toml`` (package data), keyed as a report's
``metrics.json`` keys our values, so that :mod:`flowpost.validation.validate` can set the two side by side
and the figures can mark the paper's values (Figs. 7 and 9).
"""

from __future__ import annotations

import functools
import importlib.resources
import tomllib
from typing import NamedTuple

__all__ = ["PaperValue", "paper_reference", "paper_value", "paper_citation", "PAPER_N_PARTICLES",
           "COMPARISONS"]

COMPARISONS = ("relative", "at_most", "info")
"""How a value is compared: within the tolerance of it, at most it, or shown only."""


class PaperValue(NamedTuple):
    """One number the paper states.

    Attributes
    ----------
    key : str
        The metrics.json key of our value.
    value : float
        In SI units (fractions as fractions).
    unit : str
    compare : str
        One of :data:`COMPARISONS`.
    extensive : bool
        Depends on the size of the release: compared only at the paper's size.
    description : str
    source : str
        Section (and paragraph) or figure of the paper.
    """

    key: str
    value: float
    unit: str
    compare: str
    extensive: bool
    description: str
    source: str


@functools.cache
def _load() -> tuple[dict, tuple[PaperValue, ...]]:
    text = (importlib.resources.files("flowpost.validation") / "paper_reference.toml").read_text()
    data = tomllib.loads(text)
    rows = []
    for key, v in data["values"].items():
        if v["compare"] not in COMPARISONS:
            raise ValueError(f"paper_reference.toml values.{key}.compare is {v['compare']!r}; "
                             f"expected one of {COMPARISONS}")
        rows.append(PaperValue(key, float(v["value"]), v["unit"], v["compare"],
                               bool(v.get("extensive", False)), v["description"], v["source"]))
    meta = {k: v for k, v in data.items() if k != "values"}
    return meta, tuple(rows)


def paper_reference() -> tuple[PaperValue, ...]:
    """Every value of ``paper_reference.toml``, in the file's order.

    Examples
    --------
    >>> {r.key: r.value for r in paper_reference()}["share_bs_tangential"]
    0.662
    """
    return _load()[1]


def paper_value(key: str) -> PaperValue:
    """The paper's value of one metric.

    Examples
    --------
    >>> v = paper_value("volume_ratio_max_time")
    >>> v.value, v.unit, v.source
    (0.64, 's', 'Sect. 4.1 [26], Fig. 7')
    """
    for row in paper_reference():
        if row.key == key:
            return row
    raise KeyError(f"the paper states no value for {key!r}; expected one of "
                   f"{[r.key for r in paper_reference()]}")


def paper_citation() -> str:
    """The paper the values are from.

    Examples
    --------
    >>> paper_citation().startswith("Mollon, Richefeu, Villard & Daudon (2012)")
    True
    """
    return str(_load()[0]["paper"])


PAPER_N_PARTICLES = 6300
"""Bricks of the paper's reference simulation (Sect. 3.3)."""
