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


def _successes(model, env, seeds):
    successes = 0
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        while True:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                successes += info["is_success"]
                break
    return successes


@pytest.mark.slow
def test_her_learns_to_reach_targets_without_obstacles(one_torch_thread):
    """SAC + HER, 15,000 steps (8.5 min here) on random scenarios without obstacles, episodes of 200
    steps: on 50 held-out targets the deterministic policy must succeed at least 5 times more than the
    same model before training (measured: 0 before, 8 after; more steps would do better)."""
    import gymnasium as gym

    kwargs = {"min_random_obstacles": 0, "max_random_obstacles": 0, "max_episode_steps": 200}
    env = gym.make("TwoLinkArmObstaclesGoal-v0", **kwargs)
    model = her_sac(env, learning_starts=1000)
    test_env = gym.make("TwoLinkArmObstaclesGoal-v0", **kwargs)
    held_out = range(1000, 1050)
    before = _successes(model, test_env, held_out)
    model.learn(15_000)
    assert _successes(model, test_env, held_out) >= before + 5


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
