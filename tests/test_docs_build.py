"""The documentation builds with Sphinx with warnings as errors (docs/conf.py: the Markdown pages
of docs/ and the API reference, docs/api.rst, from the docstrings), and the reference documents
every public name.

The ``test`` extra installs Sphinx, numpydoc and MyST (the ``docs`` extra has them alone); without
them the test is skipped. The build runs in a subprocess, as ``python -m sphinx -W --keep-going -b
html docs OUTDIR``, into a temporary folder: nothing is written into docs/.
"""

from __future__ import annotations

import pathlib
import sys

import pytest

from tests._progress import run_watched

ROOT = pathlib.Path(__file__).resolve().parents[1]

pytest.importorskip("sphinx", reason="Sphinx is not installed (pip install -e '.[docs]')")
pytest.importorskip("numpydoc", reason="numpydoc is not installed (pip install -e '.[docs]')")
pytest.importorskip("myst_parser", reason="myst-parser is not installed (pip install -e '.[docs]')")


def _public_names():
    """The ids the API reference must hold: flowpost's and flowpost.engine's public names."""
    import types

    import flowpost
    import flowpost.engine

    ids = [f"flowpost.{name}" for name in flowpost.__all__]
    for name in flowpost.engine.__all__:
        obj = getattr(flowpost.engine, name)
        # a module by its own name (engine.shapes is flowpost.engine.dem.shapes)
        ids.append(f"module-{obj.__name__}" if isinstance(obj, types.ModuleType)
                   else f"flowpost.engine.{name}")
    return ids


@pytest.mark.slow  # imports the whole package and reads every page: 20-60 s
def test_docs_build_with_warnings_as_errors(tmp_path):
    out = tmp_path / "html"
    built = run_watched([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-b", "html",
                         str(ROOT / "docs"), str(out)], cwd=ROOT, watch=[tmp_path],
                        waiting_for="the Sphinx build of docs/")
    assert built.returncode == 0, built.stdout[-3000:] + built.stderr
    for page in ["index", "api", *(p.stem for p in (ROOT / "docs").glob("*.md"))]:
        assert (out / f"{page}.html").is_file(), page
    api = (out / "api.html").read_text()
    missing = [i for i in _public_names() if f'id="{i}"' not in api]
    assert not missing, f"docs/api.rst documents none of {missing}"
