"""Root pytest setup: doctests of modules whose optional extra is missing are skipped, with the reason.

``--doctest-modules`` imports every module of the package; a module that needs
an extra (``render``, ``video``, ``plot``, ``train``) raises ``ImportError``
on import when that extra is not installed. Such a module is reported as
skipped and names the extra to install; any other import error still fails.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from _pytest.doctest import DoctestModule

# Top-level module of each optional dependency -> the extra that installs it.
OPTIONAL_MODULES = {
    "pygame": "render",
    "moviepy": "video",
    "imageio": "video",
    "imageio_ffmpeg": "video",
    "matplotlib": "plot",
    "stable_baselines3": "train",
    "torch": "train",
    "tensorboard": "train",
    "yaml": "train",
    "tqdm": "train",
    "rich": "train",
    "minari": "dataset",
    "h5py": "dataset",
}


def missing_optional_module(error: BaseException) -> str | None:
    """The optional top-level module whose absence caused ``error``, if that is the cause."""
    while error is not None:
        if isinstance(error, ModuleNotFoundError) and error.name:
            top = error.name.split(".")[0]
            return top if top in OPTIONAL_MODULES else None
        error = error.__cause__ or error.__context__
    return None


class OptionalExtraDoctestModule(DoctestModule):
    """A doctest module that is skipped, not failed, when an optional extra is missing."""

    def collect(self):  # type: ignore[no-untyped-def]
        try:
            yield from super().collect()
        except Exception as error:  # ImportError, gymnasium's DependencyNotInstalled, or CollectError
            module = missing_optional_module(error)
            if module is None:
                raise
            extra = OPTIONAL_MODULES[module]
            pytest.skip(
                f"{self.path.name} needs the '{extra}' extra ({module} is not installed): pip install -e \".[{extra}]\""
            )


@pytest.hookimpl(wrapper=True)
def pytest_collect_file(file_path: Path, parent: pytest.Collector):  # type: ignore[no-untyped-def]
    collectors = yield
    return [
        OptionalExtraDoctestModule.from_parent(parent, path=file_path)
        if type(collector) is DoctestModule
        else collector
        for collector in collectors or []
    ]


SKIPS_NOT_ABOUT_EXTRAS = ("root may write anywhere", "POSIX")
"""The only skip reasons that need not name an extra (a fact of the machine, not of the install)."""
_unnamed_skips: list[str] = []


def pytest_runtest_logreport(report: pytest.TestReport | pytest.CollectReport) -> None:
    """Note every skip whose reason names no extra (of a test, or of a whole module at collection)."""
    if report.skipped and not hasattr(report, "wasxfail"):
        reason = str(report.longrepr[-1]) if isinstance(report.longrepr, tuple) else str(report.longrepr)
        reason = reason.removeprefix("Skipped: ")
        if "extra" not in reason and not reason.startswith(SKIPS_NOT_ABOUT_EXTRAS):
            _unnamed_skips.append(f"{report.nodeid}: {reason}")


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    """A suite whose skips do not all name the extra they need fails: each install kind must skip exactly
    what needs a missing extra, and say which."""
    if _unnamed_skips:
        print("\nskips that name no extra (say which extra the test needs, or why else it skips):")
        print("\n".join(f"  {line}" for line in _unnamed_skips))
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


pytest_collectreport = pytest_runtest_logreport
