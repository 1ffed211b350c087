"""The documented commands work from a folder holding a user's own ``train.py``, ``app.py`` and
``baselines.py``: the console script never puts the working folder on ``sys.path``, as ``python -m`` does."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

MARKER = "the user's own file was imported"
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
    for name in ("train", "app", "baselines"):
        (tmp_path / f"{name}.py").write_text(f"raise SystemExit({MARKER!r})\n", encoding="utf-8")
    return tmp_path


def test_the_fixture_does_shadow_python_dash_m(crowded_folder):
    result = subprocess.run(
        [sys.executable, "-m", "train.ppo", "--help"], capture_output=True, text=True, cwd=crowded_folder
    )
    assert result.returncode != 0 and MARKER in result.stderr  # python -m imports the user's train.py


@pytest.mark.parametrize("name", COMMANDS)
def test_each_documented_command_runs_beside_a_users_own_train_app_and_baselines(crowded_folder, name):
    script = shutil.which("arm-nav", path=str(Path(sys.executable).parent))
    assert script is not None, "the arm-nav console script is installed beside this interpreter"
    result = subprocess.run(
        [script, *COMMANDS[name]], capture_output=True, text=True, cwd=crowded_folder, timeout=600
    )
    output = result.stdout + result.stderr
    assert MARKER not in output
    # Works, or names in one line the extra it needs (an install without it, as in .ci/install-kinds).
    assert result.returncode == 0 or "extra (" in result.stderr, output[-2000:]
    if result.returncode == 0 and "--help" in COMMANDS[name]:
        assert result.stdout.startswith(f"usage: arm-nav {name}")
