"""The public names of ``flowpost`` and ``flowpost.engine`` come from their ``__init__.pyi`` stubs
(lazy_loader): every name a stub lists imports, and is what the stub says it is."""

from __future__ import annotations

import ast
import importlib
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def stub_names(package: str) -> list[tuple[str, str, str | None]]:
    """(public name, module it comes from, attribute there or None for a submodule)."""
    tree = ast.parse((ROOT.joinpath(*package.split(".")) / "__init__.pyi").read_text())
    out = []
    for node in tree.body:
        if isinstance(node, ast.ImportFrom):
            assert node.level == 1, "lazy_loader stubs import relatively: from .module import name"
            for a in node.names:
                if node.module:
                    out.append((a.asname or a.name, f"{package}.{node.module}", a.name))
                else:
                    out.append((a.asname or a.name, f"{package}.{a.name}", None))
    return out


PACKAGES = ("flowpost", "flowpost.engine")
CASES = [(pkg, *entry) for pkg in PACKAGES for entry in stub_names(pkg)]


@pytest.mark.parametrize("package, name, module, attr", CASES,
                         ids=[f"{c[0]}.{c[1]}" for c in CASES])
def test_each_stub_name_imports(package, name, module, attr):
    pkg = importlib.import_module(package)
    value = getattr(pkg, name)
    expected = importlib.import_module(module)
    if attr is not None:
        expected = getattr(expected, attr)
    assert value is expected


@pytest.mark.parametrize("package", PACKAGES)
def test_all_is_the_stub(package):
    pkg = importlib.import_module(package)
    listed = {name for name, _, _ in stub_names(package)}
    declared = ast.literal_eval(next(
        n.value for n in ast.parse((ROOT.joinpath(*package.split(".")) / "__init__.pyi").read_text()).body
        if isinstance(n, ast.Assign) and n.targets[0].id == "__all__"))
    assert sorted(pkg.__all__) == sorted(listed) == sorted(declared)
    assert set(listed) <= set(dir(pkg))


@pytest.mark.parametrize("package, name", [("flowpost", "no_such_name"),
                                           ("flowpost.engine", "no_such_name"),
                                           ("flowpost.engine", "energy")])  # once offered, never there
def test_a_phantom_name_fails(package, name):
    pkg = importlib.import_module(package)
    with pytest.raises(AttributeError):
        getattr(pkg, name)


def test_import_is_lazy():
    """``import flowpost`` imports none of the analysis modules (the CLI starts fast)."""
    code = ("import sys, flowpost; print(sorted(m for m in sys.modules "
            "if m.startswith('flowpost.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=ROOT).stdout
    assert eval(out) == ["flowpost.core", "flowpost.core.version"]


def test_engine_functions_win_over_their_modules():
    import flowpost.engine.run.simulate  # noqa: F401
    import flowpost.engine.studies.calibrate  # noqa: F401
    from flowpost import engine

    assert callable(flowpost.engine.simulate) and callable(flowpost.engine.calibrate)
    assert not isinstance(flowpost.engine.simulate, type(engine))
