"""The functional core through both shells: reward terms, episode ends, autoreset, fresh info, bad input."""

import math
import re

import gymnasium as gym
import numpy as np
import pytest
from extras import needs
from gymnasium.vector import AutoresetMode

import arm_nav_env
from arm_nav_env import (
    PRESETS,
    Scenario,
    TwoLinkArmObstaclesEnv,
    TwoLinkArmObstaclesVectorEnv,
    unpack_observation,
)
from arm_nav_env.observation import layout_table_rows

WEIGHTS = {
    "progress": 2.0,
    "success": 3.0,
    "collision": 5.0,
    "singularity": 7.0,
    "time": 0.011,
    "control": 0.013,
    "proximity": 0.017,
}


def one_step(scenario, action, **kwargs):
    env = TwoLinkArmObstaclesEnv(scenario=scenario, reward_weights=WEIGHTS, **kwargs)
    env.reset(seed=0)
    return env.step(np.asarray(action, dtype=np.float64))


def test_reward_terms_of_a_plain_step_by_hand():
    _, reward, terminated, _, info = one_step("paper-sim1", [0.6, 0.8])
    before, after = math.dist((6, 7), (8, -6)), math.dist((6.06, 7.08), (8, -6))
    expected = {
        "reward_progress": 2.0 * (before - after),
        "reward_success": 0.0,
        "reward_collision": 0.0,
        "reward_singularity": 0.0,
        "reward_time": -0.011,
        "reward_control": -0.013,
        "reward_proximity": 0.0,
    }
    assert not terminated
    for name, value in expected.items():
        assert info[name] == pytest.approx(value, abs=1e-12), name
    assert reward == pytest.approx(sum(expected.values()), abs=1e-12)


def test_success_pays_its_weight_on_entry():
    # 0.25 m from a 0.2 m target: the disk is entered after 0.05 s.
    _, reward, terminated, _, info = one_step(Scenario(start=(6, 7), target=(6, 7.25)), [0.0, 1.0])
    assert terminated and info["termination_reason"] == "success" and info["is_success"] is True
    assert info["time"] == pytest.approx(0.05, abs=1e-9)
    assert info["reward_success"] == 3.0
    assert info["reward_progress"] == pytest.approx(2.0 * 0.05, abs=1e-9)
    assert reward == pytest.approx(3.0 + 0.1 - 0.011 - 0.013, abs=1e-9)


def test_collision_costs_its_weight_and_the_full_proximity_penalty():
    scenario = Scenario(start=(9, 0), target=(-9, 0), obstacles=((9.025, 0, 0.01),))
    _, reward, terminated, _, info = one_step(scenario, [1.0, 0.0])
    assert terminated and info["termination_reason"] == "collision"
    assert info["time"] == pytest.approx(0.015, abs=1e-6)
    assert info["reward_collision"] == -5.0 and info["reward_success"] == 0.0
    assert info["reward_proximity"] == pytest.approx(-0.017, abs=1e-9)  # clearance 0: fully inside the margin
    assert info["reward_progress"] == pytest.approx(-2.0 * 0.015, abs=1e-6)
    assert reward == pytest.approx(-5.0 - 0.017 - 0.03 - 0.011 - 0.013, abs=1e-6)


def test_singularity_costs_its_weight():
    # Radially outwards from |P| = 11.5 m the margin R0 = 0.25 m lies at |P| = 11.997 m.
    _, reward, terminated, _, info = one_step(Scenario(start=(11.5, 0), target=(8, 0)), [1.0, 0.0], dt=1.0)
    r_high = math.sqrt(72 + 72 * math.sqrt(1 - (0.25 / 6) ** 2))
    assert terminated and info["termination_reason"] == "singularity"
    assert info["time"] == pytest.approx(r_high - 11.5, abs=1e-9)
    assert info["singularity_distance"] == pytest.approx(0.25, abs=1e-9)
    assert info["reward_singularity"] == -7.0
    assert reward == pytest.approx(-7.0 - 2.0 * (r_high - 11.5) - 0.011 - 0.013, abs=1e-9)


def greedy(obs):
    f = unpack_observation(obs)
    direction = np.stack([f.to_target_x, f.to_target_y], axis=-1)
    return direction / np.linalg.norm(direction, axis=-1, keepdims=True)


SIM1_STEPS = math.ceil((math.dist((6, 7), (8, -6)) - 0.2) / 0.1)  # 130: the greedy run's success step


def test_terminated_and_truncated_on_the_same_step():
    single = TwoLinkArmObstaclesEnv(scenario="paper-sim1", max_episode_steps=SIM1_STEPS)
    obs, _ = single.reset(seed=0)
    for step in range(1, SIM1_STEPS + 1):
        obs, reward, terminated, truncated, info = single.step(greedy(obs))
        assert (terminated, truncated) == ((True, True) if step == SIM1_STEPS else (False, False))
    assert info["termination_reason"] == "success" and reward > 9.0
    with pytest.raises(gym.error.ResetNeeded, match="ended"):
        single.step(np.zeros(2))

    needs("train")
    from arm_nav_env.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(2, scenario="paper-sim1", max_episode_steps=SIM1_STEPS)
    obs = venv.reset()
    for _ in range(SIM1_STEPS):
        obs, rewards, dones, infos = venv.step(greedy(obs))
    assert dones.all() and np.all(rewards > 9.0)
    for info in infos:
        # Terminated wins: SB3 must not bootstrap from the final observation.
        assert info["TimeLimit.truncated"] is False and info["is_success"] is True


def test_stepping_an_ended_episode_needs_a_reset():
    env = TwoLinkArmObstaclesEnv(
        scenario=Scenario(start=(9, 0), target=(-9, 0), obstacles=((9.025, 0, 0.01),))
    )
    env.reset(seed=0)
    assert env.step(np.array([1.0, 0.0]))[2]
    with pytest.raises(gym.error.ResetNeeded, match=r"ended \(collision\)"):
        env.step(np.array([1.0, 0.0]))
    env = TwoLinkArmObstaclesEnv(scenario="paper-sim1", max_episode_steps=3)
    env.reset(seed=0)
    assert [env.step(np.zeros(2))[3] for _ in range(3)] == [False, False, True]
    with pytest.raises(gym.error.ResetNeeded, match=r"ended \(truncated\)"):
        env.step(np.zeros(2))
    env.reset()
    env.step(np.zeros(2))  # a reset makes it usable again


def test_next_step_autoreset_spends_one_step_on_the_reset():
    vector = TwoLinkArmObstaclesVectorEnv(num_envs=2, scenario="paper-sim1", autoreset_mode="next_step")
    obs, _ = vector.reset(seed=0)
    start = obs.copy()
    for _ in range(SIM1_STEPS):
        obs, rewards, terminated, truncated, info = vector.step(greedy(obs))
    assert terminated.all() and list(info["termination_code"]) == [1, 1]
    assert "final_obs" not in info
    obs, rewards, terminated, truncated, info = vector.step(np.ones((2, 2)))  # actions ignored
    np.testing.assert_array_equal(obs, start)
    assert rewards.tolist() == [0.0, 0.0] and not terminated.any() and not truncated.any()
    assert info["time"].tolist() == [0.0, 0.0] and info["episode_steps"].tolist() == [0, 0]
    terms = [key for key in info if key.startswith("reward_")]
    assert len(terms) == 7 and all(info[key].tolist() == [0.0, 0.0] for key in terms)  # every term earns 0


def test_gymnasium_vector_normalize_observation_runs_in_next_step_mode():
    from gymnasium.wrappers.vector import NormalizeObservation

    env = NormalizeObservation(
        gym.make_vec("TwoLinkArmObstacles-v0", num_envs=4, vectorization_mode="vector_entry_point")
    )
    obs, _ = env.reset(seed=0)
    for _ in range(30):
        obs, *_ = env.step(np.random.default_rng(0).uniform(-1, 1, (4, 2)))
    assert obs.shape == (4, 75) and np.isfinite(obs).all()
    # Gymnasium refuses a SAME_STEP env under it: 1.4 with a ValueError naming NEXT_STEP, 1.2 by an assert.
    with pytest.raises((ValueError, AssertionError), match="NEXT_STEP" if gym.__version__ >= "1.3" else None):
        NormalizeObservation(TwoLinkArmObstaclesVectorEnv(num_envs=2, autoreset_mode=AutoresetMode.SAME_STEP))
    # The mode is each env's own: a SAME_STEP env leaves the next NEXT_STEP env's metadata alone.
    assert TwoLinkArmObstaclesVectorEnv(num_envs=2).metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP


def test_info_arrays_are_fresh_and_masks_are_separate():
    tampered, clean = (TwoLinkArmObstaclesVectorEnv(num_envs=2, scenario="paper-ex1") for _ in range(2))
    for env in (tampered, clean):
        env.reset(seed=0)
    action = np.array([[0.3, 0.4], [0.0, 1.0]])
    _, _, _, _, info = tampered.step(action)
    clean.step(action)
    assert info["_distance"] is not info["_clearance"]
    for _key, value in info.items():
        if isinstance(value, np.ndarray) and value.dtype != object:
            value[...] = 0
    second_tampered, second_clean = tampered.step(action), clean.step(action)
    np.testing.assert_array_equal(second_tampered[0], second_clean[0])
    np.testing.assert_array_equal(second_tampered[1], second_clean[1])


def test_stale_obstacle_slots_do_not_survive_a_reset_with_fewer_obstacles():
    vector = TwoLinkArmObstaclesVectorEnv(num_envs=2)
    vector.reset(seed=0, options={"scenario": "paper-ex2"})
    obs, info = vector.reset(seed=0, options={"scenario": "paper-ex1"})
    fresh_obs, fresh_info = TwoLinkArmObstaclesVectorEnv(num_envs=2).reset(
        seed=0, options={"scenario": "paper-ex1"}
    )
    np.testing.assert_array_equal(obs, fresh_obs)
    np.testing.assert_array_equal(info["clearance"], fresh_info["clearance"])
    fields = unpack_observation(obs)
    assert fields.obstacle_present[:, 1:].sum() == 0 and fields.obstacle_x[:, 1:].sum() == 0


def test_a_refused_vector_reset_changes_nothing():
    vector, twin = TwoLinkArmObstaclesVectorEnv(num_envs=2), TwoLinkArmObstaclesVectorEnv(num_envs=2)
    for env in (vector, twin):
        env.reset(seed=3, options={"scenario": ["paper-ex1", "paper-sim1"]})
    bad = Scenario(start=(8, -5), target=(5, 8), obstacles=((8.0, -5.0, 0.3),))  # the arm starts inside it
    with pytest.raises(ValueError, match=r"scenario\[1\]\.start"):
        vector.reset(options={"scenario": ["paper-ex2", bad]})
    assert vector.scenarios == [PRESETS["paper-ex1"], PRESETS["paper-sim1"]]
    action = np.array([[0.3, 0.4], [0.0, 1.0]])
    a, b = vector.step(action), twin.step(action)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert list(a[4]["termination_code"]) == [0, 0]


def test_a_nan_in_a_large_batch_names_the_row_briefly():
    vector = TwoLinkArmObstaclesVectorEnv(num_envs=4096)
    vector.reset(seed=0)
    actions = np.zeros((4096, 2))
    actions[1234, 1] = math.nan
    with pytest.raises(ValueError, match=re.escape("actions[1234] = [0.0, nan]")) as error:
        vector.step(actions)
    assert len(str(error.value)) < 200


@pytest.mark.parametrize("huge", [[1e200, 1e200], [3e38, 3e38]])
def test_huge_finite_actions_are_clipped_to_unit_norm(huge):
    a, b = TwoLinkArmObstaclesEnv(scenario="paper-sim1"), TwoLinkArmObstaclesEnv(scenario="paper-sim1")
    a.reset(seed=0)
    b.reset(seed=0)
    a.step(np.array(huge))
    b.step(np.array([math.sqrt(0.5), math.sqrt(0.5)]))
    assert a.end_effector == pytest.approx(b.end_effector, abs=1e-12)
    assert a.end_effector == pytest.approx((6 + 0.1 * math.sqrt(0.5), 7 + 0.1 * math.sqrt(0.5)))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"v_max": 1e300}, r"v_max \* dt"),
        ({"v_max": 1e155}, r"v_max \* dt"),
        ({"v_max": 300.0}, r"v_max \* dt = 30 m"),
        ({"enforce_assumption_1": "False"}, "enforce_assumption_1 must be True or False"),
        ({"l1": True}, "l1 must be a real number"),
        ({"dt": None}, "dt must be a real number"),
        ({"v_max": "1"}, "v_max must be a real number"),
        ({"min_random_obstacles": 1.7}, "min_random_obstacles must be an int"),
        ({"max_obstacles": 2.0}, "max_obstacles must be an int"),
        ({"reward_weights": 0}, "reward_weights must be a RewardWeights"),
        ({"reward_weights": {"prgress": 1.0}}, r"unknown keys \['prgress'\]"),
        ({"reward_weights": {"success": "10"}}, "reward_weights.success must be a real number"),
        ({"singularity_margin": 0.0}, "singularity_margin must be > 0"),
        ({"max_episode_steps": 0}, "max_episode_steps must be >= 1"),
        ({"min_random_obstacles": 3, "max_random_obstacles": 2}, "min_random_obstacles=3 exceeds"),
    ],
)
def test_bad_parameters_name_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        TwoLinkArmObstaclesEnv(**kwargs)
    with pytest.raises(ValueError, match=message):
        TwoLinkArmObstaclesVectorEnv(num_envs=2, **kwargs)


def test_autoreset_mode_is_checked():
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        TwoLinkArmObstaclesVectorEnv(num_envs=2, autoreset_mode="eventually")
    with pytest.raises(ValueError, match="DISABLED"):
        TwoLinkArmObstaclesVectorEnv(num_envs=2, autoreset_mode=AutoresetMode.DISABLED)


def test_tiny_arms_get_random_scenarios_scaled_to_them():
    env = TwoLinkArmObstaclesEnv(l1=1.0, l2=1.0)
    for seed in range(10):
        _obs, info = env.reset(seed=seed)
        assert 0 < info["distance"] <= 4.0 and env.scenario.target_radius == pytest.approx(0.2 / 6)
        assert all(r <= 1.0 / 6 + 1e-12 for _, _, r in env.scenario.obstacles)
    vector = TwoLinkArmObstaclesVectorEnv(num_envs=64, l1=1.0, l2=1.0)
    vector.reset(seed=0)
    vector.step(np.zeros((64, 2)))


@pytest.mark.parametrize(
    "make", [lambda: TwoLinkArmObstaclesEnv(), lambda: TwoLinkArmObstaclesVectorEnv(num_envs=2)]
)
def test_both_shells_need_a_reset_first(make):
    env = make()
    for use in (
        lambda: env.joint_angles,
        lambda: env.end_effector,
        lambda: env.step(np.zeros(env.action_space.shape)),
    ):
        with pytest.raises(gym.error.ResetNeeded):
            use()


def test_no_trail_is_kept_without_rendering():
    env = TwoLinkArmObstaclesEnv(scenario="paper-ex2")
    env.reset(seed=0)
    for _ in range(200):
        env.step(np.zeros(2))
    assert env._trails == []


def test_the_docstring_table_is_the_observation_layout():
    rows = []
    section = TwoLinkArmObstaclesEnv.__doc__.split("## Observation Space")[1].split("## Rewards")[0]
    for line in section.splitlines():
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if len(cells) == 5 and re.fullmatch(r"\d+( \+ 7k)?", cells[0]):
            rows.append(tuple(cells))
    assert rows == layout_table_rows()
    low, high = (
        TwoLinkArmObstaclesEnv().observation_space.low,
        TwoLinkArmObstaclesEnv().observation_space.high,
    )
    assert (low[4], high[4], low[8], high[8], high[11]) == (-12, 12, 0, 24, 6)  # -L, L, 0, 2L, l2
    assert (low[19 + 4], high[19 + 4], high[-1]) == (-12, 48, 48)  # slot clearance -L..4L, away y 4L


def test_episode_metrics_accumulate_in_info():
    env = TwoLinkArmObstaclesEnv(scenario="paper-sim1")
    env.reset(seed=0)
    total = 0.0
    for _ in range(10):
        _, reward, _, _, info = env.step(np.array([0.6, 0.8]))
        total += reward
    assert info["episode_steps"] == 10 and info["episode_path_length"] == pytest.approx(1.0)
    assert info["episode_return"] == pytest.approx(total) and info[
        "episode_mean_action_norm"
    ] == pytest.approx(1.0)
    assert arm_nav_env.MAX_EPISODE_STEPS == 1000


def test_singularity_at_the_inner_edge_when_folding():
    # Straight at the base from |P| = 1 m: R0 = 0.25 m at |P| = 0.25 m (l1 = l2).
    _, _, terminated, _, info = one_step(Scenario(start=(1.0, 0.0), target=(8, 0)), [-1.0, 0.0], dt=1.0)
    r_low = math.sqrt(72 - 72 * math.sqrt(1 - (0.25 / 6) ** 2))  # |P|² = 2·36 (1 − cos θ2)
    assert terminated and info["termination_reason"] == "singularity"
    assert info["time"] == pytest.approx(1.0 - r_low, abs=1e-9)
    assert info["singularity_distance"] == pytest.approx(0.25, abs=1e-9)


def test_proximity_and_control_scale_as_written():
    # Half speed past an obstacle: the step ends inside the 0.25 m margin, not touching.
    scenario = Scenario(start=(8.0, -3.0), target=(8.0, 3.0), obstacles=((8.5, -2.0, 0.3),))
    env = TwoLinkArmObstaclesEnv(scenario=scenario, reward_weights=WEIGHTS, safety_margin=0.5)
    env.reset(seed=0)
    for _ in range(20):
        _, _, terminated, _, info = env.step(np.array([0.0, 0.5]))
        if 0.0 < info["clearance"] < 0.5:
            break
    assert not terminated and 0.0 < info["clearance"] < 0.5
    assert info["reward_proximity"] == pytest.approx(-0.017 * (1.0 - info["clearance"] / 0.5), abs=1e-12)
    assert info["reward_control"] == pytest.approx(-0.013 * 0.25, abs=1e-12)


def test_episode_metrics_of_a_short_last_step_and_a_faster_arm():
    # v_max = 2 and half actions: 1 m/s, 0.1 m a step; the disk's edge is 0.25 m away,
    # entered 0.05 s into the third step.
    env = TwoLinkArmObstaclesEnv(scenario=Scenario(start=(6, 7), target=(6, 7.45)), v_max=2.0)
    env.reset(seed=0)
    steps = [env.step(np.array([0.0, 0.5])) for _ in range(3)]
    info = steps[-1][4]
    assert [step[2] for step in steps] == [False, False, True] and info["termination_reason"] == "success"
    assert info["time"] == pytest.approx(0.25, abs=1e-9)
    assert info["episode_path_length"] == pytest.approx(0.25, abs=1e-9)
    assert info["episode_mean_action_norm"] == pytest.approx(0.5)
    assert info["episode_steps"] == 3


def test_episode_cost_counts_the_steps_inside_the_margin():
    scenario = Scenario(start=(8.0, -3.0), target=(8.0, 3.0), obstacles=((8.0, 0.0, 0.3),))
    env = TwoLinkArmObstaclesEnv(scenario=scenario)
    env.reset(seed=0)
    inside = 0
    for _ in range(40):
        _, _, terminated, _, info = env.step(np.array([0.0, 1.0]))
        inside += info["cost"]
        assert info["episode_cost"] == inside
        if terminated:
            break
    assert inside >= 2


def test_no_step_limit_never_truncates():
    env = TwoLinkArmObstaclesEnv(scenario="paper-ex2", max_episode_steps=None)
    env.reset(seed=0)
    assert not any(env.step(np.zeros(2))[3] for _ in range(1500))
    vector = TwoLinkArmObstaclesVectorEnv(num_envs=2, scenario="paper-ex2", max_episode_steps=None)
    vector.reset(seed=0)
    assert not any(vector.step(np.zeros((2, 2)))[3].any() for _ in range(1100))


def test_an_arm_already_touching_stops_at_once():
    from arm_nav_env.collision import first_contact_time_scalar

    obstacles = np.array([[8.0, 0.5, 0.5]])  # the end-effector at (8, 0) touches it
    t = first_contact_time_scalar(1.0, 8.0, 0.0, 1.0, 0.0, 0.1, 0.0, obstacles, 0, 0, 1, 0.0, 6.0, 6.0, 0.04)
    assert t == 0.0


def test_many_bad_rows_are_summarised_and_a_single_env_names_its_scenario():
    vector = TwoLinkArmObstaclesVectorEnv(num_envs=16)
    vector.reset(seed=0)
    actions = np.zeros((16, 2))
    actions[[1, 3, 5, 7, 9, 11, 13], 0] = math.inf
    with pytest.raises(ValueError) as error:
        vector.step(actions)
    message = str(error.value)
    assert message.count("actions[") == 5 and message.endswith("actions[9] = [inf, 0.0] and 2 more rows")
    env = TwoLinkArmObstaclesEnv()
    bad = Scenario(start=(8, -5), target=(5, 8), obstacles=((8.0, -5.0, 0.3),))
    with pytest.raises(ValueError, match=r"^scenario\.start=\(8\.0, -5\.0\) puts the arm in collision"):
        env.reset(seed=0, options={"scenario": bad})


def test_observation_direction_and_empty_slots_and_the_first_steps_metrics():
    # 0.25 m below the target: the unit direction is exactly up, whatever the distance.
    env = TwoLinkArmObstaclesEnv(
        scenario=Scenario(start=(6, 7), target=(6, 7.25), obstacles=((9.0, 5.0, 0.5),))
    )
    obs, info = env.reset(seed=0)
    fields = unpack_observation(obs)
    assert (fields.target_direction_x, fields.target_direction_y) == pytest.approx((0.0, 1.0), abs=1e-6)
    assert (
        fields.obstacle_away_x[1:].tolist() == [0.0] * 7 and fields.obstacle_away_y[1:].tolist() == [0.0] * 7
    )
    clearances = [info["clearance"]]
    _, _, _, _, info = env.step(np.array([0.3, 0.0]))
    assert info["episode_steps"] == 1 and info["episode_mean_action_norm"] == pytest.approx(0.3)
    clearances.append(info["clearance"])
    for _ in range(5):
        _, _, _, _, info = env.step(np.array([0.3, -0.4]))
        clearances.append(info["clearance"])
    assert info["episode_min_clearance"] == pytest.approx(min(clearances), abs=1e-12)


def test_a_transition_refuses_a_non_finite_action_in_any_row_of_a_batch():
    from arm_nav_env import core

    params = core.EnvParams(scenario="paper-ex1")
    state = core.initial(params, ["paper-ex1"] * 3, np.random.default_rng(0))
    for row in range(3):
        actions = np.zeros((3, 2))
        actions[row, 1] = np.inf
        with pytest.raises(ValueError, match=rf"actions\[{row}\] = \[0.0, inf\]"):
            core.transition(params, state, actions)
    assert core.transition(params, state, np.zeros((3, 2)))[1].reward == pytest.approx([-0.01] * 3)


def test_an_action_of_norm_between_one_and_two_is_clipped_to_v_max():
    from arm_nav_env import core

    params = core.EnvParams(scenario="paper-sim1", v_max=2.0)
    state = core.initial(params, ["paper-sim1"], np.random.default_rng(0))
    after, _ = core.transition(params, state, np.array([[0.9, 1.2]]))  # |a| = 1.5
    assert after.path_length[0] == pytest.approx(2.0 * 0.1)  # v_max dt, not 1.5 v_max dt
    assert (after.x[0] - 6.0, after.y[0] - 7.0) == pytest.approx((0.12, 0.16))


def test_actions_at_the_unit_circle_move_exactly_as_their_norm_scales_them():
    # Only an action of norm above 1 is scaled, by 1 / hypot; the kernel skips hypot where the sum of squares
    # shows the norm is below 1, so actions within rounding of the unit circle, on both sides, are where
    # that shortcut could go wrong. Free steps from paper-sim1's start: the end-effector moves by u dt exactly.
    from arm_nav_env import core

    rng = np.random.default_rng(7)
    below, above = np.nextafter(1.0, 0.0), np.nextafter(1.0, 2.0)
    norms = [0.5, 1.0 - 1e-6, 1.0 - 5e-10, 1.0 - 1e-12, below, 1.0, above, 1.0 + 1e-12, 1.5, 1e200]
    norms += list(1.0 + rng.uniform(-1e-9, 1e-9, 200)) + list(1.0 + rng.uniform(-4e-16, 4e-16, 200))
    angles = rng.uniform(-math.pi, math.pi, len(norms))
    actions = np.column_stack([np.multiply(norms, np.cos(angles)), np.multiply(norms, np.sin(angles))])
    actions[:4] = [[0.6, 0.8], [0.8, -0.6], [1.0, 0.0], [0.0, -1.0]]  # norm 1 within a rounding or exactly
    params = core.EnvParams(scenario="paper-sim1", v_max=2.0)
    state = core.initial(params, ["paper-sim1"] * len(actions), rng)
    after, _ = core.transition(params, state, actions)
    inside = scaled = 0
    for row, (a1, a2) in enumerate(actions.tolist()):
        size = float(np.hypot(a1, a2))
        if size < 1.0 - 1e-15:  # plainly inside: moved at v_max times the action, bit for bit
            inside += 1
            assert after.x[row] == 6.0 + a1 * 2.0 * 0.1 and after.y[row] == 7.0 + a2 * 2.0 * 0.1, (a1, a2)
        else:  # on or outside: scaled to norm 1 (to 2 ulps of x, y: another libm may round hypot apart)
            scaled += size > 1.0
            scale = 2.0 / size if size > 1.0 else 2.0
            expected = (6.0 + a1 * scale * 0.1, 7.0 + a2 * scale * 0.1)
            assert (after.x[row], after.y[row]) == pytest.approx(expected, rel=0, abs=2e-15), (a1, a2)
    assert inside > 80 and scaled > 150  # both sides of the circle are tested


def test_replace_rows_writes_into_the_state_only_in_place():
    from arm_nav_env import core

    params = core.EnvParams(scenario="random")
    state = core.initial(params, ["random"] * 5, np.random.default_rng(0))
    part = core.initial(params, ["random"] * 2, np.random.default_rng(1))
    before_scenarios, before_arm = state.scenarios, state.arm.copy()
    rows = np.array([3, 1])

    copied = core.replace_rows(state, rows, part)
    assert state.scenarios is before_scenarios and np.array_equal(state.arm, before_arm)
    assert isinstance(copied.scenarios, tuple)
    old, new = before_scenarios, part.scenarios
    expected = [old[0], new[1], old[2], new[0], old[4]]
    assert all(a is b for a, b in zip(copied.scenarios, expected, strict=True))
    assert np.array_equal(copied.arm[[3, 1]], part.arm)
    assert np.array_equal(copied.arm[[0, 2, 4]], before_arm[[0, 2, 4]])

    written = core.replace_rows(state, rows, part, in_place=True)
    assert written.arm is state.arm and np.array_equal(state.arm, copied.arm)
    assert list(written.scenarios) == list(copied.scenarios)
    again = core.replace_rows(written, np.array([0]), core.select_rows(part, slice(0, 1)), in_place=True)
    assert again.scenarios is written.scenarios  # the list is written into, not rebuilt
    assert again.scenarios[0] is part.scenarios[0] and written.scenarios[0] is part.scenarios[0]


def test_a_steps_report_equals_its_parts_and_its_terms_sum_to_the_reward():
    from arm_nav_env import core

    params = core.EnvParams(reward_weights=WEIGHTS, max_episode_steps=3)
    state = core.initial(params, ["paper-ex1", "random", "random"], np.random.default_rng(4))
    actions = np.array([[0.6, -0.8], [1.0, 0.0], [0.0, 0.0]])
    for _ in range(3):
        state, transition, _, measured = core.step(params, state, actions)
        terminated, truncated, info = core.step_report(params, state, transition, measured)
        np.testing.assert_array_equal(terminated, core.terminal(params, state))
        np.testing.assert_array_equal(truncated, core.truncated(params, state))
        separate = {**core.info(params, state, measured), **transition.terms}
        assert list(info) == list(separate)
        for key, value in separate.items():
            assert info[key].dtype == value.dtype and np.array_equal(info[key], value), key
        terms = np.sum([info[key] for key in core.REWARD_TERMS], axis=0)
        np.testing.assert_allclose(terms, transition.reward, rtol=0, atol=1e-12)
        assert any(np.any(info[key] != 0.0) for key in core.REWARD_TERMS if key != "reward_time")
    assert truncated.all()  # the third step reaches max_episode_steps
