"""rl-zoo3 runs the shipped model from its folder, with the normalisation it was trained with."""

import re
import subprocess
import sys

import pytest
from extras import needs

needs("zoo")

from arm_nav_app.policies import shipped_model


@pytest.mark.parametrize("name", ["ppo", "ppo-plain"])
def test_zoo_enjoy_runs_the_shipped_models_with_their_normalisation(tmp_path, name):
    from arm_nav_app.policies import SHIPPED_MODELS

    folder = shipped_model(name).parent.parent  # zoo's -f: the folder holding ppo/ENV_<id>
    command = [
        sys.executable, "-m", "rl_zoo3.enjoy", "--algo", "ppo", "--env", "TwoLinkArmObstacles-v0",
        "--gym-packages", "arm_nav_env", "-f", str(folder), "--exp-id", str(SHIPPED_MODELS[name]), "-n", "3000",
        "--no-render", "--deterministic", "--seed", "0", "--num-threads", "1",
    ]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-3000:]
    episodes = int(re.search(r"(\d+) Episodes", result.stdout).group(1))
    success = float(re.search(r"Success rate: ([\d.]+)%", result.stdout).group(1))
    # Random scenarios, a training family of both (ppo-plain: 94% in arm-nav compare; without its
    # statistics it succeeds in almost none).
    assert episodes >= 20 and success >= 80.0, result.stdout[-2000:]


def test_zoo_record_video_runs_through_train_zoo(tmp_path):
    needs("video")
    needs("render")
    folder = shipped_model().parent.parent
    command = [
        sys.executable, "-m", "arm_nav_train.zoo", "record_video", "--algo", "ppo", "--env", "TwoLinkArmObstacles-v0",
        "-f", str(folder), "--exp-id", "2", "-n", "60", "--deterministic", "--seed", "0", "-o", str(tmp_path),
    ]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-3000:]
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 10_000


def test_train_zoo_names_its_scripts():
    from arm_nav_train.zoo import main

    with pytest.raises(SystemExit, match=r"usage: python -m arm_nav_train.zoo \{record_video,enjoy,train\}"):
        main(["plot"])
