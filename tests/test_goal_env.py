"""``TwoLinkArmObstaclesGoal-v0``: Dict observation, batched reward functions, SB3's checks and HER."""

import numpy as np
import pytest
from extras import needs

import arm_nav_env
from arm_nav_env.goal_env import GOAL_DEPENDENT, TwoLinkArmObstaclesGoalEnv


def her_sac(env, **kwargs):
    """SAC with HER's future strategy on ``env``, seeded."""
    needs("train")
    from stable_baselines3 import SAC, HerReplayBuffer

    return SAC(
        "MultiInputPolicy",
        env,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        seed=0,
        **kwargs,
    )


def test_the_goal_observation_is_the_flat_one_split_and_without_the_goal():
    import gymnasium as gym

    goal_env = gym.make("TwoLinkArmObstaclesGoal-v0", scenario="paper-ex1")
    flat_env = gym.make("TwoLinkArmObstacles-v0", scenario="paper-ex1")
    goal, _ = goal_env.reset(seed=0)
    flat, _ = flat_env.reset(seed=0)
    fields = arm_nav_env.unpack_observation(flat)
    np.testing.assert_array_equal(goal["achieved_goal"], [fields.end_effector_x, fields.end_effector_y])
    np.testing.assert_array_equal(goal["desired_goal"], np.float32([5.0, 8.0]))  # Example 1's target
    assert goal["observation"].shape == (75 - len(GOAL_DEPENDENT),)
    assert goal_env.observation_space.contains(goal)


def test_compute_reward_is_sparse_batched_and_charges_failures():
    env = TwoLinkArmObstaclesGoalEnv(failure_penalty=100.0)
    achieved = np.array([[5.0, 8.0], [5.0, 8.15], [5.0, 8.3], [1.0, 1.0]])
    desired = np.tile([5.0, 8.0], (4, 1))
    infos = np.array([{"termination_code": code} for code in (0, 1, 0, 2)])
    # Within 0.2 m: 0; farther: −1; a collision (code 2) costs 100 more.
    np.testing.assert_array_equal(env.compute_reward(achieved, desired, infos), [0.0, 0.0, -1.0, -101.0])
    assert env.compute_reward(achieved[2], desired[2], {"termination_code": 3}) == -101.0
    np.testing.assert_array_equal(env.compute_terminated(achieved, desired, infos), [True, True, False, True])
    assert not env.compute_truncated(achieved, desired, infos).any()


def test_sb3_and_gymnasium_checks_pass():
    needs("train", "render")  # gymnasium's check renders in every render mode
    from gymnasium.utils.env_checker import check_env as gymnasium_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    sb3_check(TwoLinkArmObstaclesGoalEnv(scenario="paper-ex2"), warn=True)
    import gymnasium as gym

    gymnasium_check(gym.make("TwoLinkArmObstaclesGoal-v0").unwrapped)  # made: it has a spec


def test_sac_with_her_runs_on_the_goal_env():
    needs("train")
    import gymnasium as gym

    env = gym.make("TwoLinkArmObstaclesGoal-v0", max_episode_steps=50)
    model = her_sac(env, learning_starts=120, batch_size=64)
    model.learn(300)
    action, _ = model.predict(env.reset(seed=1)[0], deterministic=True)
    assert action.shape == (2,) and np.all(np.abs(action) <= 1.0)


def test_the_goal_vector_env_equals_single_goal_envs_step_for_step():
    from gymnasium.vector import AutoresetMode

    from arm_nav_env.goal_env import TwoLinkArmObstaclesGoalVectorEnv

    scenarios = ["paper-ex1", "paper-ex2", "paper-sim1"]
    vector = TwoLinkArmObstaclesGoalVectorEnv(
        num_envs=3, autoreset_mode=AutoresetMode.SAME_STEP, max_episode_steps=40
    )
    singles = [TwoLinkArmObstaclesGoalEnv(scenario=name, max_episode_steps=40) for name in scenarios]
    vector_obs, _ = vector.reset(seed=0, options={"scenario": scenarios})
    for row, env in enumerate(singles):
        obs, _ = env.reset(seed=0)
        for key in obs:
            np.testing.assert_array_equal(vector_obs[key][row], obs[key])
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(40):
        actions = rng.uniform(-1, 1, size=(3, 2)).astype(np.float32)
        vector_obs, rewards, terminated, truncated, info = vector.step(actions)
        for row, env in enumerate(singles):
            obs, reward, single_terminated, single_truncated, _ = env.step(actions[row])
            assert rewards[row] == reward and terminated[row] == single_terminated
            if single_terminated or single_truncated:
                ended += 1
                for key in obs:  # the ended episode's last observation, as a Dict
                    np.testing.assert_array_equal(info["final_obs"][row][key], obs[key])
        if (terminated | truncated).all():
            break
    assert ended == 3


def test_sac_with_her_runs_through_the_sb3_adapter_and_its_env_method():
    needs("train")
    from arm_nav_env.sb3 import make_sb3_vec_env

    env = make_sb3_vec_env(4, seed=0, goal=True, max_episode_steps=50)
    model = her_sac(env, learning_starts=300, batch_size=64)
    model.learn(500)
    infos = np.array([{"termination_code": 0}, {"termination_code": 2}])
    (rewards,) = env.env_method(
        "compute_reward",
        np.array([[5.0, 8.0], [0.0, 9.0]]),
        np.array([[5.0, 8.1], [5.0, 8.0]]),
        infos,
        indices=[0],
    )
    np.testing.assert_array_equal(rewards, [0.0, -101.0])


def _recipe_file(tmp_path, **changes):
    """The shipped recipe with ``changes`` to its entry (a dict's keys over the entry's), written to
    ``tmp_path``; its path."""
    import yaml

    from arm_nav_train.her import DEFAULT_HYPERPARAMS, ENV_ID

    table = yaml.safe_load(DEFAULT_HYPERPARAMS.read_text(encoding="utf-8"))
    entry = table[ENV_ID]
    for key, value in changes.items():
        entry[key] = {**entry[key], **value} if isinstance(value, dict) else value
    path = tmp_path / "recipe.yml"
    path.write_text(yaml.safe_dump(table), encoding="utf-8")
    return path


def _refusal(main, argv):
    """The one-line message ``main(argv)`` exits with."""
    import contextlib
    import io

    with contextlib.redirect_stderr(io.StringIO()) as err, pytest.raises(SystemExit):
        main(argv)
    return err.getvalue()


def test_a_goal_model_runs_on_flat_observations_as_sb3_normalises_its_dict(tmp_path):
    """GoalPolicy splits flat observations into the Dict and scales each entry as VecNormalize does."""
    needs("train")
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from arm_nav_train.policy import GoalPolicy

    kwargs = {"max_episode_steps": 20}
    venv = VecNormalize(
        DummyVecEnv([lambda: gym.make("TwoLinkArmObstaclesGoal-v0", **kwargs)]), norm_reward=False
    )
    venv.seed(0)
    model = her_sac(venv, learning_starts=30, batch_size=16)
    model.learn(60)  # moves the statistics off zero mean, unit variance
    flat_env = gym.make("TwoLinkArmObstacles-v0")
    goal_env = gym.make("TwoLinkArmObstaclesGoal-v0")
    flat = np.stack([flat_env.reset(seed=seed)[0] for seed in range(5)])
    goals = [goal_env.reset(seed=seed)[0] for seed in range(5)]
    policy = GoalPolicy(model, venv.obs_rms, venv.clip_obs, venv.epsilon)
    assert policy.max_obstacles == 8
    expected = np.stack([model.predict(venv.normalize_obs(goal), deterministic=True)[0] for goal in goals])
    np.testing.assert_allclose(policy.predict(flat)[0], expected, rtol=0, atol=1e-6)
    assert not np.allclose(expected, GoalPolicy(model).predict(flat)[0], atol=1e-3)  # the scaling matters


def test_her_training_evaluates_before_and_as_it_learns_and_refuses_what_would_fail(
    tmp_path, one_torch_thread
):
    """``arm_nav_train.her`` evaluates before training, every ``--eval-freq`` steps and at the end, keeps the
    best and the last model, and refuses a ``learning_starts`` before the first episode surely ended (SB3's
    HER would raise there) and a run folder that is not empty."""
    needs("train")
    import csv

    from arm_nav_train import her

    recipe = _recipe_file(tmp_path, learning_starts=50, batch_size=32)
    assert "learning_starts (50) must be >= the training episodes' max_episode_steps (100)" in _refusal(
        her.main, ["--hyperparams", str(recipe), "--out", str(tmp_path / "refused")]
    )
    out = tmp_path / "run"
    her.main(["--hyperparams", str(recipe), "--total-timesteps", "300", "--eval-freq", "200",
              "--eval-episodes", "8", "--env-kwarg", "max_episode_steps=50", "--out", str(out)])  # fmt: skip
    assert {p.name for p in out.iterdir()} == {"config.json", "evaluations.csv", "model.zip", "best"}
    with (out / "evaluations.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [int(row["timesteps"]) for row in rows] == [0, 200, 300]
    for row in rows:
        rates = [
            float(row[f"{name}_rate"])
            for name in ("success", "collision", "singularity", "stalled", "timeout")
        ]
        assert sum(rates) == pytest.approx(1.0)
    again = ["--hyperparams", str(recipe), "--env-kwarg", "max_episode_steps=50", "--out", str(out)]
    assert "already exists and is not empty; pass --force" in _refusal(her.main, again)


def test_the_her_recipe_is_one_rl_zoo3_reads(tmp_path):
    """rl-zoo3's ``train`` takes the shipped file as it is (its env kwargs, HER buffer, normalisation)."""
    needs("train", "zoo")
    import subprocess
    import sys

    from arm_nav_train.her import DEFAULT_HYPERPARAMS, ENV_ID

    recipe = _recipe_file(
        tmp_path, n_timesteps=300, learning_starts=100, env_kwargs={"max_episode_steps": 50}
    )
    done = subprocess.run(
        [sys.executable, "-m", "arm_nav_app.cli", "zoo", "train", "--algo", "sac", "--env", ENV_ID, "-conf",
         str(recipe), "-f", str(tmp_path / "logs"), "--eval-freq", "-1", "--seed", "0"],
        capture_output=True, text=True, timeout=600, cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    assert "HerReplayBuffer" in done.stdout and "GoalRelativeExtractor" in done.stdout
    assert list((tmp_path / "logs" / "sac").glob(f"{ENV_ID}_1/{ENV_ID}.zip"))
    assert DEFAULT_HYPERPARAMS.is_file()


@pytest.mark.slow
def test_the_her_recipe_reaches_held_out_targets_without_obstacles(tmp_path, one_torch_thread):
    """The shipped recipe, trained as ``python -m arm_nav_train.her`` does (RECIPE_MINUTES here): the
    untrained model reaches almost none of the 200 held-out targets, the trained one RECIPE_SUCCESS."""
    needs("train")
    import csv

    from arm_nav_train import her

    out = tmp_path / "run"
    her.main(["--out", str(out)])
    with (out / "evaluations.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert int(rows[0]["timesteps"]) == 0 and float(rows[0]["success_rate"]) <= 0.05
    assert float(rows[-1]["success_rate"]) >= 0.9


def _drive_to_target(env):
    """Head straight for the target at full speed until the episode ends; the rewards and the last info."""
    goal, info = env.reset(seed=0)
    rewards = []
    while True:
        heading = goal["desired_goal"].astype(np.float64) - goal["achieved_goal"]
        goal, reward, terminated, truncated, info = env.step(
            (heading / np.linalg.norm(heading)).astype(np.float32)
        )
        rewards.append(reward)
        if terminated or truncated:
            return rewards, info


@pytest.mark.parametrize(
    "kwargs",
    [
        {"scenario": arm_nav_env.Scenario(start=(6.0, 7.0), target=(8.0, -6.0), target_radius=1.0)},
        {"scenario": "random", "l1": 12.0, "l2": 12.0, "min_random_obstacles": 0, "max_random_obstacles": 0},
    ],
)
def test_the_reward_uses_the_episodes_own_target_radius(kwargs):
    import gymnasium as gym

    env = gym.make("TwoLinkArmObstaclesGoal-v0", **kwargs)
    rewards, info = _drive_to_target(env)
    assert info["is_success"] and rewards[-1] == 0.0 and set(rewards[:-1]) == {-1.0}
    radius = env.unwrapped.scenario.target_radius
    assert radius in (1.0, 0.4) and info["target_radius"] == radius
    # HER's relabelled call with the stored infos: the same radius.
    assert (
        env.unwrapped.compute_reward(np.float32([[0.0, 0.9 * radius]]), np.float32([[0.0, 0.0]]), [info])[0]
        == 0.0
    )


def test_compute_reward_at_the_disks_edge_follows_the_steps_own_outcome_and_refuses_nan():
    env = TwoLinkArmObstaclesGoalEnv(target_radius=0.2)
    desired = np.float32([[5.0, 8.0]] * 4)
    slack = 2.0**-24 * 26.0  # the goals' float32 rounding near (5, 8)
    achieved = desired + np.float32(
        [[0.2 - 0.5 * slack, 0], [0.2 + 0.5 * slack, 0], [0.2 - 3 * slack, 0], [np.nan, 0]]
    )
    infos = [
        {"termination_code": 0},
        {"termination_code": 1},
        {"termination_code": 0},
        {"termination_code": 0},
    ]
    # Within rounding of the edge: reached only where the step succeeded; well inside: reached; NaN: never.
    np.testing.assert_array_equal(env.compute_reward(achieved, desired, infos), [-1.0, 0.0, 0.0, -1.0])
    np.testing.assert_array_equal(env.compute_reward(achieved, desired, None), [-1.0, -1.0, 0.0, -1.0])
    with pytest.raises(ValueError, match="info must be a dict"):
        env.compute_reward(achieved, desired, [1, 2, 3, 4])


def test_the_goal_vector_env_is_registered_and_its_reset_step_earns_nothing():
    import gymnasium as gym

    vec = gym.make_vec(
        "TwoLinkArmObstaclesGoal-v0",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        scenario="paper-ex1",
    )
    base = gym.make_vec(
        "TwoLinkArmObstacles-v0", num_envs=2, vectorization_mode="vector_entry_point", scenario="paper-ex1"
    )
    vec.reset(seed=0)
    base.reset(seed=0)
    towards = np.float32([[-0.2, 1.0], [-0.2, 1.0]])  # Example 1's start (8, -5) into its obstacle at (6, 4)
    ended = False
    for _ in range(200):
        _, reward, terminated, truncated, _ = vec.step(towards)
        _, base_reward, *_ = base.step(towards)
        if ended:  # the step after an end resets that row: 0 in both
            assert reward[0] == base_reward[0] == 0.0
            break
        ended = bool(terminated[0] or truncated[0])
    assert ended


def test_the_goal_relative_extractor_computes_the_way_to_each_goal_it_is_given():
    """Hand-computed: the arm's end-effector at (3, 4) m, the goal at the origin or at the end-effector;
    entries in metres divided by the 12 m reach, the near-field features exp(−d / 0.25 m)."""
    needs("train")
    import gymnasium as gym
    import torch

    from arm_nav_train.features import GoalRelativeExtractor

    env = gym.make("TwoLinkArmObstaclesGoal-v0")
    extractor = GoalRelativeExtractor(env.observation_space)
    goal, _ = env.reset(seed=0)
    rest = torch.tensor(goal["observation"])[None].repeat(2, 1)
    names = ["cos_theta1", "sin_theta1", "cos_theta2", "sin_theta2", "end_effector_x", "end_effector_y"]
    names += ["singularity_distance"]
    rest[:, : len(names)] = torch.tensor([0.6, 0.8, 1.0, 0.0, 3.0, 4.0, 0.5])
    observations = {
        "observation": rest,
        "achieved_goal": torch.tensor([[3.0, 4.0], [3.0, 4.0]]),
        "desired_goal": torch.tensor([[0.0, 0.0], [3.0, 4.0]]),
    }
    features = extractor(observations)
    size = rest.shape[1]
    assert features.shape == (2, size + 11) == (2, extractor.features_dim)
    np.testing.assert_allclose(features[0, :7], [0.6, 0.8, 1.0, 0.0, 0.25, 4 / 12, 0.5 / 12], rtol=1e-6)
    tail = [3 / 12, 4 / 12, 0, 0, -3 / 12, -4 / 12, 5 / 12, -0.6, -0.8, np.exp(-20.0), np.exp(-2.0)]
    np.testing.assert_allclose(features[0, size:], tail, rtol=1e-5, atol=1e-12)
    # At the goal: a zero vector, direction zero (not NaN), the near-field feature 1.
    at_goal = features[1, size + 4 :].numpy()
    np.testing.assert_allclose(at_goal, [0, 0, 0, 0, 0, 1.0, np.exp(-2.0)], atol=1e-7)
    with pytest.raises(ValueError, match="not 12 \\+ 7 \\* max_obstacles"):
        GoalRelativeExtractor(
            gym.spaces.Dict({**env.observation_space.spaces, "observation": gym.spaces.Box(-1, 1, (13,))})
        )
