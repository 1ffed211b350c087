"""Training: a smoke run writes a loadable model, resume continues, and the shipped model loads."""

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import arm_nav_env  # noqa: F401
from app.policies import shipped_model
from train.policy import load_policy
from train.ppo import load_hyperparams, main

SMOKE = [
    "--total-timesteps",
    "2048",
    "--n-envs",
    "4",
    "--eval-freq",
    "1024",
    "--eval-episodes",
    "8",
    "--checkpoint-freq",
    "1024",
    "--no-progress-bar",
]


def test_hyperparameters_are_zoo_style():
    params = load_hyperparams(Path("train/hyperparams/ppo.yml"), "TwoLinkArmObstacles-v0")
    assert params["policy"] == "MlpPolicy" and isinstance(params["policy_kwargs"], dict)
    assert params["normalize"] == {"norm_obs": True, "norm_reward": True}


def test_smoke_training_writes_a_model_that_loads_and_resumes(tmp_path):
    out = tmp_path / "run"
    main([*SMOKE, "--out", str(out), "--seed", "3"])
    for name in (
        "model.zip",
        "vecnormalize.pkl",
        "config.json",
        "command.txt",
        "evaluations.csv",
        "best/model.zip",
    ):
        assert (out / name).exists(), name
    config = json.loads((out / "config.json").read_text())
    assert config["resolved"]["total_timesteps"] == 2048 and config["args"]["seed"] == 3
    policy = load_policy(out)
    env = gym.make("TwoLinkArmObstacles-v0")
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)
    assert env.action_space.contains(action.astype(np.float32))
    assert (out / "checkpoints" / "ppo_1024_steps.zip").exists()
    with pytest.raises(FileExistsError, match="--force"):
        main([*SMOKE, "--out", str(out)])
    # Resume from the first checkpoint to 3072 steps in all.
    resumed = tmp_path / "resumed"
    main(
        [
            *SMOKE[2:],
            "--total-timesteps",
            "3072",
            "--out",
            str(resumed),
            "--resume",
            str(out / "checkpoints" / "ppo_1024_steps.zip"),
        ]
    )
    from stable_baselines3 import PPO

    assert PPO.load(resumed / "model.zip").num_timesteps == 3072


def test_same_seed_same_run(tmp_path):
    from stable_baselines3 import PPO

    args = [*SMOKE, "--eval-freq", "0", "--checkpoint-freq", "0", "--seed", "5"]
    main([*args, "--out", str(tmp_path / "a")])
    main([*args, "--out", str(tmp_path / "b")])
    a = PPO.load(tmp_path / "a" / "model.zip").policy.state_dict()
    b = PPO.load(tmp_path / "b" / "model.zip").policy.state_dict()
    assert all(np.array_equal(a[k].numpy(), b[k].numpy()) for k in a)


def test_shipped_model_acts_in_the_action_space_and_refuses_other_observation_sizes():
    policy = load_policy(shipped_model())
    env = gym.make_vec("TwoLinkArmObstacles-v0", num_envs=16, vectorization_mode="vector_entry_point")
    obs, _ = env.reset(seed=0)
    actions, _ = policy.predict(obs)
    assert actions.shape == (16, 2) and np.all(np.abs(actions) <= 1.0)
    other = gym.make("TwoLinkArmObstacles-v0", max_obstacles=4)
    obs, _ = other.reset(seed=0)
    with pytest.raises(ValueError, match="trained on observations of shape"):
        policy.predict(obs)


@pytest.mark.slow
def test_real_training_learns_to_reach_targets(tmp_path):
    """300k steps of the committed config: the eval success rate passes 40% (the shipped run: about 70% at 300k)."""
    import csv

    out = tmp_path / "real"
    main(
        [
            "--total-timesteps",
            "300000",
            "--eval-freq",
            "100000",
            "--eval-episodes",
            "100",
            "--checkpoint-freq",
            "0",
            "--no-progress-bar",
            "--torch-threads",
            "1",
            "--out",
            str(out),
        ]
    )
    with (out / "evaluations.csv").open() as handle:
        rates = [float(row["success_rate"]) for row in csv.DictReader(handle)]
    assert rates[-1] >= 0.4
