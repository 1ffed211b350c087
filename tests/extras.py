"""Skip what needs an extra that is not installed, naming the extra (:mod:`arm_nav_env.extras` reads the
extras from the installed package's metadata, so they are pyproject.toml's and nothing here lists them)."""

from __future__ import annotations

import pytest

from arm_nav_env.extras import needs_message


def needs(*extras: str) -> None:
    """Skip the calling test (or module, at its top level) unless every one of ``extras`` is installed."""
    for extra in extras:
        message = needs_message(extra, "this test")
        if message is not None:
            pytest.skip(message, allow_module_level=True)
