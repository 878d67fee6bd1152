"""engine: a compact Numba DEM of spheropolyhedron bricks (Mollon et al. 2012, Sect. 2).

Public names::

    engine.load_scenario(path, overrides=None) -> Scenario
    engine.apply_overrides(scenario_dict, ["contact.brick_substrate.mu=0.6", ...]) -> dict
    engine.simulate(scenario, output, progress=True, resume=False) -> pathlib.Path
    engine.drop_test(...) -> xarray.Dataset
    engine.calibrate(bs_trajectories, bb_trajectories, ...) -> Calibration
    engine.shapes.brick(...) -> Shape
"""

from __future__ import annotations

from importlib import import_module

__all__ = ["load_scenario", "apply_overrides", "simulate", "drop_test", "calibrate", "shapes",
           "walls", "System", "ContactParameters", "ScenarioError", "SimulationError"]

# ``simulate`` and ``calibrate`` are both submodules and functions: import the functions now, so
# that the package attribute is the function even after ``import engine.simulate`` elsewhere.
from .calibrate import calibrate  # noqa: E402
from .simulate import SimulationError, simulate  # noqa: E402

_LAZY = {
    "load_scenario": "engine.scenario",
    "apply_overrides": "engine.scenario",
    "ScenarioError": "engine.scenario",
    "drop_test": "engine.drop",
    "System": "engine.system",
    "ContactParameters": "engine.system",
}


def __getattr__(name):
    if name in ("shapes", "walls", "contacts", "energy"):
        return import_module(f"engine.{name}")
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'engine' has no attribute {name!r}")
