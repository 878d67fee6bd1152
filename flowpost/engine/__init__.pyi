# The public names of flowpost.engine, imported lazily by lazy_loader (flowpost/engine/__init__.py);
# type checkers and IDEs read them here. tests/test_lazy_names.py imports each one.
from .dem import contacts, shapes, walls
from .dem.system import ContactParameters, System
from .run.scenario import ScenarioError, apply_overrides, load_scenario
from .run.simulate import SimulationError, SimulationInterrupted, simulate
from .studies.calibrate import calibrate
from .studies.drop_test import drop_test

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
