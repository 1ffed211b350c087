"""The documented commands work from a folder holding a user's own ``train.py``, ``app.py`` and
``baselines.py``. ``python -m`` and a user's script put that folder first on ``sys.path``; every name the
package installs starts with ``arm_nav_``, so none of theirs is ever imported in place of ours."""

import importlib.metadata
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from arm_nav_app.cli import DELEGATED

MARKER = "the user's own file was imported"
USERS_FILES = ("train", "app", "baselines")
COMMANDS = {
    "compare": ["compare", "--family", "random", "--episodes", "2", "--policy", "lyapunov", "--policy",
                "planner", "--videos", "0", "--no-progress", "--out", "cmp"],
    "rollout": ["rollout", "--policy", "lyapunov", "--scenario", "paper-ex1"],
    "scenarios": ["scenarios", "--count", "2", "--out", "s.json"],
    "reproduce": ["reproduce", "--no-files"],
    "train": ["train", "--help"],
    "imitate": ["imitate", "--help"],
    "curve": ["curve", "--help"],
    "rllib": ["rllib", "--help"],
}  # fmt: skip


@pytest.fixture
def crowded_folder(tmp_path: Path) -> Path:
    for name in USERS_FILES:
        (tmp_path / f"{name}.py").write_text(f"raise SystemExit({MARKER!r})\n", encoding="utf-8")
    return tmp_path


def _works(result: subprocess.CompletedProcess) -> None:
    output = result.stdout + result.stderr
    assert MARKER not in output
    # Works, or names in one line the extra it needs (an install without it, as in .ci/install-kinds).
    assert result.returncode == 0 or "extra (" in result.stderr, output[-2000:]


def test_every_installed_top_level_name_is_the_projects_own():
    top_level = importlib.metadata.distribution("arm-nav-env").read_text("top_level.txt").split()
    assert sorted(top_level) == [
        "arm_nav_app", "arm_nav_baselines", "arm_nav_env", "arm_nav_harness", "arm_nav_train",
    ]  # fmt: skip


@pytest.mark.parametrize("name", USERS_FILES)
def test_the_fixture_does_shadow_python_dash_m(crowded_folder, name):
    result = subprocess.run([sys.executable, "-m", name], capture_output=True, text=True, cwd=crowded_folder)
    assert result.returncode != 0 and MARKER in result.stderr  # python -m imports the user's file first


@pytest.mark.parametrize("module", sorted(module for module, _ in DELEGATED.values()))
def test_python_dash_m_runs_each_entry_point_beside_a_users_own_files(crowded_folder, module):
    result = subprocess.run(
        [sys.executable, "-m", module, "--help"],
        capture_output=True,
        text=True,
        cwd=crowded_folder,
        timeout=600,
    )
    _works(result)
    if result.returncode == 0:
        assert result.stdout.startswith("usage: ")


def test_a_users_script_beside_their_own_files_imports_every_module_of_ours(crowded_folder):
    script = crowded_folder / "experiment.py"
    script.write_text(
        "import importlib, pkgutil\n"
        "from gymnasium.error import DependencyNotInstalled\n"
        "for top in ('arm_nav_env', 'arm_nav_harness', 'arm_nav_baselines', 'arm_nav_train', 'arm_nav_app'):\n"
        "    package = importlib.import_module(top)\n"
        "    for module in pkgutil.walk_packages(package.__path__, top + '.'):\n"
        "        try:\n"
        "            importlib.import_module(module.name)\n"
        "        except DependencyNotInstalled:  # gymnasium's word for a missing extra (pygame)\n"
        "            pass\n"
        "        except ImportError as error:  # a module of an extra that is not installed\n"
        "            if (error.name or '').startswith('arm_nav_'):\n"
        "                raise\n"
        "print('imported')\n",
        encoding="utf-8",
    )
    result = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, cwd=crowded_folder, timeout=600
    )
    assert MARKER not in result.stdout + result.stderr
    assert result.returncode == 0 and result.stdout.strip() == "imported", result.stderr[-2000:]


@pytest.mark.parametrize("name", COMMANDS)
def test_each_documented_command_runs_beside_a_users_own_train_app_and_baselines(crowded_folder, name):
    script = shutil.which("arm-nav", path=str(Path(sys.executable).parent))
    assert script is not None, "the arm-nav console script is installed beside this interpreter"
    result = subprocess.run(
        [script, *COMMANDS[name]], capture_output=True, text=True, cwd=crowded_folder, timeout=600
    )
    _works(result)
    if result.returncode == 0 and "--help" in COMMANDS[name]:
        assert result.stdout.startswith(f"usage: arm-nav {name}")
