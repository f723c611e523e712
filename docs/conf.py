"""Sphinx configuration of the pvf_gym documentation site (furo, MyST Markdown, autodoc).

Two pages are written from the code at build time by the local extension ``pvf_docs``
(``docs/_ext/pvf_docs.py``): the environment's specification, from the class docstring of
``CupboardEnv``, and the CLI reference, from the ``pvf`` argparse parsers. So neither can
drift from what the code does.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))
sys.path.insert(0, str(DOCS.parent))
# Importing the env modules must not need a display.
os.environ.setdefault("MUJOCO_GL", "egl")

import pvf_gym  # noqa: E402

project = "pvf_gym"
author = "the pvf_gym authors"
copyright = "the pvf_gym authors, MIT License"
release = pvf_gym.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    # MathJax 3 from the package into _static/mathjax: the maths renders with no network.
    "sphinx-mathjax-offline",
    "pvf_docs",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "_generated", "pilot", "**/_fragments"]
myst_enable_extensions = ["colon_fence", "dollarmath", "deflist"]
myst_heading_anchors = 3

html_theme = "furo"
html_title = f"pvf_gym {release}"
html_static_path: list[str] = []
html_extra_path: list[str] = []

# The API pages are nitpicky: every cross-reference in the docstrings must resolve, except
# the third-party types listed in pvf_docs.NITPICK_IGNORE (no intersphinx: the build stays
# offline and fast).
autodoc_default_options: dict[str, bool] = {}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_format = "short"
# The modules' own names for numpy.typing.NDArray[...] are shown as written, not expanded to
# ndarray[tuple[Any, ...], dtype[float64]]; the API index says what each one is.
autodoc_type_aliases = {
    "FloatArray": "FloatArray",
    "IntArray": "IntArray",
    "BoolArray": "BoolArray",
    "ArrayLike": "ArrayLike",
}
# The docstrings put units in parentheses ("tau (N m): ..."), which napoleon would turn into
# parameter types and cross-reference; as a plain field list they stay text.
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_param = False
napoleon_use_rtype = False
napoleon_preprocess_types = False
