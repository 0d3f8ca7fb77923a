"""Sphinx configuration of the overactuated documentation.

Build (from the repository root, after ``pip install '.[docs]'``)::

    python -m sphinx -W -b html docs docs/_build/html

The build needs no network: intersphinx is not used and nothing is downloaded.
Three parts of the site are written at build time into the source tree (and are
git-ignored):

* ``api/<module>.rst``: one page per public module of the package, found on disk
  (``docs/_ext/public_api.py``), each an autosummary of the module's public names;
* ``auto_examples/``: the sphinx-gallery pages of ``examples/plot_*.py``, executed
  (``OVERACTUATED_QUICK=1`` in the environment runs their quick mode);
* ``reproduce/_generated/``: the reproduction report. By default the build runs
  ``overactuated reproduce all --quick`` (about 10 s of CPU); with
  ``OVERACTUATED_DOCS_REPORT=DIR`` it renders the report of a full run in ``DIR``
  (the main job's ``report/``) instead.
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
if (ROOT / "overactuated").is_dir():
    sys.path.insert(0, str(ROOT))  # document the source tree, as the tests test it
sys.path.insert(0, str(DOCS / "_ext"))
os.environ.setdefault("MPLBACKEND", "Agg")

from public_api import api_modules  # noqa: E402

import overactuated  # noqa: E402

project = "overactuated"
author = "the overactuated developers"
copyright = "2026, the overactuated developers"
release = version = overactuated.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "reproduce/_generated", "auto_examples/*.ipynb", "auto_examples/*.py",
                    "auto_examples/*.zip", "auto_examples/*.json", "auto_examples/*.md5"]
templates_path = ["_templates"]
# the README's Results section starts at level 3 under the benchmarks page's title
suppress_warnings = ["myst.header"]
myst_heading_anchors = 3

# -- API reference -----------------------------------------------------------------
autosummary_generate = True
autosummary_imported_members = True
autodoc_default_options = {"members": False}
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks = set()  # tests/test_docstrings.py checks the docstrings


def write_api_pages() -> None:
    """One page per public module, each an autosummary of its public names."""
    out = DOCS / "api"
    for stale in out.glob("*.rst"):
        if stale.name != "index.rst":
            stale.unlink()
    # autosummary rewrites the stubs; old ones of renamed or moved names would be orphans
    shutil.rmtree(out / "generated", ignore_errors=True)
    for mod in api_modules():
        title = f"``{mod.name}``"
        lines = [title, "=" * len(title), "", f".. automodule:: {mod.name}", "   :no-members:", "",
                 f".. currentmodule:: {mod.name}", ""]
        if mod.names:
            lines += [".. autosummary::", "   :toctree: generated", "   :nosignatures:", ""]
            lines += [f"   {name}" for name in mod.names]
        (out / f"{mod.short}.rst").write_text("\n".join(lines) + "\n")


write_api_pages()

# -- reproduction report -----------------------------------------------------------


def write_report() -> None:
    """The report rendered on the reproduction page: a given full run, or a quick run now."""
    target = DOCS / "reproduce" / "_generated"
    if target.exists():
        shutil.rmtree(target)
    given = os.environ.get("OVERACTUATED_DOCS_REPORT")
    if given:
        source = Path(given)
        if not (source / "report.md").is_file():
            raise RuntimeError(f"OVERACTUATED_DOCS_REPORT={given!r} holds no report.md")
        # the chunk files of resumable studies are data, not part of the page
        shutil.copytree(source, target / "report", ignore=shutil.ignore_patterns("chunks"))
        origin = f"the run in ``{source}`` (``OVERACTUATED_DOCS_REPORT``)"
    else:
        from overactuated.studies import run_studies

        run_studies(["all"], target / "report", quick=True, echo=lambda *a, **k: None, progress=False)
        for chunks in (target / "report").glob("*/chunks"):  # data of resumable studies
            shutil.rmtree(chunks)
        origin = "``overactuated reproduce all --quick``, run by this build (reduced sizes)"
    (target / "origin.md").write_text(f"The report below is from {origin}.\n")


write_report()

# -- gallery -----------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "ignore_pattern": r"__init__\.py",
    "download_all_examples": False,
    "remove_config_comments": True,
    "reset_modules": ("matplotlib",),
    "show_memory": False,
    "min_reported_time": 0,
    "backreferences_dir": None,
    "matplotlib_animations": False,
}

# -- HTML --------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"overactuated {version}"
html_theme_options = {
    "navigation_with_keys": False,
    "header_links_before_dropdown": 7,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
html_show_sourcelink = False
html_static_path = []
