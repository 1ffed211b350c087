"""Markdown tables of the declaration, for the env docstrings and the docs: written from
:mod:`arm_nav_env.core.layout` and :class:`~arm_nav_env.core.params.EnvParams`, never by hand."""

from __future__ import annotations

import ast
import inspect
import itertools
from collections.abc import Sequence
from dataclasses import MISSING, fields
from functools import cache
from typing import Any

from arm_nav_env.core.layout import INFO, OBSERVATION_HEAD, OBSERVATION_SLOT, REWARD


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A Markdown table, columns padded to their widest cell (``|`` inside a cell escaped)."""
    cells = [[cell.replace("|", "\\|") for cell in row] for row in (header, *rows)]
    widths = [max(len(row[column]) for row in cells) for column in range(len(header))]
    lines = [
        "| " + " | ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)) + " |"
        for row in cells
    ]
    lines.insert(1, "|" + "|".join("-" * (width + 2) for width in widths) + "|")
    return "\n".join(lines)


def observation_rows() -> list[tuple[str, str, str, str, str]]:
    """``(Num, Observation, Min, Max, Unit)`` rows: the head's entries, then a slot's as ``19 + 7k``."""
    rows = [(str(i), f.description, f.low, f.high, f.unit) for i, f in enumerate(OBSERVATION_HEAD)]
    for offset, f in enumerate(OBSERVATION_SLOT):
        num = f"{OBSERVATION_HEAD.size + offset} + {OBSERVATION_SLOT.size}k"
        rows.append((num, f.description, f.low, f.high, f.unit))
    return rows


def observation_table() -> str:
    """The observation's entries (``L = l1 + l2``)."""
    return markdown_table(("Num", "Observation", "Min", "Max", "Unit"), observation_rows())


def reward_table() -> str:
    """The reward's terms: ``info`` key, default weight, the factor it multiplies, meaning."""
    rows = [(f"`reward_{t.name}`", f"{t.default:g}", t.factor, t.description) for t in REWARD]
    return markdown_table(("info key", "default weight", "factor", "meaning"), rows)


def info_table() -> str:
    """The float entries of ``info`` (besides the reward terms and the outcome)."""
    return markdown_table(
        ("info key", "meaning", "unit"), [(f"`{c.name}`", c.description, c.unit) for c in INFO]
    )


@cache
def field_docs(cls: type) -> dict[str, str]:
    """The attribute docstrings (the string under each field) of a dataclass, by field name."""
    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, after in itertools.pairwise(body):
        named = isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
        if named and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant):
            docs[node.target.id] = " ".join(str(after.value.value).split()).replace("``", "`")
    return docs


def _default(item: Any) -> str:
    if item.default is not MISSING:
        return f"`{item.default!r}`"
    if item.default_factory is not MISSING:
        return f"`{item.default_factory.__name__}()`"
    return "required"


def arguments_table(cls: type) -> str:
    """A dataclass's fields as constructor arguments: name, default, meaning."""
    docs = field_docs(cls)
    rows = [(f"`{item.name}`", _default(item), docs.get(item.name, "")) for item in fields(cls)]
    return markdown_table(("argument", "default", "meaning"), rows)


def fill_doc(doc: str, **tables: str) -> str:
    """``doc`` with each line ``{{name}}`` replaced by ``tables[name]``, indented as the line was."""
    lines = []
    for line in doc.splitlines():
        name = line.strip().removeprefix("{{").removesuffix("}}")
        if line.strip().startswith("{{") and name in tables:
            indent = line[: len(line) - len(line.lstrip())]
            lines.extend(indent + row if row else row for row in tables[name].splitlines())
        else:
            lines.append(line)
    return "\n".join(lines) + ("\n" if doc.endswith("\n") else "")
