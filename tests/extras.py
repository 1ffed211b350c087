"""Skip what needs an extra that is not installed, naming the extra (:mod:`arm_nav_env.extras` reads the
extras from the installed package's metadata, so they are pyproject.toml's and nothing here lists them)."""

from __future__ import annotations

import os

import pytest

from arm_nav_env.extras import needs_message


def needs(*extras: str) -> None:
    """Skip the calling test (or module, at its top level) unless every one of ``extras`` is installed."""
    for extra in extras:
        message = needs_message(extra, "this test")
        if message is not None:
            pytest.skip(message, allow_module_level=True)


def examples(count: int) -> int:
    """``count`` hypothesis examples for a test that sets its own; a twentieth (at least 10) when the kernels
    run as Python (``NUMBA_DISABLE_JIT=1``, mutation testing), where each example costs ~100x more."""
    return max(10, count // 20) if os.environ.get("NUMBA_DISABLE_JIT") == "1" else count
