"""The docs: generated blocks match what generates them, every link and cited path exists, the README fits
one screen, every snippet of the integrations page prints what the page says, and the site builds with
warnings as errors, running every tutorial."""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from extras import needs

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
SNIPPETS = DOCS / "snippets"
RESULT_FOLDERS = sorted(p.parent.name for p in DOCS.glob("*/results.json"))
PAGES = [ROOT / "README.md", *sorted(DOCS.glob("*.md"))]
CITING_FILES = [
    *PAGES,
    *sorted(
        p
        for folder in (
            "arm_nav_env",
            "arm_nav_harness",
            "baselines",
            "train",
            "arm_nav_app",
            "tests",
            "benchmarks",
            "tools",
            "docs",
        )
        for p in (ROOT / folder).rglob("*.py")
        if "_build" not in p.parts and "_tutorials" not in p.parts
    ),
    ROOT / "pyproject.toml",
    *sorted((ROOT / ".ci").iterdir()),
]
CITED_PATH = re.compile(
    r"(?<![\w./-])((?:arm_nav_env|arm_nav_harness|baselines|train|app|tests|docs|benchmarks|tools|\.ci)"
    r"/[\w./-]*\w)"
)


def generator():
    spec = importlib.util.spec_from_file_location("generated", DOCS / "_scripts" / "generated.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_generated_block_is_what_its_script_writes():
    assert generator().stale() == [], "run python docs/_scripts/generated.py --write"


def test_the_generated_blocks_are_there_and_hold_the_results_json_numbers():
    script = generator()
    readme_table = script.block(ROOT / "README.md", "headline")
    # docs/compare/results.json: the shipped ppo succeeds on 495 of the 500 random scenarios, all solvable.
    assert "| random (500/500) |" in readme_table and "| 99.0 / 0.0 / 1.03× |" in readme_table
    assert script.block(DOCS / "results.md", "filter-10000").count("| 0.0 [0.0, 0.04] |") == 10


@pytest.mark.parametrize("folder", RESULT_FOLDERS)
def test_each_committed_table_md_is_written_from_its_results_json(folder):
    table = (DOCS / folder / "table.md").read_text(encoding="utf-8").strip()
    assert table == generator().outcome_table(folder).strip()


def test_the_readme_fits_one_screen():
    assert len((ROOT / "README.md").read_text(encoding="utf-8").splitlines()) <= 200


def _links(text: str) -> list[str]:
    return re.findall(r"\]\(([^)\s]+)\)", text)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_of_a_page_exists(page):
    text = page.read_text(encoding="utf-8")
    for target in _links(text):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue
        path = (page.parent / target.split("#")[0]).resolve()
        if "_tutorials" in path.parts:  # written by the build: its source is the tutorial script
            built = path.relative_to(DOCS / "_tutorials")
            path = DOCS / "tutorials" / ("README.rst" if built.stem == "index" else f"{built.stem}.py")
        assert path.exists(), f"{page.relative_to(ROOT)} links to {target}, which does not exist"


@pytest.mark.parametrize("source", CITING_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_path_a_file_cites_is_in_the_project(source):
    text = source.read_text(encoding="utf-8")
    assert "DESIGN.md" not in text or source == Path(__file__), (
        "cites a DESIGN.md the project does not contain"
    )
    for match in CITED_PATH.finditer(text):
        cited = match.group(1).split("::")[0]
        placeholder = text[match.end() : match.end() + 1] in ("<", "{", "*", "[")  # ENV_<id>, {name}.py
        if placeholder or "_build" in cited or cited.startswith("docs/_tutorials"):
            continue
        assert (ROOT / cited).exists() or any(ROOT.glob(cited + "*")), (
            f"{source.relative_to(ROOT)} cites {cited}, which is not in the project"
        )


PY_SNIPPETS = sorted(SNIPPETS.glob("*.py"))


@pytest.mark.parametrize("snippet", PY_SNIPPETS, ids=lambda p: p.name)
def test_each_python_snippet_prints_its_expected_output(snippet):
    needs("train", *(["torchrl"] if "torchrl" in snippet.name else []))
    result = subprocess.run(
        [sys.executable, str(snippet)], capture_output=True, text=True, cwd=ROOT, timeout=600
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout == snippet.with_suffix(".out").read_text(encoding="utf-8")


@pytest.mark.parametrize("snippet", sorted(SNIPPETS.glob("*.sh")), ids=lambda p: p.name)
def test_each_shell_snippet_runs_line_by_line(snippet, tmp_path):
    needs("train", "rllib" if "rllib" in snippet.name else "zoo")
    (tmp_path / "train").symlink_to(ROOT / "train")  # the snippets name the project's files as from its root
    result = subprocess.run(
        ["bash", "-e", str(snippet)], capture_output=True, text=True, cwd=tmp_path, timeout=900
    )
    assert result.returncode == 0, (result.stdout[-2000:], result.stderr[-3000:])
    written = {p.relative_to(tmp_path).parts[1] for p in (tmp_path / "runs").rglob("*") if p.is_file()}
    expected = {"rllib-snippet", "rllib-compare"} if "rllib" in snippet.name else {"zoo", "zoo-video"}
    assert expected <= written


def test_the_docs_build_with_warnings_as_errors_and_every_tutorial_runs(tmp_path):
    needs("docs", "train", "plot", "render")
    source = tmp_path / "docs"  # a copy: sphinx-gallery writes into its source folder and skips what it ran
    shutil.copytree(
        DOCS, source, ignore=shutil.ignore_patterns("_build", "_tutorials", "sg_execution_times.rst")
    )
    environment = {**os.environ, "SDL_VIDEODRIVER": "dummy", "MPLBACKEND": "Agg"}
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "sphinx",
            "-W",
            "--keep-going",
            "-q",
            "-b",
            "html",
            str(source),
            str(tmp_path / "html"),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=900,
        env=environment,
    )
    assert result.returncode == 0, result.stderr[-5000:]
    tutorials = sorted(p.stem for p in (DOCS / "tutorials").glob("[0-9]_*.py"))
    assert len(tutorials) == 4
    for name in tutorials:
        assert (tmp_path / "html" / "_tutorials" / f"{name}.html").exists()
    quickstart = (source / "_tutorials" / "1_quickstart.rst").read_text(encoding="utf-8")
    assert "success after 57.50 s, path 14.08 m" in quickstart  # what the tutorial printed when it ran
    assert (tmp_path / "html" / "env.html").read_text(encoding="utf-8").count("<table") >= 6


def test_the_env_docstring_prose_names_the_defaults_where_they_are_set():
    import arm_nav_env

    doc = arm_nav_env.TwoLinkArmObstaclesEnv.__doc__
    assert "{{" not in doc
    assert arm_nav_env.MAX_EPISODE_STEPS == 1000 and "`max_episode_steps` = 1000 steps (100 s at\n" in doc
    assert "at least 4 m apart, 1 to 4 obstacles (radius 0.4–1 m)" in doc
