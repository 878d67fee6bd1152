"""TOML text from a dict: the scenario files the engine writes (``flowpost prepare``) and the
complete scenario text a run file records (``Scenario.toml``).

Python's ``tomllib`` reads TOML and writes none. This writer covers what scenarios hold: tables,
arrays of tables, strings, booleans, integers, floats (``inf`` and ``nan`` included) and nested
numeric arrays; its output reads back through ``tomllib`` to the same dict (a doctest, and
tests/engine/test_scenarios.py). Keys that are not bare words are quoted.
"""

from __future__ import annotations

import math

__all__ = ["dump_toml"]


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if math.isnan(v):
            return "nan"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _is_table_array(v):
    return isinstance(v, list) and v and all(isinstance(x, dict) for x in v)


def dump_toml(data: dict, _prefix: str = "") -> str:
    """Write a dict as TOML (round-trips through ``tomllib``).

    Examples
    --------
    >>> import tomllib
    >>> d = {"a": 1, "t": {"x": [1.0, 2.0]}, "w": [{"k": "v"}]}
    >>> tomllib.loads(dump_toml(d)) == d
    True
    """
    lines = []
    for k, v in data.items():
        if not isinstance(v, dict) and not _is_table_array(v):
            lines.append(f"{_key(k)} = {_toml_value(v)}")
    for k, v in data.items():
        full = f"{_prefix}.{_key(k)}" if _prefix else _key(k)
        if isinstance(v, dict):
            body = dump_toml(v, full)
            lines.append(f"\n[{full}]")
            if body:
                lines.append(body)
        elif _is_table_array(v):
            for item in v:
                lines.append(f"\n[[{full}]]")
                body = dump_toml(item, full)
                if body:
                    lines.append(body)
    return "\n".join(x for x in lines if x is not None).strip("\n")


def _key(k):
    k = str(k)
    return k if k.replace("_", "").replace("-", "").isalnum() else _toml_value(k)
