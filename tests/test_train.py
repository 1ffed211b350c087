"""Training: a smoke run writes a loadable model, resume continues, and the shipped model loads."""

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from extras import needs

needs("train")

import arm_nav_env  # noqa: F401
from arm_nav_app.policies import shipped_model
from arm_nav_train.policy import load_policy
from arm_nav_train.ppo import load_hyperparams, main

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
    with pytest.raises(SystemExit):  # refused with a message: see test_an_existing_run_folder_is_refused...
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

    args = [*SMOKE, "--eval-freq", "100000", "--checkpoint-freq", "0", "--seed", "5"]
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


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--n-envs", "0"], "--n-envs must be >= 1, got 0"),
        (["--total-timesteps", "0"], "--total-timesteps must be >= 1, got 0"),
        (["--total-timesteps", "-5"], "--total-timesteps must be >= 1, got -5"),
        (["--eval-freq", "0"], "--eval-freq must be >= 1, got 0"),
        (["--eval-episodes", "0"], "--eval-episodes must be >= 1, got 0"),
        (["--resume", "missing.zip"], "--resume missing.zip: no such checkpoint file"),
        (["--env-kwarg", "unknown=1"], "--env-kwarg unknown=...: not an env argument"),
        (["--env-kwarg", "l1=abc"], "--env-kwarg: l1 must be a real number, got 'abc'"),
    ],
)
def test_bad_training_options_exit_with_a_message_and_leave_nothing(tmp_path, capsys, args, message):
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_:
        main([*args, "--out", str(out)], prog="arm-nav train")
    assert exit_.value.code == 2
    error = capsys.readouterr().err
    assert message in error and error.startswith("usage: arm-nav train")
    assert not out.exists()


def test_an_existing_run_folder_is_refused_before_anything_runs(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "model.zip").write_bytes(b"mine")
    with pytest.raises(SystemExit):
        main(["--out", str(out)])
    assert "already exists and is not empty; pass --force" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["model.zip"]


def test_training_help_names_the_command_and_has_no_markup(capsys):
    with pytest.raises(SystemExit):
        main(["--help"], prog="arm-nav train")
    text = capsys.readouterr().out
    assert text.startswith("usage: arm-nav train") and "``" not in text


def test_a_short_run_evaluates_once_at_the_end_and_a_resume_keeps_the_better_best_model(tmp_path):
    out = tmp_path / "run"
    short = [*SMOKE, "--eval-freq", "100000", "--checkpoint-freq", "1024"]
    main([*short, "--out", str(out)])
    rows = (out / "evaluations.csv").read_text().splitlines()
    assert len(rows) == 2 and "mean_reward" in rows[0]  # header and one evaluation, at 2048 steps
    # An earlier perfect score: resuming into the same folder must not replace that best model.
    with (out / "evaluations.csv").open("a") as handle:
        handle.write("0,1.0,0.0,0.0,0.0,10.0,0.0\n")
    best = (out / "best" / "model.zip").read_bytes()
    main(
        [
            *short,
            "--total-timesteps",
            "3072",
            "--out",
            str(out),
            "--force",
            "--resume",
            str(out / "checkpoints" / "ppo_1024_steps.zip"),
        ]
    )
    assert (out / "best" / "model.zip").read_bytes() == best
    assert (out / "config.json").exists() and (out / "config-resumed-1.json").exists()
    first = json.loads((out / "config.json").read_text())
    assert first["resolved"]["total_timesteps"] == 2048


def test_a_model_without_its_normalisation_or_with_broken_files_is_named(tmp_path):
    import shutil

    # The plain shipped model (it normalises observations) in rl-zoo3's layout, without its statistics.
    plain = shipped_model("ppo-plain")
    zoo = tmp_path / "TwoLinkArmObstacles-v0_1"
    shutil.copytree(plain, zoo, ignore=shutil.ignore_patterns("stage*"))
    (zoo / "TwoLinkArmObstacles-v0" / "vecnormalize.pkl").unlink()
    with pytest.raises(
        ValueError, match=r"was trained with VecNormalize, but its vecnormalize.pkl is missing"
    ):
        load_policy(zoo)
    # The same in our run folders' layout, then with broken files.
    run = tmp_path / "ppo"
    run.mkdir()
    shutil.copy(plain / "TwoLinkArmObstacles-v0.zip", run / "model.zip")
    shutil.copy(plain / "config.json", run / "config.json")
    with pytest.raises(
        ValueError, match=r"was trained with VecNormalize, but its vecnormalize.pkl is missing"
    ):
        load_policy(run)
    (run / "vecnormalize.pkl").write_bytes(b"not a pickle")
    with pytest.raises(ValueError, match=r"vecnormalize.pkl is not readable VecNormalize statistics"):
        load_policy(run)
    data = (plain / "TwoLinkArmObstacles-v0.zip").read_bytes()
    (run / "model.zip").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match=r"model.zip is not a readable SB3 model"):
        load_policy(run)


def test_the_shipped_model_needs_no_statistics_so_a_bare_ppo_load_acts_as_load_policy_does():
    from stable_baselines3 import PPO

    folder = shipped_model()
    bare = PPO.load(folder / "TwoLinkArmObstacles-v0.zip", device="cpu")
    env = gym.make_vec("TwoLinkArmObstacles-v0", num_envs=8, vectorization_mode="vector_entry_point")
    obs, _ = env.reset(seed=3)
    np.testing.assert_array_equal(
        bare.predict(obs, deterministic=True)[0], load_policy(folder).predict(obs)[0]
    )
    # Its VecNormalize file scales rewards only (for fine-tuning); observations are scaled inside the policy.
    import pickle

    with (folder / "TwoLinkArmObstacles-v0" / "vecnormalize.pkl").open("rb") as handle:
        stats = pickle.load(handle)
    assert not stats.norm_obs and stats.norm_reward


def test_a_model_that_reads_normalised_observations_says_so_inside_its_zip(tmp_path):
    import json
    import shutil

    from arm_nav_train.policy import NORMALIZED_OBSERVATIONS

    plain, shipped = shipped_model("ppo-plain"), shipped_model()
    # The plain model's zip alone, with no config.json anywhere near: still refused without its statistics.
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(plain / "TwoLinkArmObstacles-v0.zip", alone / "model.zip")
    with pytest.raises(
        ValueError, match=r"was trained with VecNormalize, but its vecnormalize.pkl is missing"
    ):
        load_policy(alone / "model.zip")
    # A config.json without its resolved entry does not make it pass either.
    (alone / "config.json").write_text(json.dumps({"args": {}}))
    with pytest.raises(
        ValueError, match=r"was trained with VecNormalize, but its vecnormalize.pkl is missing"
    ):
        load_policy(alone)
    # The shipped model needs none, and says so; an unmarked zip whose config.json cannot tell is named.
    from stable_baselines3 import PPO

    assert getattr(PPO.load(shipped / "TwoLinkArmObstacles-v0.zip"), NORMALIZED_OBSERVATIONS) is False
    assert getattr(PPO.load(plain / "TwoLinkArmObstacles-v0.zip"), NORMALIZED_OBSERVATIONS) is True
    unmarked = PPO.load(plain / "TwoLinkArmObstacles-v0.zip")
    delattr(unmarked, NORMALIZED_OBSERVATIONS)
    unmarked.save(alone / "model.zip")
    with pytest.raises(ValueError, match=r"has no readable resolved.normalize entry"):
        load_policy(alone)


@pytest.mark.parametrize("name", ["ppo", "ppo-plain"])
def test_the_direct_deterministic_action_is_sb3s_predict_to_the_bit(name):
    # load_policy computes a deterministic action from the actor's modules without SB3's distribution
    # objects; it must be SB3's own number at every batch size, stochastic calls still going through SB3.
    policy = load_policy(shipped_model(name))
    env = gym.make_vec("TwoLinkArmObstacles-v0", num_envs=300, vectorization_mode="vector_entry_point")
    obs, _ = env.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(3):
        obs, *_ = env.step(rng.uniform(-1.0, 1.0, (300, 2)).astype(np.float32))
    for rows in (1, 7, 300):
        expected, _ = policy.model.predict(policy.normalize(obs[:rows]), deterministic=True)
        np.testing.assert_array_equal(policy.predict(obs[:rows])[0], expected)
        assert np.abs(expected).max() <= 1.0
    one, _ = policy.predict(obs[0])
    assert one.shape == (2,) and np.array_equal(
        one, policy.model.predict(policy.normalize(obs[0]), deterministic=True)[0]
    )
    sampled = [policy.predict(obs[:7], deterministic=False)[0] for _ in range(2)]
    assert not np.array_equal(*sampled)
