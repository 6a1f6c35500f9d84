"""Sphinx configuration for the moldfiber user documentation.

Build: ``python -m sphinx -W --keep-going -b html docs docs/_build/html``.
At build time this file generates ``docs/_generated/`` (gitignored):

* the case-file reference from the configuration dataclasses (``_ext/casefile.py``);
* the validation tables and figures (``validation/generate.py``), only when they are
  missing or ``MOLDFIBER_DOCS_VALIDATION=1`` (it runs the solvers: a few minutes).

The modules of the API reference are listed in ``api_modules.txt`` (one per line).
"""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(DOCS / "_ext"))  # the local extension (casefile); the package itself must be importable

project = "moldfiber"
author = "the moldfiber developers"
copyright = "moldfiber developers, MIT license"
try:
    from importlib.metadata import version as _version

    release = _version("moldfiber")
except Exception:
    release = "0.1.0"

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
    "casefile",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "_generated/validation/*.md", "README.md", "validation/*.py"]
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# --- API reference from docstrings ---------------------------------------------------------
# numpydoc validation off and no class-member tables; every other warning, docstrings included,
# fails the -W build.
numpydoc_validation_checks = set()
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
# every key of every case-file table must carry a `#:` field doc (name, unit): a missing one fails the build
casefile_strict = True
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_member_order = "bysource"
autodoc_typehints = "none"
autodoc_mock_imports = []
autosummary_generate = False
suppress_warnings = [
    "autodoc",            # a module that fails to import (reported by _api_page below)
    "autodoc.import_object",
]
nitpicky = False


def _api_page():
    """docs/_generated/api.rst: one automodule per line of api_modules.txt."""
    mods = [m.strip() for m in (DOCS / "api_modules.txt").read_text().splitlines()
            if m.strip() and not m.lstrip().startswith("#")]
    lines = ["API reference", "=============", "",
             "Generated from the docstrings of the modules listed in ``docs/api_modules.txt``.", "",
             ".. contents:: Modules", "   :local:", "   :depth: 1", ""]
    for m in mods:
        # The top-level package documents its public API (re-exported names, listed in __all__);
        # every other module documents only what it defines, so each object appears once.
        opts = [] if m == "moldfiber" else ["   :ignore-module-all:"]
        lines += [m, "-" * len(m), "", f".. automodule:: {m}", *opts, ""]
    for m in mods:
        try:
            ok = importlib.util.find_spec(m) is not None
        except ImportError:
            ok = False
        if not ok:
            print(f"conf.py: API module {m} (docs/api_modules.txt) is not importable", file=sys.stderr)
    out = DOCS / "_generated" / "api.rst"
    out.parent.mkdir(exist_ok=True)
    text = "\n".join(lines) + "\n"
    if not out.exists() or out.read_text() != text:
        out.write_text(text)


def _validation():
    """Run validation/generate.py when its outputs are missing or MOLDFIBER_DOCS_VALIDATION=1."""
    marker = DOCS / "_generated" / "validation" / "index.md"
    if marker.exists() and os.environ.get("MOLDFIBER_DOCS_VALIDATION", "") in ("", "0"):
        return
    subprocess.run([sys.executable, str(DOCS / "validation" / "generate.py"), "--strict"], check=True, cwd=ROOT)


_api_page()
_validation()

# --- HTML ------------------------------------------------------------------------------------
html_theme = "alabaster"
html_static_path = ["_static"]
html_title = "moldfiber"
html_theme_options = {"description": "Fiber orientation in injection-molded short-fiber thermoplastics",
                      "fixed_sidebar": True}
