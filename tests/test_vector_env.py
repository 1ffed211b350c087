"""The native vector env: registration, SAME_STEP autoreset, and equality with N single envs."""

import math

import gymnasium as gym
import numpy as np
import pytest
from extras import needs
from gymnasium.vector import AutoresetMode

from arm_nav_env import PRESETS, Scenario, TwoLinkArmObstaclesVectorEnv, unpack_observation
from arm_nav_env.core import REWARD_TERMS
from arm_nav_env.scenario import random_scenarios

ENV_ID = "TwoLinkArmObstacles-v0"
MAX_STEPS = 200


def toward_target(obs):
    f = unpack_observation(obs)
    direction = np.stack([f.to_target_x, f.to_target_y], axis=-1)
    return direction / np.linalg.norm(direction, axis=-1, keepdims=True)


def into_obstacle(obs):
    f = unpack_observation(obs)
    direction = np.stack(
        [f.obstacle_x[..., 0] - f.end_effector_x, f.obstacle_y[..., 0] - f.end_effector_y], axis=-1
    )
    return direction / np.linalg.norm(direction, axis=-1, keepdims=True)


def outward(obs):
    f = unpack_observation(obs)
    direction = np.stack([f.end_effector_x, f.end_effector_y], axis=-1)
    return direction / np.linalg.norm(direction, axis=-1, keepdims=True)


def still(obs):
    return np.zeros((*obs.shape[:-1], 2))


def test_make_vec_returns_the_native_vector_env():
    env = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", scenario="paper-ex1")
    assert isinstance(env.unwrapped, TwoLinkArmObstaclesVectorEnv)
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP  # Gymnasium's default
    assert env.unwrapped.autoreset_mode == AutoresetMode.NEXT_STEP
    assert env.unwrapped.max_episode_steps == 1000
    assert env.single_observation_space.shape == (75,)
    assert env.observation_space.shape == (3, 75) and env.action_space.shape == (3, 2)
    obs, info = env.reset(seed=0)
    assert obs.shape == (3, 75) and obs.dtype == np.float32
    assert info["distance"].shape == (3,) and info["_distance"].all()
    assert list(info["termination_code"]) == [0] * 3 and "termination_reason" not in info


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP])
def test_vector_env_equals_n_single_envs_step_for_step(mode):
    rng = np.random.default_rng(7)
    randoms = random_scenarios(rng, 4, l1=6.0, l2=6.0, singularity_margin=0.25)
    cases = [
        (PRESETS["paper-sim1"], toward_target, "success"),
        (PRESETS["paper-ex1"], into_obstacle, "collision"),
        (PRESETS["paper-sim1"], outward, "singularity"),
        (PRESETS["paper-ex2"], still, None),  # truncated
        *[(scenario, toward_target, None) for scenario in randoms],
    ]
    scenarios = [case[0] for case in cases]
    vector = TwoLinkArmObstaclesVectorEnv(
        num_envs=len(cases), max_episode_steps=MAX_STEPS, autoreset_mode=mode
    )
    vec_obs, _ = vector.reset(seed=0, options={"scenario": scenarios})
    singles = [gym.make(ENV_ID, scenario=s, max_episode_steps=MAX_STEPS) for s in scenarios]
    single_obs = [env.reset(seed=0)[0] for env in singles]
    np.testing.assert_array_equal(vec_obs, np.stack(single_obs))
    running = np.ones(len(cases), dtype=bool)
    endings = {}
    for _ in range(MAX_STEPS):
        actions = np.stack([policy(obs) for (_, policy, _), obs in zip(cases, single_obs, strict=True)])
        vec_obs, vec_rewards, vec_term, vec_trunc, vec_info = vector.step(actions)
        for i, env in enumerate(singles):
            if not running[i]:
                continue
            obs, reward, terminated, truncated, info = env.step(actions[i])
            assert vec_term[i] == terminated and vec_trunc[i] == truncated
            assert vec_rewards[i] == pytest.approx(reward, abs=1e-12)
            if terminated or truncated:
                if mode == AutoresetMode.SAME_STEP:
                    final_obs, final_info = vec_info["final_obs"][i], vec_info["final_info"]
                else:  # the ending step returns the last observation itself
                    final_obs, final_info = vec_obs[i], vec_info
                np.testing.assert_array_equal(final_obs, obs)
                assert set(final_info) == {*info, *(f"_{key}" for key in info)} - {
                    "termination_reason",
                    "_termination_reason",
                }
                for name in set(info) - {"termination_reason"}:
                    assert final_info[name][i] == pytest.approx(info[name], abs=1e-12), name
                endings[i] = info["termination_reason"] if terminated else "truncated"
                assert ("termination_reason" in info) == terminated
                running[i] = False
            else:
                np.testing.assert_array_equal(vec_obs[i], obs)
                assert set(vec_info) >= {*info, *(f"_{key}" for key in info)}
                for name in info:
                    assert vec_info[name][i] == info[name] and vec_info[f"_{name}"][i], name
                single_obs[i] = obs
        if not running.any():
            break
    assert endings[0] == "success" and endings[1] == "collision" and endings[2] == "singularity"
    assert endings[3] == "truncated"
    assert set(endings) == set(range(len(cases)))


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_every_info_entry_is_its_own_array_of_its_own_type(mode):
    # A user may keep or change any entry of a step's info (Gymnasium's masks included): none may alias another,
    # the outcome codes and step counts are integers, and each key has an all-true mask.
    vector = TwoLinkArmObstaclesVectorEnv(num_envs=3, scenario="paper-ex1", autoreset_mode=mode)
    obs, _ = vector.reset(seed=0)
    for _ in range(MAX_STEPS):  # through the step where the third arm, driven into the obstacle, collides
        actions = np.stack([still(obs[0]), 0.1 * toward_target(obs[1]), into_obstacle(obs[2])])
        obs, _, terminated, _, info = vector.step(actions)
        if terminated.any():
            break
    assert terminated.tolist() == [False, False, True]
    keys = [key for key in info if not key.startswith("_") and not key.startswith("final")]
    assert keys[:3] == ["is_success", "termination_code", "episode_steps"] and keys[
        -len(REWARD_TERMS) :
    ] == list(REWARD_TERMS)
    infos = [info, info["final_info"]] if mode == "same_step" else [info]
    for entries in infos:
        assert entries["is_success"].dtype == bool and entries["termination_code"].dtype == np.int8
        assert entries["episode_steps"].dtype == np.int64
        assert all(entries[key].dtype == np.float64 for key in keys[3:])
        arrays = [entries[key] for key in (*keys, *(f"_{key}" for key in keys))]
        for a, b in ((a, b) for j, a in enumerate(arrays) for b in arrays[j + 1 :]):
            assert not np.shares_memory(a, b)
    assert info["termination_code"].tolist() == ([0, 0, 0] if mode == "same_step" else [0, 0, 2])
    assert all(info[f"_{key}"].all() for key in keys)
    if mode == "same_step":
        final = info["final_info"]
        assert final["termination_code"].tolist() == [0, 0, 2] and final["_termination_code"].tolist() == [
            0,
            0,
            1,
        ]
        assert info["episode_steps"][2] == 0 and final["episode_steps"][2] == info["episode_steps"][0]
        # The new episode's info has the final step's reward terms (its collision penalty), as the reward has.
        assert info["reward_collision"][2] == final["reward_collision"][2] < 0


def test_same_step_autoreset_starts_a_new_episode():
    vector = TwoLinkArmObstaclesVectorEnv(num_envs=2, scenario="paper-sim1", autoreset_mode="same_step")
    obs, _ = vector.reset(seed=0)
    start_obs = obs.copy()
    for _ in range(500):
        obs, rewards, terminated, _truncated, info = vector.step(np.stack([toward_target(o) for o in obs]))
        if terminated.any():
            break
    assert terminated.all()  # both ran the same episode
    assert info["_final_obs"].all()
    np.testing.assert_array_equal(obs, start_obs)  # back at paper-sim1's start
    assert list(info["final_info"]["termination_code"]) == [1, 1]  # TERMINATION_REASONS[1] == "success"
    assert list(info["termination_code"]) == [0, 0]
    assert np.all(rewards > 9.0)  # the final step's reward, success bonus included
    assert np.all(info["time"] == 0.0)


def test_reset_options_and_errors():
    vector = TwoLinkArmObstaclesVectorEnv(num_envs=2)
    vector.reset(seed=1, options={"scenario": ["paper-ex1", PRESETS["paper-ex2"]]})
    assert vector.scenarios == [PRESETS["paper-ex1"], PRESETS["paper-ex2"]]
    vector.reset(seed=1, options={"scenario": "paper-sim1"})
    assert vector.scenarios == [PRESETS["paper-sim1"]] * 2
    with pytest.raises(ValueError, match="3 entries for num_envs=2"):
        vector.reset(options={"scenario": ["paper-ex1"] * 3})
    with pytest.raises(ValueError, match=r"Assumption 1"):
        vector.reset(
            options={"scenario": Scenario(start=(8, -5), target=(5, 8), obstacles=((-6.5, -1, 0.8),))}
        )
    with pytest.raises(ValueError, match=r"actions must have shape \(2, 2\)"):
        vector.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"actions must be finite: actions\[1\] = \[nan, 0.0\]"):
        vector.step(np.array([[0.0, 0.0], [math.nan, 0.0]]))
    with pytest.raises(ValueError, match="num_envs"):
        TwoLinkArmObstaclesVectorEnv(num_envs=0)


def test_seeded_random_scenarios_are_reproducible():
    a, b = TwoLinkArmObstaclesVectorEnv(num_envs=4), TwoLinkArmObstaclesVectorEnv(num_envs=4)
    obs_a, _ = a.reset(seed=5)
    obs_b, _ = b.reset(seed=5)
    np.testing.assert_array_equal(obs_a, obs_b)
    actions = np.random.default_rng(0).uniform(-1, 1, (300, 4, 2))
    for action in actions:
        step_a, step_b = a.step(action), b.step(action)
        np.testing.assert_array_equal(step_a[0], step_b[0])
        np.testing.assert_array_equal(step_a[1], step_b[1])


def test_render_returns_one_frame_per_env():
    needs("render")
    vector = TwoLinkArmObstaclesVectorEnv(num_envs=2, render_mode="rgb_array", scenario="paper-ex1")
    vector.reset(seed=0)
    vector.step(np.zeros((2, 2)))
    frames = vector.render()
    assert len(frames) == 2 and frames[0].shape == (600, 600, 3) and frames[0].dtype == np.uint8
    vector.close()


def test_a_failed_constructor_leaves_nothing_for_the_destructor_to_raise():
    import subprocess
    import sys

    probe = (
        "import gc, arm_nav_env\n"
        "for kwargs in ({'num_envs': 0}, {'num_envs': 2, 'l1': -1.0}, {'num_envs': 2, 'autoreset_mode': 'x'}):\n"
        "    try:\n"
        "        arm_nav_env.TwoLinkArmObstaclesVectorEnv(**kwargs)\n"
        "    except ValueError:\n"
        "        pass\n"
        "    gc.collect()\n"
    )
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0 and "Exception ignored" not in result.stderr, result.stderr


def test_an_envs_thread_count_does_not_change_the_processs():
    import numba

    before = numba.get_num_threads()
    env = TwoLinkArmObstaclesVectorEnv(num_envs=4, num_threads=1)
    env.reset(seed=0)
    env.step(np.zeros((4, 2), dtype=np.float32))
    assert numba.get_num_threads() == before


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP])
def test_autoresets_use_every_drawn_episode_in_order(mode, monkeypatch):
    # Autoresets take new episodes from pools drawn in batches: a pool's last ones first, none thrown away.
    from arm_nav_env import core
    from arm_nav_env import vector_env as module

    drawn: list[Scenario] = []
    pools: list[int] = []
    draw = core.initial_observed

    def recording(params, specs, rng):
        state, obs, measured = draw(params, specs, rng)
        drawn.extend(state.scenarios)
        pools.append(len(specs))
        return state, obs, measured

    n = 300  # the first truncations come together: one step restarts more than a pool
    env = TwoLinkArmObstaclesVectorEnv(num_envs=n, autoreset_mode=mode, max_episode_steps=40)
    env.reset(seed=4)
    monkeypatch.setattr(module.core, "initial_observed", recording)
    rng = np.random.default_rng(0)
    heading = rng.uniform(-1.5, 1.5, (n, 2))  # each env keeps going one way, so that episodes end
    started: list[Scenario] = []
    restart_now = np.zeros(n, dtype=bool)
    for _ in range(100):
        before = env.scenarios
        _, _, terminated, truncated, _ = env.step(heading + rng.uniform(-0.3, 0.3, (n, 2)))
        done = terminated | truncated
        restarted = done if mode == AutoresetMode.SAME_STEP else restart_now
        after = env.scenarios
        started += [after[row] for row in np.flatnonzero(restarted)]
        assert all(after[row] is before[row] for row in np.flatnonzero(~restarted))
        restart_now = done
    assert len(started) > 3 * module.SCENARIO_POOL and max(pools) > module.SCENARIO_POOL  # big steps too
    assert all(size >= module.SCENARIO_POOL for size in pools)
    # Every drawn episode was used, in the order drawn, but for the rest of the last pool.
    assert len(drawn) - len(started) < pools[-1]
    assert all(a is b for a, b in zip(started, drawn, strict=False))
