"""Skip what needs an extra that is not installed, naming the extra (the extras are pyproject.toml's).

``needs("train")`` at the top of a test (or of a module) skips it with "needs the 'train' extra (pip install
-e '.[train]'): stable-baselines3 is not installed" where a distribution of that extra is missing; the
extras and their distributions are read from the installed package's own metadata, so they are those of
``pyproject.toml`` and nothing here lists them again.
"""

from __future__ import annotations

import importlib.metadata
import re
from functools import cache

import pytest

PACKAGE = "arm-nav-env"


@cache
def extra_requirements() -> dict[str, tuple[str, ...]]:
    """Each extra's distribution names, from the installed package's metadata (``all`` spelt out)."""
    found: dict[str, list[str]] = {}
    for requirement in importlib.metadata.requires(PACKAGE) or ():
        marker = re.search(r"""extra\s*==\s*["']([\w-]+)["']""", requirement)
        if marker is None:
            continue
        name = re.match(r"[A-Za-z0-9._-]+", requirement).group(0)
        nested = re.match(rf"{re.escape(PACKAGE)}\[([^\]]+)\]", requirement)
        if nested:  # `all = ["arm-nav-env[render,video,...]"]`
            found.setdefault(marker.group(1), []).extend(
                f"[{extra.strip()}]" for extra in nested.group(1).split(",")
            )
        else:
            found.setdefault(marker.group(1), []).append(name)
    return {extra: tuple(names) for extra, names in found.items()}


def missing(extra: str) -> str | None:
    """The first distribution of ``extra`` that is not installed, or None."""
    requirements = extra_requirements()
    if extra not in requirements:
        raise ValueError(f"{PACKAGE} has no extra {extra!r}; it has {sorted(requirements)}")
    for name in requirements[extra]:
        if name.startswith("["):
            inner = missing(name[1:-1])
            if inner:
                return inner
            continue
        try:
            importlib.metadata.distribution(name)
        except importlib.metadata.PackageNotFoundError:
            return name
    return None


def needs(*extras: str) -> None:
    """Skip the calling test (or module, at its top level) unless every one of ``extras`` is installed."""
    for extra in extras:
        name = missing(extra)
        if name is not None:
            pytest.skip(
                f"needs the '{extra}' extra (pip install -e '.[{extra}]'): {name} is not installed",
                allow_module_level=True,
            )
