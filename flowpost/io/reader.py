"""Deprecated: the reader moved to :mod:`flowpost.io.readers.flowpost` and :func:`open_run` to
:mod:`flowpost.io.open`; import them from :mod:`flowpost.io`."""

from __future__ import annotations

import importlib
import warnings

_MOVED = {
    "open_run": "flowpost.io.open",
    "FlowpostRun": "flowpost.io.readers.flowpost",
    "Run": "flowpost.io.run",
    "Frame": "flowpost.io.run",
    "count_frames": "flowpost.io.hdf5",
}

__all__ = sorted(_MOVED)


def __getattr__(name: str):
    module = _MOVED.get(name)
    if module is None:
        raise AttributeError(f"module 'flowpost.io.reader' has no attribute {name!r}")
    warnings.warn(f"flowpost.io.reader.{name} is deprecated; import it from {module}",
                  DeprecationWarning, stacklevel=2)
    return getattr(importlib.import_module(module), name)
