"""Sphinx configuration of taichi-slider's site (build: see docs/README.md).

The site is built from the repository as it is: the explanation pages are the
docs/*.md files themselves, the API reference comes from the docstrings, the scene
field table from ``taichi_slider.model.fields.FIELDS`` (docs/_ext/scene_fields.py),
and the gallery is examples/*.ipynb, executed during the build (myst-nb).
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
# The package documented is this tree's, not whichever one is installed.
sys.path[:0] = [str(ROOT), str(DOCS / "_ext")]
# The notebooks' kernels run in a temporary folder: give them this tree's package too.
os.environ["PYTHONPATH"] = os.pathsep.join(
    p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p
)

import taichi_slider  # noqa: E402

project = "taichi-slider"
author = "The taichi-slider developers"
copyright = "The taichi-slider developers"
release = version = taichi_slider.__version__

extensions = [
    "myst_nb",  # Markdown pages (MyST) and the notebooks, executed
    "sphinx.ext.autodoc",
    "numpydoc",  # the docstrings are numpydoc's sections
    "sphinx.ext.mathjax",
    "scene_fields",  # docs/_ext: the scene field table, rendered from FIELDS
]

# docs/README.md says how to build; it is not a page of the site. BENCHMARKS.md and
# the others are pages as they are.
exclude_patterns = ["_build", "README.md", "**.ipynb_checkpoints"]
source_suffix = {".md": "myst-nb", ".ipynb": "myst-nb"}

# The explanations link their sections by their GitHub anchors (#equations-of-motion).
myst_heading_anchors = 4
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]

# The gallery: every notebook runs from top to bottom; an error fails the build.
nb_execution_mode = "cache"  # a warm build reruns only the notebooks that changed
nb_execution_timeout = 300
# Raised, not warned: a warm build then fails again (a warning of a notebook already
# read would not be repeated), and the cell's traceback is printed either way.
nb_execution_raise_on_error = True
nb_execution_in_temp = True  # what a notebook writes (out/sweep-example) stays out
nb_execution_show_tb = True
nb_merge_streams = True

autodoc_default_options = {"members": False}
autodoc_typehints = "none"  # numpydoc's Parameters give the types
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

html_theme = "pydata_sphinx_theme"
html_title = f"taichi-slider {release}"
html_theme_options = {
    "navigation_depth": 2,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
}
html_static_path: list[str] = []
suppress_warnings = ["mystnb.unknown_mime_type"]


def _copy_gallery(app) -> None:
    """examples/*.ipynb into docs/site/examples/ (ignored by git), unchanged files
    left alone so that a warm build neither rereads nor reruns them."""
    target = DOCS / "site" / "examples"
    target.mkdir(parents=True, exist_ok=True)
    sources = sorted((ROOT / "examples").glob("*.ipynb"))
    names = {p.name for p in sources}
    for old in target.glob("*.ipynb"):
        if old.name not in names:
            old.unlink()
    for src in sources:
        dst = target / src.name
        if not dst.exists() or dst.read_bytes() != src.read_bytes():
            shutil.copy2(src, dst)


def setup(app):
    app.connect("builder-inited", _copy_gallery)
