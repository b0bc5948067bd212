"""Sphinx configuration: the API reference is built from the numpydoc docstrings.

Build: ``python -m sphinx -W -b html docs docs/_build/html`` (warnings are errors, as in CI:
``tests/test_docs.py`` runs the same build).
"""

import os
import sys

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, ROOT)
os.environ.setdefault("MPLBACKEND", "Agg")

project = "proxreg"
author = "proxreg developers"
copyright = "proxreg developers"  # noqa: A001 - the Sphinx setting's name

from proxreg import __version__ as release  # noqa: E402

version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
]

numpydoc_show_class_members = False  # members are listed by autodoc's :members:
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the numpydoc "Parameters" sections carry the types
autosummary_generate = False

exclude_patterns = ["_build"]
html_theme = "alabaster"
html_static_path = []
html_theme_options = {"description": "Exact, certified projection onto non-convex sets"}
