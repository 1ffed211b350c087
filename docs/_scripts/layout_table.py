"""The project's layout as a Markdown table: each package and module, its job (the first sentence of its
docstring) and its size; ``--write`` puts it into the README between its layout markers.

    python docs/_scripts/layout_table.py [--write]
"""

from __future__ import annotations

import argparse
import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("arm_nav_env", "arm_nav_env/core", "arm_nav_harness", "baselines", "train", "app")
START, END = "<!-- layout:start (docs/_scripts/layout_table.py --write) -->", "<!-- layout:end -->"


def job(path: Path) -> str:
    """The first sentence of a module's docstring, on one line (RST markup as Markdown)."""
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
    text = " ".join(doc.split("\n\n")[0].split()).replace("``", "`")
    text = re.sub(r":\w+:`~?\.?([^`]+)`", r"`\1`", text)
    return text.replace("|", "\\|")


def rows() -> list[tuple[str, str, str]]:
    """``(module, job, lines)`` per package (its ``__init__``) and module, in the layers' order."""
    found = []
    for package in PACKAGES:
        folder = ROOT / package
        for path in [
            folder / "__init__.py",
            *sorted(p for p in folder.glob("*.py") if p.name != "__init__.py"),
        ]:
            name = f"{package}/" if path.name == "__init__.py" else f"{package}/{path.name}"
            lines = len(path.read_text(encoding="utf-8").splitlines())
            found.append((f"`{name}`", job(path), str(lines)))
    return found


def table() -> str:
    """The Markdown table of :func:`rows`."""
    lines = ["| module | job | lines |", "|---|---|---|"]
    lines += [f"| {module} | {what} | {size} |" for module, what, size in rows()]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--write", action="store_true", help="replace the README's layout table")
    if not parser.parse_args().write:
        print(table())
        return
    readme = ROOT / "README.md"
    text = readme.read_text(encoding="utf-8")
    before, rest = text.split(START)
    after = rest.split(END)[1]
    readme.write_text(f"{before}{START}\n{table()}\n{END}{after}", encoding="utf-8")


if __name__ == "__main__":
    main()
