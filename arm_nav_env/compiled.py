"""Where numba keeps the compiled kernels, so that ``cache=True`` works on any installation.

numba writes its cache next to the source (``__pycache__``), else under
``NUMBA_CACHE_DIR``, else in the user's cache folder; where none is writable
(a read-only site-packages and home, as in some containers) decorating a
``cache=True`` function fails. Imported before any kernel is defined, this
module then points numba at a folder in the system's temporary directory.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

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
