"""The distribution as a user installs it: a wheel (not an editable install), used from another
folder.

The slow test builds the wheel from a copy of the source tree, installs it without its
dependencies into a fresh virtual environment that sees this interpreter's packages (a ``.pth``
file naming them: nothing is downloaded but the build backend), and runs the ``flowpost`` script
from a temporary folder with no ``PYTHONPATH``.
"""

from __future__ import annotations

import os
import pathlib
import shutil
import site as _site
import subprocess
import sys
import tomllib
import zipfile

import pytest

from tests._progress import run_watched

ROOT = pathlib.Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_every_package_is_in_the_distribution():
    listed = set(PYPROJECT["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts)
             for p in (ROOT / "flowpost").rglob("__init__.py")}
    mapped = set(PYPROJECT["tool"]["setuptools"]["package-dir"])
    assert listed == found | mapped


def test_the_demo_data_is_package_data():
    from flowpost.engine.run.demo import DEMO_SCENARIO, demo_scenario

    data = PYPROJECT["tool"]["setuptools"]["package-data"]["flowpost.engine.examples"]
    folder = ROOT / PYPROJECT["tool"]["setuptools"]["package-dir"]["flowpost.engine.examples"]
    assert all((folder / name).is_file() for name in data)
    assert demo_scenario() == ROOT / DEMO_SCENARIO
    assert DEMO_SCENARIO.name in data
    # the packing the demo starts from ships with it
    state = tomllib.loads(demo_scenario().read_text())["bricks"]["state"]["file"]
    assert state in data


def _source_copy(dest: pathlib.Path) -> pathlib.Path:
    src = dest / "src"
    try:
        files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others",
                                "--exclude-standard"], cwd=ROOT, capture_output=True,
                               check=True).stdout.decode().split("\0")
    except (OSError, subprocess.CalledProcessError):
        shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
            ".git", "build", "dist", "*.egg-info", "__pycache__", "*.h5"))
        return src
    for name in filter(None, files):
        if (ROOT / name).is_file():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, src / name)
    return src


@pytest.mark.slow  # builds a wheel and a virtual environment: about a minute
def test_wheel_installs_and_runs_from_another_folder(tmp_path):
    src = _source_copy(tmp_path)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PIP_REQUIRE_VIRTUALENV")}
    built = run_watched([sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "-q",
                         "-w", str(tmp_path / "dist")], env=env)
    if built.returncode and "No matching distribution" in built.stderr:
        pytest.skip("the build backend (setuptools>=68) cannot be installed here")
    assert built.returncode == 0, built.stderr
    wheel = next((tmp_path / "dist").glob("flowpost-*.whl"))
    with zipfile.ZipFile(wheel) as z:           # one import package: the engine is inside it
        top = next(n for n in z.namelist() if n.endswith(".dist-info/top_level.txt"))
        assert z.read(top).decode().split() == ["flowpost"]
        assert {n.split("/")[0] for n in z.namelist() if "dist-info" not in n} == {"flowpost"}
        # the package's annotations reach type checkers (PEP 561), and the lazy names' stubs too
        assert {"flowpost/py.typed", "flowpost/__init__.pyi",
                "flowpost/engine/__init__.pyi"} <= set(z.namelist())
    venv = tmp_path / "venv"
    run_watched([sys.executable, "-m", "venv", str(venv)], check=True, env=env)
    python = venv / "bin" / "python"
    # This interpreter's packages, after the new environment's own. Not --system-site-packages:
    # run from a virtual environment, that gives the base interpreter's packages, not the
    # environment's. A path named in a .pth file is not a site directory, so the editable
    # install's finder (a .pth of this interpreter's) does not follow, and flowpost (the engine
    # with it) comes from the wheel.
    purelib = run_watched([str(python), "-c", "import sysconfig; "
                           "print(sysconfig.get_paths()['purelib'])"], check=True,
                          env=env).stdout.strip()
    (pathlib.Path(purelib) / "outer-packages.pth").write_text(
        "\n".join(_site.getsitepackages()) + "\n")
    run_watched([str(python), "-m", "pip", "install", "--no-deps", "--no-index", "-q",
                 str(wheel)], check=True, env=env)
    work = tmp_path / "elsewhere"
    work.mkdir()

    def run(*args):
        r = run_watched([str(venv / "bin" / "flowpost"), *args], cwd=work, env=env)
        assert r.returncode == 0, r.stderr
        return r.stdout

    assert "--scenario" in run("demo", "--help")
    check = run_watched(
        [str(python), "-c",
         "import flowpost, flowpost.engine.run.demo, flowpost.engine.run.scenario\n"
         "from flowpost.data import make_run_file\n"
         "print(flowpost.__file__)\nprint(flowpost.engine.__file__)\n"
         "p = flowpost.engine.run.demo.demo_scenario()\nprint(p)\n"
         "flowpost.engine.run.scenario.load_scenario(p)\n"
         "make_run_file('run.h5', n_frames=3, n_particles=20)\n"
         "assert sorted(flowpost.__all__) == sorted(dir(flowpost)) or flowpost.alpha_shape\n"],
        cwd=work, env=env)
    assert check.returncode == 0, check.stderr
    site = str(venv)
    for line in check.stdout.splitlines():          # everything from the wheel, not the tree
        assert line.startswith(site), check.stdout
    assert "particles" in run("info", "run.h5")
