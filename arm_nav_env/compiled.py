"""How the compiled kernels are cached and run: a cache folder that works on any installation, and the
serial and parallel twins of a batched kernel.

numba writes its cache next to the source (``__pycache__``), else under
``NUMBA_CACHE_DIR``, else in the user's cache folder; where none is writable
(a read-only site-packages and home, as in some containers) decorating a
``cache=True`` function fails. Imported before any kernel is defined, this
module then points numba at a folder in the system's temporary directory.
"""

from __future__ import annotations

import os
import tempfile
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba


def _writable(folder: Path) -> bool:
    try:
        os.makedirs(folder, exist_ok=True)  # the test numba itself makes
        tempfile.TemporaryFile(dir=folder).close()
    except OSError:
        return False
    return True


def cache_folder() -> str | None:
    """The folder numba should cache in when neither the source tree nor ``NUMBA_CACHE_DIR`` serves, else None."""
    if numba.config.CACHE_DIR or _writable(Path(__file__).parent / "__pycache__"):
        return None
    user = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    if _writable(Path(user) / "numba"):
        return None
    return os.path.join(
        tempfile.gettempdir(), f"arm-nav-env-numba-{os.getuid() if hasattr(os, 'getuid') else 0}"
    )


_fallback = cache_folder()
if _fallback is not None:
    numba.config.CACHE_DIR = _fallback

PARALLEL_MIN_ROWS = 256
"""Batches smaller than this run on the calling thread."""


def use_threads(rows: int) -> bool:
    """Whether a batch of ``rows`` runs on numba's threads (its parallel twin)."""
    return rows >= PARALLEL_MIN_ROWS and numba.get_num_threads() > 1


def serial_and_parallel(body: Callable[..., Any]) -> tuple[Any, Any]:
    """``body``, a loop over rows written with ``prange``, compiled twice: serial (``prange`` runs as
    ``range``, and a batch of one never starts threads) and with ``parallel=True``.

    The parallel twin is a copy of the function under the name ``<name>_parallel``, so each twin has
    its own cache entry.
    """
    if numba.config.DISABLE_JIT:  # both twins are the Python function (mutation testing runs them so)
        return body, body
    twin = types.FunctionType(
        body.__code__, body.__globals__, f"{body.__name__}_parallel", body.__defaults__, body.__closure__
    )
    twin.__qualname__ = f"{body.__qualname__}_parallel"
    twin.__doc__ = body.__doc__
    return numba.njit(cache=True)(body), numba.njit(cache=True, parallel=True)(twin)
