"""``from flowpost import engine`` is cheap: no kernel module and no Numba until a name is used
(flowpost/engine/__init__.py, lazy names of its ``__init__.pyi``), and each public name still
resolves to what it was."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys
import types

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]

#: flowpost.engine's public names and where each comes from (a module, or a module's attribute).
PUBLIC = {
    "load_scenario": ("flowpost.engine.run.scenario", "load_scenario"),
    "apply_overrides": ("flowpost.engine.run.scenario", "apply_overrides"),
    "ScenarioError": ("flowpost.engine.run.scenario", "ScenarioError"),
    "simulate": ("flowpost.engine.run.simulate", "simulate"),
    "SimulationError": ("flowpost.engine.run.simulate", "SimulationError"),
    "SimulationInterrupted": ("flowpost.engine.run.simulate", "SimulationInterrupted"),
    "drop_test": ("flowpost.engine.studies.drop_test", "drop_test"),
    "calibrate": ("flowpost.engine.studies.calibrate", "calibrate"),
    "System": ("flowpost.engine.dem.system", "System"),
    "ContactParameters": ("flowpost.engine.dem.system", "ContactParameters"),
    "shapes": ("flowpost.engine.dem.shapes", None),
    "contacts": ("flowpost.engine.dem.contacts", None),
    "walls": ("flowpost.engine.dem.walls", None),
}


def _fresh(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip().splitlines()[-1]


def test_importing_the_engine_loads_no_kernel_and_no_numba():
    code = ("import json, sys\n"
            "from flowpost import engine\n"
            "print(json.dumps(sorted(m for m in sys.modules if m == 'numba'\n"
            "                        or m.startswith('numba.') or m.startswith('flowpost.engine.'))))")
    loaded = json.loads(_fresh(code))
    assert not [m for m in loaded if m.endswith("_kernels")], loaded
    assert "numba" not in loaded, loaded
    # nothing of the engine at all: every name waits for its first use
    assert loaded == [], loaded


def test_the_names_are_offered_without_loading_them():
    code = ("import json, sys\n"
            "from flowpost import engine\n"
            "names = sorted(engine.__all__)\n"
            "print(json.dumps([names, 'numba' in sys.modules]))")
    names, numba_loaded = json.loads(_fresh(code))
    assert names == sorted(PUBLIC)
    assert not numba_loaded


@pytest.mark.parametrize("name", sorted(PUBLIC))
def test_each_public_name_resolves(name):
    import importlib

    from flowpost import engine

    module, attr = PUBLIC[name]
    expected = importlib.import_module(module)
    if attr is not None:
        expected = getattr(expected, attr)
    value = getattr(engine, name)
    assert value is expected
    if attr is None:
        assert isinstance(value, types.ModuleType)


def test_shapes_is_the_module_and_simulate_the_function():
    import flowpost.engine.run.simulate  # noqa: F401  (the module, imported by its full name)
    from flowpost import engine

    assert engine.shapes.brick().name == "brick"
    assert callable(engine.simulate) and not isinstance(engine.simulate, types.ModuleType)
    assert callable(engine.calibrate) and not isinstance(engine.calibrate, types.ModuleType)
