# The public names of flowpost.engine, imported lazily by lazy_loader (flowpost/engine/__init__.py) except
# ``simulate`` and ``calibrate``; type checkers and IDEs read them here. tests/test_lazy_names.py
# imports each one.
from . import contacts, shapes, walls
from .calibrate import calibrate
from .drop import drop_test
from .scenario import ScenarioError, apply_overrides, load_scenario
from .simulate import SimulationError, SimulationInterrupted, simulate
from .system import ContactParameters, System

__all__ = [
    "ContactParameters",
    "ScenarioError",
    "SimulationError",
    "SimulationInterrupted",
    "System",
    "apply_overrides",
    "calibrate",
    "contacts",
    "drop_test",
    "load_scenario",
    "shapes",
    "simulate",
    "walls",
]
