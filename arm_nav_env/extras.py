"""Which of the package's extras are installed, read from its own metadata (the extras of pyproject.toml).

The commands use it to run on what is installed and to name, in one line, the extra a missing part needs;
the test suite uses it to skip, naming the extra, what it cannot run.
"""

from __future__ import annotations

import importlib.metadata
import re
from functools import cache

DISTRIBUTION = "arm-nav-env"
TORCH_FIRST = ("train", "torchrl", "rllib")
"""Extras that bring torch: install its CPU build first (a bare requirement pulls a CUDA build of several GB)."""


@cache
def extra_requirements() -> dict[str, tuple[str, ...]]:
    """Each extra's distributions, from the installed package's metadata; an extra made of others (``all``)
    lists them as ``[name]``. Empty where the package is not installed (run from a bare source tree)."""
    try:
        requirements = importlib.metadata.requires(DISTRIBUTION) or []
    except importlib.metadata.PackageNotFoundError:
        return {}
    found: dict[str, list[str]] = {}
    for requirement in requirements:
        marker = re.search(r"""extra\s*==\s*["']([\w-]+)["']""", requirement)
        if marker is None:
            continue
        nested = re.match(rf"{re.escape(DISTRIBUTION)}\[([^\]]+)\]", requirement)
        names = (
            [f"[{extra.strip()}]" for extra in nested.group(1).split(",")]
            if nested
            else [re.match(r"[A-Za-z0-9._-]+", requirement).group(0)]  # type: ignore[union-attr]
        )
        found.setdefault(marker.group(1), []).extend(names)
    return {extra: tuple(names) for extra, names in found.items()}


def missing(extra: str, only: str | None = None) -> str | None:
    """The first distribution of ``extra`` (or just ``only``, one of them) that is not installed; None if all
    are (or nothing is known)."""
    for name in extra_requirements().get(extra, ()):
        if only is not None and name != only:
            continue
        if name.startswith("["):
            inner = missing(name[1:-1])
            if inner is not None:
                return inner
            continue
        try:
            importlib.metadata.distribution(name)
        except importlib.metadata.PackageNotFoundError:
            return name
    return None


def install_command(extra: str) -> str:
    """How to install ``extra`` from a clone, as the README says."""
    first = "pip install torch==2.13.0 && " if extra in TORCH_FIRST else ""
    return f"{first}pip install -e '.[{extra}]'"


def needs_message(extra: str, who: str, only: str | None = None) -> str | None:
    """``"{who} needs the 'train' extra (...): stable-baselines3 is not installed"``, or None if installed
    (``only``: check that one distribution of the extra)."""
    name = missing(extra, only)
    if name is None:
        return None
    return f"{who} needs the '{extra}' extra ({install_command(extra)}): {name} is not installed"


def require(extra: str, who: str, only: str | None = None) -> None:
    """Exit with :func:`needs_message`'s one line unless ``extra`` is installed (for the commands)."""
    message = needs_message(extra, who, only)
    if message is not None:
        raise SystemExit(message)
