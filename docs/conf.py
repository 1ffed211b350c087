"""Sphinx configuration of the docs site: MyST pages beside the code, the API from its docstrings,
tutorials as sphinx-gallery scripts that every build executes.

    pip install -e ".[all]" && sphinx-build -W --keep-going -b html docs docs/_build/html

(the ``docs`` extra builds the pages; the tutorials also need ``train``.)
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # the tutorials render frames on a headless machine

project = "arm-nav-env"
author = "the arm-nav-env developers"
copyright = "2026, the arm-nav-env developers"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "sphinx_copybutton",
    "sphinx_gallery.gen_gallery",
]
myst_enable_extensions = ["colon_fence"]  # math as Unicode text: no MathJax download needed
myst_heading_anchors = 3
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = [
    "_build",
    "_scripts",
    "snippets",
    "tutorials",  # sphinx-gallery writes their pages into _tutorials/
    "reproduction",
    # result folders (those with a results.json): their table.md is written by `arm-nav compare`; the pages
    # include what they show
    *sorted(folder.name for folder in Path(__file__).parent.iterdir() if (folder / "results.json").is_file()),
]
html_theme = "furo"
html_title = "arm-nav-env"
html_static_path: list[str] = []
default_role = "literal"  # `x` in a docstring is code, as it is in Markdown

autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "show-inheritance": False}
napoleon_google_docstring = True
napoleon_numpy_docstring = False

sphinx_gallery_conf = {
    "examples_dirs": "tutorials",
    "gallery_dirs": "_tutorials",
    "filename_pattern": r"/\d+_",  # execute every tutorial
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "matplotlib_animations": False,
    "image_scrapers": ("matplotlib",),
    "reset_modules": ("matplotlib",),
    "min_reported_time": 1,
    "within_subsection_order": "FileNameSortKey",  # in their numbered order
}

_TABLE_ROW = re.compile(r"^\s*\|.*\|\s*$")


def markdown_tables_as_rst(lines: list[str]) -> list[str]:
    """The docstrings' Markdown tables (generated from the core's declaration) as RST list-tables."""
    out: list[str] = []
    index = 0
    while index < len(lines):
        if not (
            _TABLE_ROW.match(lines[index])
            and index + 1 < len(lines)
            and set(lines[index + 1].strip()) <= set("|-: ")
        ):
            out.append(lines[index])
            index += 1
            continue
        indent = lines[index][: len(lines[index]) - len(lines[index].lstrip())]
        rows = []
        while index < len(lines) and _TABLE_ROW.match(lines[index]):
            if not set(lines[index].strip()) <= set("|-: "):
                cells = re.split(r"(?<!\\)\|", lines[index].strip()[1:-1])
                rows.append([cell.strip().replace("\\|", "|") for cell in cells])
            index += 1
        out += [f"{indent}.. list-table::", f"{indent}   :header-rows: 1", ""]
        for row in rows:
            out += [f"{indent}   * - {row[0] or ' '}"] + [f"{indent}     - {cell or ' '}" for cell in row[1:]]
        out.append("")
    return out


def _docstring_tables(app, what, name, obj, options, lines: list[str]) -> None:
    if lines and lines[0].startswith("## "):  # a Gymnasium-style Markdown env docstring: its own page
        lines[:] = ["The whole reference of this env, from this docstring, is the :doc:`/env` page.", ""]
        return
    lines[:] = markdown_tables_as_rst(lines)


def setup(app) -> None:
    app.connect("autodoc-process-docstring", _docstring_tables)
