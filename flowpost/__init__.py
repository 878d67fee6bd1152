"""flowpost: post-processing of DEM granular-flow simulations.

Reproduces and generalises the post-processing of Mollon, Richefeu, Villard & Daudon (2012, JGR 117
F02036, Appendix A). Public names are imported lazily so that ``import flowpost`` and the command
line start fast; ``dir(flowpost)`` lists them all.
"""

from __future__ import annotations

import importlib

from flowpost.version import __version__  # noqa: F401  (flowpost.__version__)

# public name -> module that defines it
_LAZY = {
    "open_run": "flowpost.io",
    "Run": "flowpost.io",
    "Frame": "flowpost.io",
    "RunWriter": "flowpost.io",
    "RunFileError": "flowpost.io",
    "evict_isolated": "flowpost.eviction",
    "x_density": "flowpost.density",
    "lowess_2d": "flowpost.lowess",
    "track_front": "flowpost.front",
    "alpha_shape": "flowpost.alpha",
    "AlphaShape": "flowpost.alpha",
    "alpha_volume_curve": "flowpost.alpha",
    "solid_fraction": "flowpost.fraction",
    "interpolate": "flowpost.interpolation",
    "plane_field": "flowpost.interpolation",
    "deposit_metrics": "flowpost.deposit",
    "DepositMetrics": "flowpost.deposit",
    "analyse": "flowpost.analysis",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'flowpost' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
