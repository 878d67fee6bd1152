"""Scenario files: TOML -> validated, frozen dataclasses (keys documented in docs/engine.md).

``load_scenario(path)`` reads a TOML file (or takes a dict), applies ``--set`` style overrides,
checks every key (unknown keys, wrong types and non-physical values are errors that name the
key) and builds the bricks (an explicit list or a lattice fill of a box). The complete scenario
text, overrides included, travels with the result (``Scenario.toml``) so that a run file records
exactly what made it.

This module reads the file and applies the overrides; each section's keys are checked in
:mod:`flowpost.engine.run.scenario_sections`, and the dataclasses it returns are
:mod:`flowpost.engine.run.scenario_types`' (their names are importable from here too).
"""

from __future__ import annotations

import copy
import os
import tomllib
from collections.abc import Sequence
from pathlib import Path

from .scenario_sections import (
    check_table,
    read_bricks,
    read_contact,
    read_output,
    read_scene,
    read_shapes,
    read_string,
    read_time,
    read_walls,
)
from .scenario_types import Bricks, OutputSpec, Scenario, ScenarioError, SceneSpec, TimeSpec
from .toml_text import dump_toml

__all__ = ["Scenario", "Bricks", "TimeSpec", "OutputSpec", "SceneSpec", "ScenarioError",
           "load_scenario", "apply_overrides"]


def apply_overrides(data: dict, overrides: Sequence[str] | None) -> dict:
    """Return a copy of a scenario dict with ``key.path=value`` overrides applied.

    Values are parsed as TOML values (``0.6``, ``[0, 1, 0]``, ``"name"``); a bare word that is
    not valid TOML is taken as a string. List items are addressed by index (``walls.0.remove_at``).

    Examples
    --------
    >>> apply_overrides({"contact": {}}, ["contact.brick_substrate.mu=0.6"])
    {'contact': {'brick_substrate': {'mu': 0.6}}}
    """
    out = copy.deepcopy(data)
    for item in overrides or ():
        if not isinstance(item, str) or "=" not in item:
            raise ScenarioError(f"override {item!r} is not of the form key.path=value")
        key, text = item.split("=", 1)
        key = key.strip()
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        parts = key.split(".")
        if not key or any(not p for p in parts):
            raise ScenarioError(f"override {item!r} has an empty key")
        node = out
        for depth, p in enumerate(parts[:-1]):
            here = ".".join(parts[: depth + 1])
            if isinstance(node, list):
                if not p.isdigit() or int(p) >= len(node):
                    raise ScenarioError(f"override {item!r}: {here} is not an item of the list")
                node = node[int(p)]
            else:
                nxt = node.setdefault(p, {})
                if not isinstance(nxt, dict | list):
                    raise ScenarioError(f"override {item!r}: {here} is a value, not a table")
                node = nxt
        last = parts[-1]
        if isinstance(node, list):
            if not last.isdigit() or int(last) >= len(node):
                raise ScenarioError(f"override {item!r}: {key} is not an item of the list")
            node[int(last)] = value
        else:
            node[last] = value
    return out


def load_scenario(source: str | os.PathLike | dict,
                  overrides: Sequence[str] | None = None) -> Scenario:
    """Load and validate a scenario.

    Parameters
    ----------
    source : str, pathlib.Path or dict
        A TOML file, or the already parsed dict.
    overrides : sequence of str, optional
        ``key.path=value`` items (the CLI's ``--set``), applied before validation.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Naming the offending key.

    Examples
    --------
    >>> sc = load_scenario({"bricks": {"list": [{"position": [0, 0.1, 0]}]},
    ...                     "scene": {"slope_angle_deg": 45.0}},
    ...                    overrides=["time.dt=1e-5"])
    >>> sc.bricks.count, sc.time.dt, sc.brick_substrate.mu
    (1, 1e-05, 0.46)
    """
    if isinstance(source, dict):
        data, name, base = source, "scenario", Path.cwd()
    else:
        p = Path(source)
        try:
            text = p.read_text()
        except OSError as exc:
            raise ScenarioError(f"cannot read scenario {p}: {exc.strerror}") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"{p} is not valid TOML: {exc}") from None
        name, base = p.stem, p.parent
    data = apply_overrides(data, overrides)
    check_table(data, "", ("name", "shapes", "bricks", "contact", "scene", "walls", "time",
                      "output"))
    name = read_string(data, "name", "", name) if "name" in data else name
    names, shapes = read_shapes(data)
    bricks, placed = read_bricks(data, names, shapes, base)
    bb, bs, extra = read_contact(data)
    scene = read_scene(data)
    state, state_walls = placed if placed is not None else (None, ())
    walls = read_walls(data, scene, ("brick_substrate", *extra), state_walls)
    unused = sorted(set(extra) - {w.contact for w in walls})
    if unused:
        raise ScenarioError(f"contact.{unused[0]} is a class no wall names (contact = "
                            f"\"{unused[0]}\"); expected brick_brick, brick_substrate or a wall's "
                            "class (a misspelt name?)")
    tspec = read_time(data)
    ospec = read_output(data, tspec.dt)
    return Scenario(name=name, shapes=tuple(shapes), bricks=bricks, brick_brick=bb,
                    brick_substrate=bs, scene=scene, walls=walls, time=tspec, output=ospec,
                    toml=dump_toml(data), data=data, wall_contacts=extra, state=state)
