"""The README's generated tables: the project's layout (each package and module, its job, the first
sentence of its docstring, and its size), the reward terms and the info entries (from the core's
declaration). ``--write`` puts each into the README between its markers; without it, they are printed.

    python docs/_scripts/readme_tables.py [--write]
"""

from __future__ import annotations

import argparse
import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("arm_nav_env", "arm_nav_env/core", "arm_nav_harness", "baselines", "train", "app")


def markers(name: str) -> tuple[str, str]:
    """The README's start and end markers of the table ``name``."""
    return f"<!-- {name}:start (docs/_scripts/readme_tables.py --write) -->", f"<!-- {name}:end -->"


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


def layout_table() -> str:
    """The Markdown table of :func:`rows`."""
    lines = ["| module | job | lines |", "|---|---|---|"]
    lines += [f"| {module} | {what} | {size} |" for module, what, size in rows()]
    return "\n".join(lines)


def tables() -> dict[str, str]:
    """Every generated table of the README, by marker name."""
    from arm_nav_env.core import tables as core_tables

    return {"layout": layout_table(), "rewards": core_tables.reward_table(), "info": core_tables.info_table()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--write", action="store_true", help="replace the README's generated tables")
    generated = tables()
    if not parser.parse_args().write:
        print("\n\n".join(generated.values()))
        return
    readme = ROOT / "README.md"
    text = readme.read_text(encoding="utf-8")
    for name, table in generated.items():
        start, end = markers(name)
        before, rest = text.split(start)
        text = f"{before}{start}\n{table}\n{end}{rest.split(end)[1]}"
    readme.write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
