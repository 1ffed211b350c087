"""Command lines built from a dataclass of options: each field a flag, its docstring the help (cleanrl style)."""

from __future__ import annotations

import argparse
import ast
import inspect
import itertools
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")


def parse_options(
    cls: type[T],
    argv: list[str] | None,
    *,
    prog: str,
    description: str,
    kinds: dict[str, Callable[[str], Any]] | None = None,
    problem: Callable[[T], str | None] | None = None,
) -> T:
    """``cls`` built from the command line; ``problem(options)`` names what is wrong, if anything.

    Booleans become ``--flag/--no-flag``, ``env_kwargs`` the repeatable ``--env-kwarg KEY=VALUE``
    (YAML values), list fields a repeatable flag; ``kinds`` gives a field's parser where its default
    does not (``None`` defaults). A bad value exits with argparse's one-line error.
    """
    docs = field_docs(cls)
    parser = argparse.ArgumentParser(prog=prog, description=description)
    defaults = cls()
    for item in fields(cls):  # type: ignore[arg-type]
        flag = "--" + item.name.replace("_", "-")
        default = getattr(defaults, item.name)
        if item.name == "env_kwargs":
            parser.add_argument(
                "--env-kwarg", dest="env_kwargs", action="append", default=[], metavar="KEY=VALUE",
                help=docs[item.name],
            )  # fmt: skip
        elif isinstance(default, bool):
            parser.add_argument(
                flag, action=argparse.BooleanOptionalAction, default=default, help=docs[item.name]
            )
        elif isinstance(default, list | tuple):
            parser.add_argument(
                flag, dest=item.name, action="append", default=None,
                help=f"{docs[item.name]} (repeatable; default: {' '.join(map(str, default))})",
            )  # fmt: skip
        else:
            kind = (kinds or {}).get(item.name, type(default))
            parser.add_argument(
                flag, type=kind, default=default, help=f"{docs[item.name]} (default: {default})"
            )
    values = vars(parser.parse_args(argv))
    if "env_kwargs" in values:
        env_kwargs = {}
        for pair in values["env_kwargs"]:
            key, sep, text = pair.partition("=")
            if not sep or not key:
                parser.error(f"--env-kwarg needs KEY=VALUE, got {pair!r}")
            env_kwargs[key] = yaml.safe_load(text)
        values["env_kwargs"] = env_kwargs
    for item in fields(cls):  # type: ignore[arg-type]
        if values.get(item.name, 0) is None and isinstance(getattr(defaults, item.name), list | tuple):
            values[item.name] = type(getattr(defaults, item.name))(getattr(defaults, item.name))
    options = cls(**values)
    message = problem(options) if problem is not None else None
    if message:
        parser.error(message)
    return options


def field_docs(cls: type) -> dict[str, str]:
    """Each field's docstring, read from the class's source."""
    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, following in itertools.pairwise(body):
        if isinstance(node, ast.AnnAssign) and isinstance(following, ast.Expr):
            text = " ".join(str(following.value.value).split()).replace("``", "")  # type: ignore[attr-defined]
            docs[node.target.id] = text  # type: ignore[union-attr]
    return docs


def output_problem(out: Path, force: bool) -> str | None:
    """The refusal of an existing, non-empty ``--out`` without ``--force`` (nothing a user wrote is lost)."""
    from arm_nav_env.files import OutputExistsError

    out = Path(out)
    if out.exists() and (not out.is_dir() or (any(out.iterdir()) and not force)):
        return str(
            OutputExistsError(f"--out {out} already exists and is not empty; pass --force to reuse it")
        )
    return None
