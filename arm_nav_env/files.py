"""Writing results safely: atomic files, output folders built aside, and no overwriting unless asked.

:func:`output_folder` checks the target, takes a lock beside it, and yields a
temporary folder beside it to build the results in; only when the build
finishes does the complete folder replace the target. An exception,
``SIGINT`` or ``SIGTERM`` before that leaves the previous results untouched and
removes the temporary folder and the lock.
"""

from __future__ import annotations

import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType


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
    """Create an output folder that is written into as a run goes (:func:`check_output_folder`'s rules)."""
    path = check_output_folder(path, force)
    path.mkdir(parents=True, exist_ok=True)
    return path


class OutputBusyError(RuntimeError):
    """Another run is writing the same output folder."""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _take_lock(lock: Path, target: Path) -> None:
    for _ in range(2):
        try:
            handle = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                holder = int(lock.read_text(encoding="utf-8").strip() or "0")
            except (OSError, ValueError):
                holder = 0
            if holder and _pid_alive(holder):
                raise OutputBusyError(
                    f"another arm-nav run (pid {holder}) is writing {target}; wait for it or choose another --out"
                ) from None
            lock.unlink(missing_ok=True)  # left by a run that was killed hard: take it over
            continue
        with os.fdopen(handle, "w", encoding="utf-8") as file:
            file.write(str(os.getpid()))
        return
    raise OutputBusyError(f"could not lock {target} (lock file {lock})")


class _Interrupts:
    """SIGINT and SIGTERM during a build: raise at once, and remember it in case a library swallows the exception."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.received: int | None = None
        self.active = threading.current_thread() is threading.main_thread()  # only it may set handlers
        self.previous = {}
        if self.active:
            self.previous = {signum: signal.signal(signum, self.handle) for signum in self.SIGNALS}

    def handle(self, signum: int, frame: FrameType | None) -> None:
        self.received = signum
        raise SystemExit(128 + signum)  # unwinds like an exception, so the cleanup runs

    def check(self) -> None:
        """Refuse to finish a build during which a signal arrived."""
        if self.received is not None:
            raise SystemExit(128 + self.received)

    @contextmanager
    def deferred(self) -> Iterator[None]:
        """Hold SIGINT and SIGTERM back while the block runs; they arrive after it."""
        if not self.active:
            yield
            return
        signal.pthread_sigmask(signal.SIG_BLOCK, self.SIGNALS)
        try:
            yield
        finally:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, self.SIGNALS)

    def restore(self) -> None:
        for signum, handler in self.previous.items():
            signal.signal(signum, handler)


def check_output_folder(path: str | os.PathLike[str], force: bool) -> Path:
    """``path`` made absolute, or ``OutputExistsError`` if it is a file, a non-empty folder without
    ``force``, or cannot be made (its nearest existing folder is not writable)."""
    target = Path(path).absolute()
    if target.exists() and not target.is_dir():
        raise OutputExistsError(f"{path} is a file, not a folder")
    if target.is_dir() and any(target.iterdir()) and not force:
        raise OutputExistsError(
            f"output folder {path} already exists and is not empty; pass --force to replace it"
        )
    existing = target.parent
    while not existing.exists():  # the folder that the missing ones would be made in
        existing = existing.parent
    if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
        raise OutputExistsError(f"cannot write {path}: {existing} is not a writable folder")
    return target


@contextmanager
def output_folder(path: str | os.PathLike[str], force: bool) -> Iterator[Path]:
    """Yield a fresh temporary folder to build ``path`` in; move it into place when the block ends.

    Refuses (``OutputExistsError``) an existing non-empty ``path`` unless
    ``force`` (which then replaces its whole contents), a ``path`` that is a
    file, and (``OutputBusyError``) a ``path`` that another run is writing.
    Everything is checked before the block runs, so a refused run has
    created nothing but the parent folder.
    """
    target = check_output_folder(path, force)
    parent = target.parent
    parent.mkdir(parents=True, exist_ok=True)
    lock = parent / f".{target.name}.lock"
    _take_lock(lock, target)
    interrupts = _Interrupts()
    building = Path(tempfile.mkdtemp(dir=parent, prefix=f".{target.name}.building-"))
    try:
        yield building
        interrupts.check()
        os.chmod(building, 0o777 & ~_umask())  # mkdtemp makes 0700; give the folder the usual mode
        with interrupts.deferred():  # the two renames are not split by a signal
            if target.exists():
                retired = Path(tempfile.mkdtemp(dir=parent, prefix=f".{target.name}.old-"))
                os.replace(target, retired / target.name)
                os.replace(building, target)
            else:
                retired = None
                os.replace(building, target)
        if retired is not None:
            shutil.rmtree(retired, ignore_errors=True)
    finally:
        shutil.rmtree(building, ignore_errors=True)
        interrupts.restore()
        lock.unlink(missing_ok=True)
