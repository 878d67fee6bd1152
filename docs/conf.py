"""Sphinx configuration: the pages of docs/ (Markdown, read by MyST) and the API reference
(api.rst), built from the docstrings (numpydoc format).

Build with ``python -m sphinx -W --keep-going -b html docs OUTDIR`` (the ``docs`` extra, or the
``test`` one: tests/test_docs_build.py builds them with warnings as errors).
"""

import logging
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
# the source tree's flowpost when it is not installed (an editable install gives the same one)
sys.path.insert(0, str(ROOT))

from flowpost.core.version import __version__  # noqa: E402

project = "flowpost"
author = "the flowpost authors"
copyright = "the flowpost authors, BSD-3-Clause"
version = release = __version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build"]

# autodoc: the annotations in the signatures (not repeated in the parameter lists, which give the
# units), members in source order. autosummary only draws the tables of api.rst; its
# entries are documented on the same page, so it generates no stub files into the source tree.
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
# numpy.typing.ArrayLike by its name, not the union it stands for
autodoc_type_aliases = {"ArrayLike": "numpy.typing.ArrayLike"}
autosummary_generate = False
# numpydoc: each class's own Attributes/Methods sections, not an automatic member list (the
# members autodoc documents are enough; numpydoc's list would add a toctree per class)
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# MyST: the pages link to each other as ``foo.md`` and to sections as ``foo.md#a-heading``
myst_heading_anchors = 3
myst_enable_extensions = ["colon_fence"]
nitpicky = False

html_theme = "alabaster"
html_title = f"flowpost {version}"


class _RepositoryFileLinks(logging.Filter):
    """Let the pages link to the repository's files outside docs/ (``../CONTRIBUTING.md``).

    MyST takes a Markdown link ending in ``.md`` for a page of the build and warns when none
    exists (``myst.xref_missing``); the link is then drawn as its text. Only that warning, and only
    for a file that exists outside docs/, is dropped: a link to a missing page or heading still
    fails the build.
    """

    _unknown = re.compile(r"Unknown source document '(?P<doc>[^']+)'")

    def filter(self, record: logging.LogRecord) -> bool:
        match = self._unknown.match(str(record.msg))
        if not match:
            return True
        target = pathlib.Path(match["doc"])
        outside = ROOT / "docs" not in target.parents
        return not (outside and any(target.with_name(target.name + suffix).is_file()
                                    for suffix in ("", ".md", ".rst")))


_ALIAS = re.compile(r"TypeAliasForwardRef\('numpy\.typing\.ArrayLike'\)|numpy\.typing\.ArrayLike")


def _short_aliases(app, what, name, obj, options, signature, return_annotation):
    """``ArrayLike`` as the source writes it (autodoc spells the alias out, inside a union as a
    ``TypeAliasForwardRef``)."""
    if signature:
        signature = _ALIAS.sub("ArrayLike", signature)
    return signature, return_annotation


def setup(app):
    app.connect("autodoc-process-signature", _short_aliases)
    # the logger MyST's reference resolver writes to (sphinx.util.logging prefixes "sphinx.")
    logging.getLogger("sphinx.myst_parser.sphinx_ext.myst_refs").addFilter(_RepositoryFileLinks())
