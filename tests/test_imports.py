"""The import rules of docs/architecture.md (its layers) and docs/conventions.md (rule 13), checked
on the source (``ast``), not at run time.

Every ``import`` statement of a module counts, at any depth (one inside a function is still an
import: a circle "fixed" that way is still a circle). ``from a.b import c`` is an import of the
module ``a.b.c`` when that is a module, else of ``a.b``; importing ``a.b.c`` is not counted as an
import of its parent packages. A package's ``__init__.pyi`` stub (lazy names) counts as imports of
that package.

The rules (docs/architecture.md draws them):

1. No import cycle among the modules of ``flowpost/`` (the engine, ``flowpost.engine``, included).
2. The shared layer (``flowpost.io``: the run-file schema, reader and writer; ``flowpost.core``:
   the input checks, quaternions, the version, the CPUs a process may use, Numba's cache kept in
   step with the kernels' sources) imports nothing of flowpost outside itself, and nothing of the
   engine.
3. No flowpost module outside the engine imports ``flowpost.engine``, except the command line
   (``flowpost.cli``, ``flowpost.commands.*``), which imports it lazily for the commands that
   simulate.
4. No library module (anything but ``flowpost.cli`` and ``flowpost.commands.*``; all of
   ``flowpost.engine``) imports ``flowpost.cli`` or ``flowpost.commands``.
5. The engine imports of flowpost only the shared layer.
5a. Inside the engine, its rooms stand on each other in one order (docs/architecture.md, "The
   engine's rooms"): the DEM core (``flowpost.engine.dem``: ``_config``, the ``_*_kernels``,
   shapes, contacts, walls, system, saved_state, threads: :data:`CORE`) imports nothing of the
   other rooms; the run driver
   (``flowpost.engine.run``: scenario files, the simulation, the demo, the TOML text) only the
   core; the experiment set-ups (``flowpost.engine.setup``) the core and the run driver; the
   studies (``flowpost.engine.studies``: drop tests, calibration, sweeps) the core, the run
   driver and the set-ups. So nothing in the core, the run driver or the set-ups imports the
   studies. No room imports the package ``flowpost.engine`` (its lazy names, which reach every
   room), every engine module but that package is in a room, and the core's private modules
   (``_config``, the kernels) are imported only inside the core.
5b. The analysis (flowpost outside the figures, the report, ``flowpost.validation.validate``,
   ``flowpost.validation.claims`` and the command line, whose ``flowpost.commands._warmup``
   draws a small report) never imports the figures or the report.
5c. Appendix A (``flowpost.geometry``: Delaunay, alpha shapes, solid fraction, interpolation;
   ``flowpost.fronts``: eviction, x-density, LOWESS, fronts) imports only the shared layer, the
   kernels' options ``flowpost._config`` and its own subpackage: the geometry and the fronts
   stand side by side.
5d. The run metrics (the modules at the top of ``flowpost/``: deposit, energy, layering,
   substrate, slope flow, sensitivity, export, synthetic runs, the metrics table of an analysis
   ``flowpost.run_metrics``) import only the shared layer, Appendix A and each other: never the
   pipeline (``flowpost.analysis``), which stands on them. ``flowpost.run_metrics``, which the
   report, the verdicts (``flowpost.validation``) and the comparison (``flowpost compare``) take
   their numbers from, imports none of the report, the figures or the verdicts.
5e. The report (``flowpost.report``) only renders, and nothing of flowpost imports it but the
   command line (``flowpost.cli``, ``flowpost.commands.*``; the demo's warm-up,
   ``flowpost.commands._warmup``, draws a small report to compile its kernels ahead): the figures
   and the verdicts take their metrics from ``flowpost.run_metrics``, below them.
6. No private name crosses a module: ``from m import _x`` is refused (``__dunder__`` names are not
   private), and a private module ``p._m`` (a kernel module ``_*_kernels``, ``_config``,
   ``plots._style``, ``commands._input``) is imported only by modules inside its own package
   ``p`` (and its subpackages).

Listed exceptions (:data:`EXCEPTIONS`), each a known debt with its reason: none today.
"""

from __future__ import annotations

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("flowpost",)
ENGINE = "flowpost.engine"
#: The modules of the DEM core (``flowpost.engine.dem.<name>``): a test checks that they are there.
CORE = ("_config", "_box_box_kernels", "_contact_kernels", "_geometry_kernels",
        "_integrate_kernels", "_neighbour_kernels", "_system_kernels", "_wall_kernels", "shapes",
        "contacts", "walls", "system", "saved_state", "threads")
#: The engine's rooms, bottom first: each may import its own and those below it (rule 5a).
ROOMS = ("dem", "run", "setup", "studies")
SHARED = ("flowpost.io", "flowpost.core")
CLI = ("flowpost.cli", "flowpost.commands")
APPENDIX_A = ("flowpost.geometry", "flowpost.fronts")
#: top-level modules of flowpost that are not run metrics
NOT_METRICS = ("flowpost", "flowpost._config", "flowpost.cli", "flowpost.report")
ABOVE_ANALYSIS = ("flowpost.plots", "flowpost.report", "flowpost.validation.validate",
                  "flowpost.validation.claims") + CLI
REPORT = "flowpost.report"
#: the modules that may import the report (rule 5e)
REPORT_USERS = CLI
#: the metrics table the report, the verdicts and the comparison take their numbers from
RUN_METRICS = "flowpost.run_metrics"

# (importer prefix, imported prefix, rule) -> why it is allowed for now
EXCEPTIONS: dict[tuple[str, str, str], str] = {}


def _modules() -> dict[str, pathlib.Path]:
    mods = {}
    for pkg in PACKAGES:
        for p in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(p.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join(parts)] = p
    return mods


MODULES = _modules()


def _is_package(mod: str) -> bool:
    return MODULES[mod].name == "__init__.py"


def _sources(mod: str):
    yield MODULES[mod]
    stub = MODULES[mod].with_suffix(".pyi")
    if _is_package(mod) and stub.exists():
        yield stub


def imports_of(mod: str) -> list[tuple[str, str | None, int]]:
    """(imported module, imported name or None, line) for every import statement of ``mod``."""
    out = []
    for path in _sources(mod):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                out += [(a.name, None, node.lineno) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = mod.split(".") if _is_package(mod) else mod.split(".")[:-1]
                    parts = parts[: len(parts) - (node.level - 1)]
                    base = ".".join(parts + ([base] if base else []))
                for a in node.names:
                    full = f"{base}.{a.name}"
                    out.append((full, None, node.lineno) if full in MODULES
                               else (base, a.name, node.lineno))
    return [(m, n, line) for m, n, line in out if m.split(".")[0] in PACKAGES]


GRAPH = {mod: imports_of(mod) for mod in MODULES}


def _under(mod: str, prefix: str) -> bool:
    return mod == prefix or mod.startswith(prefix + ".")


def _excepted(importer: str, imported: str, rule: str) -> bool:
    return any(r == rule and _under(importer, a) and _under(imported, b)
               for a, b, r in EXCEPTIONS)


def _private(name: str | None) -> bool:
    return bool(name) and name.startswith("_") and not name.startswith("__")


def _where(mod, line):
    return f"{MODULES[mod].relative_to(ROOT)}:{line}"


def test_no_import_cycle():
    edges = {m: sorted({t for t, _, _ in GRAPH[m] if t in MODULES and t != m}) for m in MODULES}
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for t in edges[m]:
            if state.get(t) == 1:
                cycles.append(stack[stack.index(t):] + [t])
            elif t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(MODULES):
        if m not in state:
            visit(m)
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def _violations(importers, allowed, rule):
    bad = []
    for mod in MODULES:
        if not importers(mod):
            continue
        for target, _, line in GRAPH[mod]:
            if not allowed(mod, target) and not _excepted(mod, target, rule):
                bad.append(f"{_where(mod, line)}: {mod} imports {target}")
    return bad


def test_the_shared_layer_imports_only_itself():
    bad = _violations(
        lambda m: any(_under(m, s) for s in SHARED),
        lambda m, t: not _under(t, ENGINE) and (not _under(t, "flowpost")
                                                  or any(_under(t, s) for s in SHARED)),
        "shared")
    assert not bad, "\n".join(bad)


def test_the_analysis_never_imports_the_figures_or_the_report():
    bad = _violations(
        lambda m: not _under(m, ENGINE) and not any(_under(m, a) for a in ABOVE_ANALYSIS),
        lambda m, t: not any(_under(t, a) for a in ABOVE_ANALYSIS), "figures")
    assert not bad, "\n".join(bad)


def test_analysis_never_imports_the_engine():
    bad = _violations(
        lambda m: not _under(m, ENGINE) and not any(_under(m, c) for c in CLI),
        lambda m, t: not _under(t, ENGINE), "engine")
    assert not bad, "\n".join(bad)


def test_library_never_imports_the_command_line():
    bad = _violations(
        lambda m: not any(_under(m, c) for c in CLI),
        lambda m, t: not any(_under(t, c) for c in CLI), "cli")
    assert not bad, "\n".join(bad)


def test_engine_stands_on_the_shared_layer_only():
    bad = _violations(
        lambda m: _under(m, ENGINE),
        lambda m, t: (_under(t, ENGINE) or not _under(t, "flowpost")
                      or any(_under(t, s) for s in SHARED)),
        "engine-flowpost")
    assert not bad, "\n".join(bad)


def engine_room(mod: str) -> str | None:
    """The room of an engine module (:data:`ROOMS`), or None (the package ``flowpost.engine``
    itself, anything outside the engine, or an engine module in no room)."""
    parts = mod.split(".")
    if parts[:2] != ENGINE.split(".") or len(parts) < 3:
        return None
    return parts[2] if parts[2] in ROOMS else None


def _core_private(mod: str) -> bool:
    return engine_room(mod) == "dem" and any(_private(p) for p in mod.split(".")[2:])


def test_every_engine_module_is_in_a_room():
    lost = sorted(m for m in MODULES
                  if _under(m, ENGINE) and m != ENGINE and engine_room(m) is None)
    assert not lost, f"engine modules in no room (rule 5a): {lost}"
    assert {engine_room(m) for m in MODULES if _under(m, ENGINE)} >= set(ROOMS)


def test_the_core_is_in_its_room():
    assert {f"{ENGINE}.dem.{name}" for name in CORE} <= set(MODULES)


def test_the_engine_rooms_stand_on_the_ones_below():
    def allowed(m, t):
        if not _under(t, ENGINE):
            return True
        room, below = engine_room(m), engine_room(t)
        if below is None:           # the package's lazy names, or a module in no room
            return False
        if _core_private(t) and room != "dem":
            return False            # the core's private modules stay inside it
        return ROOMS.index(below) <= ROOMS.index(room)

    bad = _violations(lambda m: engine_room(m) is not None, allowed, "engine-rooms")
    assert not bad, "\n".join(bad)


def test_nothing_below_the_studies_imports_them():
    bad = _violations(lambda m: engine_room(m) in ("dem", "run", "setup"),
                      lambda m, t: engine_room(t) != "studies", "engine-studies")
    assert not bad, "\n".join(bad)


def _run_metric(mod: str) -> bool:
    return mod.count(".") == 1 and not _is_package(mod) and mod not in NOT_METRICS


def test_appendix_a_stands_on_the_shared_layer_only():
    def allowed(m, t):
        own = next(a for a in APPENDIX_A if _under(m, a))
        return (_under(t, own) or t == "flowpost._config"
                or any(_under(t, s) for s in SHARED))
    bad = _violations(lambda m: any(_under(m, a) for a in APPENDIX_A), allowed, "appendix-a")
    assert not bad, "\n".join(bad)


def test_run_metrics_stand_below_the_pipeline():
    bad = _violations(
        _run_metric,
        lambda m, t: (_run_metric(t) or any(_under(t, a) for a in APPENDIX_A)
                      or any(_under(t, s) for s in SHARED)),
        "metrics")
    assert not bad, "\n".join(bad)
    metrics = set(filter(_run_metric, MODULES))
    assert {"flowpost.deposit", "flowpost.energy", "flowpost.sensitivity", RUN_METRICS} <= metrics


def test_the_metrics_table_stands_below_the_report_the_figures_and_the_verdicts():
    above = (REPORT, "flowpost.plots", "flowpost.validation")
    bad = _violations(lambda m: m == RUN_METRICS,
                      lambda m, t: not any(_under(t, a) for a in above), "run-metrics")
    assert not bad, "\n".join(bad)


def test_nothing_but_the_command_line_and_the_warm_up_imports_the_report():
    bad = _violations(
        lambda m: m != REPORT and not any(_under(m, u) for u in REPORT_USERS),
        lambda m, t: not _under(t, REPORT), "report")
    assert not bad, "\n".join(bad)


def test_no_private_name_crosses_a_module():
    bad = []
    for mod in MODULES:
        for target, name, line in GRAPH[mod]:
            if target == mod:
                continue
            parts = target.split(".")
            private_module = next((k for k, p in enumerate(parts) if _private(p)), None)
            if private_module is not None:
                home = ".".join(parts[:private_module])   # the package the private module is in
                if not _under(mod, home) and not _excepted(mod, target, "private"):
                    bad.append(f"{_where(mod, line)}: {mod} imports the private module {target}")
            if _private(name) and not _excepted(mod, target, "private"):
                bad.append(f"{_where(mod, line)}: {mod} imports the private name {target}.{name}")
    assert not bad, "\n".join(bad)


def test_each_exception_is_still_needed():
    """A listed exception that nothing needs any more is removed from the list (none is listed
    today; the test keeps the list honest when one is added)."""
    stale = [key for key in sorted(EXCEPTIONS)
             if not any(_under(m, key[0]) and _under(t, key[1])
                        for m in MODULES for t, _, _ in GRAPH[m])]
    assert not stale, f"no longer needed: {stale}"


def test_the_shared_layer_is_public_and_documented():
    """What the engine and the analysis both stand on: public modules with a docstring and an
    ``__all__`` (the names they offer)."""
    bad = []
    for mod in MODULES:
        if not any(_under(mod, s) for s in SHARED):
            continue
        tree = ast.parse(MODULES[mod].read_text())
        names = {t.id for node in tree.body if isinstance(node, ast.Assign | ast.AnnAssign)
                 for t in (node.targets if isinstance(node, ast.Assign) else [node.target])
                 if isinstance(t, ast.Name)}
        if any(_private(p) for p in mod.split(".")):
            bad.append(f"{mod}: a private module in the shared layer")
        if not ast.get_docstring(tree):
            bad.append(f"{mod}: no module docstring")
        if "__all__" not in names and mod != "flowpost.core.version":
            bad.append(f"{mod}: no __all__")
    assert not bad, "\n".join(bad)
