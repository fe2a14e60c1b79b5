"""Sphinx configuration of the cvt-casadi documentation.

Build (warnings are errors, as in CI)::

    python -m sphinx -W --keep-going -b html docs docs/_build/html

Generated at build time, never committed (``docs/_generated/``, ``docs/notebooks/``,
``docs/api/generated/``): the signal table from :mod:`cvt_casadi.signals`, copies of the
notebooks of ``notebooks/`` (myst-nb executes them in the build with ``CVT_NOTEBOOK_FAST=1``,
the short settings of the test suite) and the autosummary pages of the API reference.
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(DOCS))

# the notebooks' short settings (tests/test_notebooks.py) and a non-interactive backend; the
# kernels myst-nb starts inherit this environment
os.environ["CVT_NOTEBOOK_FAST"] = "1"
os.environ["MPLBACKEND"] = "Agg"

from _ext import signal_table  # noqa: E402

import cvt_casadi  # noqa: E402

project = "cvt-casadi"
author = "cvt-casadi developers"
copyright = "2026, cvt-casadi developers"
release = cvt_casadi.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_nb",
    "_ext.checked_refs",
    "_ext.parameter_fields",
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "_generated", "Thumbs.db", ".DS_Store", "jupyter_execute",
                    "**/.ipynb_checkpoints"]
templates_path = ["_templates"]

# -- API reference ----------------------------------------------------------------------------
autosummary_generate = True
autosummary_ignore_module_all = True     # members defined in a module, not its re-exports
autosummary_imported_members = False
autodoc_typehints = "none"               # numpydoc sections carry the types and units
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "show-inheritance": True}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# -- notebooks (myst-nb) ------------------------------------------------------------------------
nb_execution_mode = "force"              # every build executes every notebook
nb_execution_timeout = 900               # [s] per cell
nb_execution_raise_on_error = True       # a failing cell fails the build
nb_execution_in_temp = True              # files a notebook writes go to a temporary directory
nb_merge_streams = True
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3

# -- HTML ---------------------------------------------------------------------------------------
html_theme = "alabaster"
html_title = f"cvt-casadi {release}"
html_static_path: list[str] = []
html_theme_options = {"description": "Push-belt CVT powertrain models on CasADi",
                      "page_width": "1180px", "sidebar_width": "260px"}


def _copy_notebooks() -> None:
    """Copy ``notebooks/*.ipynb`` into ``docs/notebooks/`` (Sphinx reads only its source dir)."""
    target = DOCS / "notebooks"
    if target.exists():
        shutil.rmtree(target)
    target.mkdir()
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        shutil.copy2(path, target / path.name)


_copy_notebooks()
signal_table.write(DOCS / "_generated" / "signals.md")
