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
import zlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType


class OutputExistsError(FileExistsError):
    """Raised instead of overwriting a user's file or folder without ``force``."""


class OutputPathError(ValueError):
    """An output path that cannot be written, or that must not be replaced (the folder you are in, your home)."""


NAME_MAX = 255
"""Longest file name (bytes) the usual file systems take."""
_ASIDE_NAME = 120
"""Longest part of a target's name kept in the names of the lock and temporary files beside it."""


def _resolved(path: str | os.PathLike[str]) -> Path:
    """``path`` absolute with ``..`` collapsed, a symlink followed to what it names (so the link stays);
    ``OutputPathError`` for a dangling symlink or a name no file system takes."""
    target = Path(os.path.abspath(path))
    if any(len(part.encode()) > NAME_MAX for part in target.parts):
        raise OutputPathError(f"{path}: a name in it is longer than {NAME_MAX} bytes")
    if target.is_symlink():
        followed = Path(os.path.realpath(target))
        if not followed.exists():
            raise OutputPathError(f"{path} is a symlink to {os.readlink(target)}, which does not exist")
        target = followed
    return target


def _probe(folder: Path, path: str | os.PathLike[str]) -> None:
    """``OutputPathError`` unless a file can really be made in ``folder`` (``os.access`` says yes to root
    everywhere, /proc included)."""
    try:
        handle, name = tempfile.mkstemp(dir=folder, prefix=".arm-nav-probe-")
        os.close(handle)
        os.unlink(name)
    except OSError as error:
        raise OutputPathError(f"cannot write {path}: {folder}: {error.strerror or error}") from None


def _nearest_existing(target: Path) -> Path:
    existing = target.parent
    while not existing.exists():  # the folder that the missing ones would be made in
        existing = existing.parent
    return existing


def _aside(target: Path, kind: str) -> str:
    """The name of a ``kind`` file beside ``target`` (lock, building, old), short enough for any name."""
    name = target.name
    if len(name.encode()) > _ASIDE_NAME:
        name = f"{name[:40]}-{zlib.crc32(name.encode()):08x}"
    return f".{name}.{kind}"


def check_writable(path: str | os.PathLike[str], force: bool) -> Path:
    """Refuse an existing ``path`` unless ``force``, and one that cannot be written (a dangling symlink too);
    create its parent folder. Returns the path to write: a symlink's target, so the link stays."""
    target = _resolved(path)
    if target.exists() and not force:
        raise OutputExistsError(f"{path} already exists; pass --force (force=True) to overwrite it")
    if target.is_dir():
        raise OutputPathError(f"{path} is a folder, not a file")
    existing = _nearest_existing(target)
    if not existing.is_dir():
        raise OutputPathError(f"cannot write {path}: {existing} is not a folder")
    _probe(existing, path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputPathError(f"cannot write {path}: {error.strerror or error}") from None
    return target


def write_atomically(
    path: str | os.PathLike[str], write: Callable[[Path], None], force: bool = False
) -> Path:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, then move it into place.

    A crash leaves either the old file or the new one, never half of one. The
    temporary file keeps ``path``'s suffix so writers that pick a format from it
    (matplotlib, imageio) work.
    """
    path = check_writable(path, force)
    try:
        handle, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=_aside(path, ""), suffix=path.suffix)
    except OSError as error:
        raise OutputPathError(f"cannot write {path}: {error.strerror or error}") from None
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

    def note(self, signum: int, frame: FrameType | None) -> None:
        self.received = signum

    @contextmanager
    def deferred(self) -> Iterator[None]:
        """From here until :meth:`restore`, SIGINT and SIGTERM are only noted (Python runs handlers in the main
        thread between bytecodes, whichever thread the signal arrived in, so this holds where blocking the
        main thread's signal mask would not)."""
        if self.active:
            for signum in self.SIGNALS:
                signal.signal(signum, self.note)
        yield

    def restore(self) -> None:
        for signum, handler in self.previous.items():
            signal.signal(signum, handler)


def _protected(target: Path) -> str | None:
    """What ``target`` is, if replacing it would take a folder a user lives in: the working folder, the
    home folder, the root, or a folder holding one of them."""
    for folder, what in (
        (Path.cwd().resolve(), "the folder you are in"),
        (Path.home().resolve(), "your home folder"),
    ):
        if target == folder or target in folder.parents:
            return what if target == folder else f"a folder holding {what}"
    return "the file system's root" if target == Path(target.anchor) else None


def check_output_folder(path: str | os.PathLike[str], force: bool) -> Path:
    """``path`` made absolute (``..`` collapsed, a symlink followed), or ``OutputExistsError`` if it is a
    non-empty folder without ``force``, or ``OutputPathError`` if it is a file, the folder you are in, your
    home (or holds one), a dangling symlink, or cannot be made where it would be made."""
    target = _resolved(path)
    if target.exists() and not target.is_dir():
        raise OutputPathError(f"{path} is a file, not a folder")
    protected = _protected(target)
    if protected:
        raise OutputPathError(f"refusing to write the output folder {path}: it is {protected}")
    if target.is_dir() and any(target.iterdir()) and not force:
        raise OutputExistsError(
            f"output folder {path} already exists and is not empty; pass --force to replace it"
        )
    existing = _nearest_existing(target)
    if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
        raise OutputPathError(f"cannot write {path}: {existing} is not a writable folder")
    _probe(existing, path)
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
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputPathError(f"cannot write {path}: {error.strerror or error}") from None
    lock = parent / _aside(target, "lock")
    _take_lock(lock, target)
    interrupts = _Interrupts()
    building = Path(tempfile.mkdtemp(dir=parent, prefix=_aside(target, "building-")))
    try:
        try:
            yield building
        except Exception:
            # A library that a signal's SystemExit interrupted may raise an error of its own instead (matplotlib
            # has said "Invalid affine transformation matrix"): the signal is the cause, and its exit status too.
            interrupts.check()
            raise
        interrupts.check()
        os.chmod(building, 0o777 & ~_umask())  # mkdtemp makes 0700; give the folder the usual mode
        # From here the results are complete: a signal can no longer cancel them, so one that arrives
        # during the swap is noted and the swap and its clean-up finish.
        with interrupts.deferred():
            if target.exists():
                retired = Path(tempfile.mkdtemp(dir=parent, prefix=_aside(target, "old-")))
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
