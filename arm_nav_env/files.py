"""Writing results safely: atomic replaces, and no overwriting unless asked."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path


class OutputExistsError(FileExistsError):
    """Raised instead of overwriting a user's file or folder without ``force``."""


def check_writable(path: str | os.PathLike[str], force: bool) -> Path:
    """Refuse an existing ``path`` unless ``force``; create its parent folder."""
    path = Path(path)
    if path.exists() and not force:
        raise OutputExistsError(f"{path} already exists; pass --force (force=True) to overwrite it")
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def write_atomically(
    path: str | os.PathLike[str], write: Callable[[Path], None], force: bool = False
) -> Path:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, then move it into place.

    A crash leaves either the old file or the new one, never half of one. The
    temporary file keeps ``path``'s suffix so writers that pick a format from it
    (matplotlib, imageio) work.
    """
    path = check_writable(path, force)
    handle, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}-", suffix=path.suffix)
    os.close(handle)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text(path: str | os.PathLike[str], text: str, force: bool = False) -> Path:
    """Write ``text`` to ``path`` atomically."""
    return write_atomically(path, lambda tmp: tmp.write_text(text, encoding="utf-8"), force)


def prepare_output_dir(path: str | os.PathLike[str], force: bool) -> Path:
    """Create an output folder; refuse a non-empty existing one unless ``force``."""
    path = Path(path)
    if path.exists() and any(path.iterdir()) and not force:
        raise OutputExistsError(
            f"output folder {path} already exists and is not empty; pass --force to reuse it"
        )
    path.mkdir(parents=True, exist_ok=True)
    return path
