"""Every command on whatever install this is: it works, or it says in one line which extra it needs.

CI runs the suite in a venv of each install kind the README offers (``.ci/install-kinds``: core + dev; core +
dev + render + plot + video; and all), so this test sees each of them; ``conftest.py`` fails a run whose
skips do not all name their extra.
"""

import os
import subprocess
import sys

import pytest

from arm_nav_env.extras import missing

COMMANDS = {
    "compare": [
        "-m",
        "arm_nav_app.cli",
        "compare",
        "--episodes",
        "2",
        "--videos",
        "1",
        "--no-progress",
        "--out",
        "cmp",
    ],
    "rollout": ["-m", "arm_nav_app.cli", "rollout"],
    "rollout --video --plot": ["-m", "arm_nav_app.cli", "rollout", "--video", "r.mp4", "--plot", "r.png"],
    "scenarios": ["-m", "arm_nav_app.cli", "scenarios", "--count", "3", "--out", "s.json"],
    "reproduce --no-files": ["-m", "arm_nav_baselines.reproduce", "--no-files"],
    "reproduce": ["-m", "arm_nav_app.cli", "reproduce", "--out", "rep"],
    "train --help": ["-m", "arm_nav_app.cli", "train", "--help"],
    "arm_nav_train.imitate --help": ["-m", "arm_nav_train.imitate", "--help"],
    "arm_nav_train.curve --help": ["-m", "arm_nav_train.curve", "--help"],
    "her --help": ["-m", "arm_nav_app.cli", "her", "--help"],
    "gate --help": ["-m", "arm_nav_app.cli", "gate", "--help"],
    "arm_nav_train.rllib_ppo --help": ["-m", "arm_nav_train.rllib_ppo", "--help"],
}
"""What a user of each install runs (recipes shortened to a smoke size)."""


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_each_command_runs_or_names_the_extra_it_needs(name, tmp_path):
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy"}
    done = subprocess.run(
        [sys.executable, *COMMANDS[name]], cwd=tmp_path, capture_output=True, text=True, timeout=600, env=env
    )
    assert "Traceback" not in done.stderr, done.stderr[-3000:]
    if done.returncode != 0:
        last = done.stderr.strip().splitlines()[-1]
        assert "extra (pip install" in last and "is not installed" in last, done.stderr[-2000:]
        assert not (set(os.listdir(tmp_path)) - {"s.json"}), os.listdir(tmp_path)  # nothing half-written


def test_compare_on_its_defaults_without_the_train_extra_leaves_the_learned_policy_out_and_says_so(tmp_path):
    if missing("train") is None:
        pytest.skip("the 'train' extra is installed here: the other install kinds of CI run this (an extra)")
    done = subprocess.run(
        [sys.executable, *COMMANDS["compare"]], cwd=tmp_path, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "left out ppo, ppo-gated, ppo+filter: they need the 'train' extra" in done.stderr
    results = (tmp_path / "cmp" / "table.md").read_text()
    assert "| lyapunov+filter |" in results and "ppo" not in results
