"""Ray RLlib: PPO trains on the native vector env and its checkpoint evaluates like any policy.

Ray pins an older Gymnasium, so these run in CI's second venv (``.[all,rllib]``,
gymnasium 1.2.2); in a venv without Ray they are skipped with that reason.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest
from extras import needs

needs("rllib")

from arm_nav_env import TwoLinkArmObstaclesVectorEnv
from arm_nav_train import rllib_ppo


def test_the_runner_env_is_the_native_vector_env_with_observations_rescaled_by_their_bounds():
    env = rllib_ppo.make_env({"num_envs": 3, "max_obstacles": 8})
    assert isinstance(env.unwrapped, TwoLinkArmObstaclesVectorEnv)
    assert env.num_envs == 3
    scaled, _ = env.reset(seed=4)
    low, high = env.unwrapped.single_observation_space.low, env.unwrapped.single_observation_space.high
    assert np.all(scaled >= -1.0 - 1e-6) and np.all(scaled <= 1.0 + 1e-6)
    # cos θ1 is entry 0 with bounds ±1, so it passes unchanged; the end-effector x (bounds ±12 m) is divided by 12.
    single = rllib_ppo.make_env({})
    obs, _ = single.reset(seed=4)
    plain, _ = TwoLinkArmObstaclesVectorEnv(num_envs=1).reset(seed=4)
    assert obs[0] == pytest.approx(plain[0, 0], abs=1e-6)
    assert obs[4] == pytest.approx(plain[0, 4] / 12.0, abs=1e-6)
    assert low[4] == -12.0 and high[4] == 12.0


def test_rllib_ppo_trains_two_iterations_and_its_checkpoint_is_a_policy_of_arm_nav_compare(tmp_path, capsys):
    out = tmp_path / "rllib"
    rllib_ppo.main(
        ["--out", str(out), "--iterations", "2", "--train-batch-size", "256", "--minibatch-size", "128",
         "--num-epochs", "1", "--num-envs-per-runner", "4", "--seed", "1"]
    )  # fmt: skip
    with (out / "progress.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [int(row["iteration"]) for row in rows] == [1, 2]
    steps = [int(row["env_steps"]) for row in rows]
    assert 256 <= steps[0] < steps[1]  # each iteration samples at least its batch
    checkpoint = out / rllib_ppo.CHECKPOINT
    assert rllib_ppo.is_checkpoint(checkpoint)

    policy = rllib_ppo.RLlibPolicy(checkpoint)
    plain, _ = TwoLinkArmObstaclesVectorEnv(num_envs=5).reset(seed=2)
    actions, _ = policy.predict(plain)
    assert actions.shape == (5, 2) and actions.dtype == np.float32
    assert np.all(np.abs(actions) <= 1.0)
    # The policy sees what the runner's env gave the network: the same scaled observation.
    import torch

    scaled, _ = rllib_ppo.make_env({"num_envs": 5}).reset(seed=2)
    with torch.no_grad():
        mean = policy.module.forward_inference({"obs": torch.as_tensor(scaled)})["action_dist_inputs"][:, :2]
    np.testing.assert_allclose(actions, np.clip(mean.numpy(), -1, 1), atol=1e-5)
    one, _ = policy.predict(plain[0])
    np.testing.assert_allclose(one, actions[0], atol=1e-6)

    from arm_nav_app.cli import main

    result = tmp_path / "cmp"
    main(["compare", "--policy", str(checkpoint), "--family", "tiny", "--episodes", "3", "--videos", "0",
          "--out", str(result), "--no-progress"])  # fmt: skip
    assert "| tiny | rllib |" in (result / "table.md").read_text()


def test_bad_options_are_refused_before_ray_starts(capsys):
    for argv, message in (
        (["--iterations", "0"], "--iterations must be >= 1"),
        (["--minibatch-size", "9000"], "--minibatch-size 9000 exceeds --train-batch-size 4096"),
        (["--env-kwarg", "dt=-1"], "dt"),
    ):
        with pytest.raises(SystemExit):
            rllib_ppo.parse_args(argv)
        assert message in capsys.readouterr().err


def test_a_folder_that_is_not_a_checkpoint_is_refused(tmp_path):
    with pytest.raises(ValueError, match="not an RLlib checkpoint"):
        rllib_ppo.RLlibPolicy(tmp_path)
