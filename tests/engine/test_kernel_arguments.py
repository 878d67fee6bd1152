"""No engine kernel takes more than a dozen arguments (issue 45, "Kernel arguments grouped").

The step's kernels take their arrays in named groups (``flowpost.engine.dem._config``: ``Bodies``,
``Props``, ``Lists``, ...), read by field name, so that two arrays of one type cannot change
places unnoticed in a long positional list. This test reads every Numba function of the
engine's kernel modules (``_*_kernels.py``, in any subfolder) from its source and holds each to
:data:`MOST` parameters; a kernel that needs more takes another group.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import pathlib

import pytest
from numba.core.registry import CPUDispatcher

import flowpost.engine
from flowpost.engine.dem import _config

#: the most parameters a kernel may take
MOST = 12

ENGINE = pathlib.Path(flowpost.engine.__file__).resolve().parent
KERNEL_FILES = sorted(ENGINE.rglob("_*_kernels.py"))


def _is_jit(decorator) -> bool:
    """``@njit``, ``@njit(...)``, ``@numba.njit(...)``, ``@jit(...)``."""
    f = decorator.func if isinstance(decorator, ast.Call) else decorator
    name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
    return name in ("njit", "jit")


def _count(args: ast.arguments) -> int:
    return (len(args.posonlyargs) + len(args.args) + len(args.kwonlyargs)
            + (args.vararg is not None) + (args.kwarg is not None))


def jit_functions():
    """``(file, name, number of parameters)`` of every Numba function of the kernel files."""
    found = []
    for path in KERNEL_FILES:
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and any(_is_jit(d) for d in node.decorator_list):
                found.append((path.relative_to(ENGINE).as_posix(), node.name, _count(node.args)))
    return found


def test_the_kernel_files_are_found():
    names = {name for _, name, _ in jit_functions()}
    # the step loop's kernels, which once took 39 to 70 arguments
    assert {"advance", "initial_forces", "all_forces", "contact_law", "_drift_body",
            "reduce_kick_drift"} <= names
    assert len(names) >= 30


def test_no_kernel_takes_more_than_a_dozen_arguments():
    long = [f"{f}: {name} takes {k}" for f, name, k in jit_functions() if k > MOST]
    assert not long, "kernels with more than 12 parameters (group them): " + "; ".join(long)


@pytest.mark.parametrize("path", KERNEL_FILES, ids=lambda p: p.name)
def test_every_dispatcher_is_seen_in_the_source(path):
    """The source walk misses no kernel (a decorator spelled otherwise): each Numba dispatcher
    of the module is among the functions it found, with as many parameters."""
    rel = path.relative_to(ENGINE).with_suffix("")
    module = importlib.import_module(".".join(("flowpost.engine", *rel.parts)))
    seen = {name: k for f, name, k in jit_functions() if f == path.relative_to(ENGINE).as_posix()}
    for name, obj in vars(module).items():
        if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == module.__name__:
            params = inspect.signature(obj.py_func).parameters
            assert seen.get(obj.py_func.__name__) == len(params), name


def test_the_signature_types_follow_their_groups():
    """Each group's type in explicit signatures has a type per field, in the field's place."""
    for group, numba_type in ((_config.Slots, _config.SLOTS), (_config.Motion, _config.MOTION)):
        assert numba_type.instance_class is group
        assert numba_type.count == len(group._fields)
