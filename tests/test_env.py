"""The single env: API conformance, determinism, episode ends, reward terms, bad input."""

import math
import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from extras import needs
from gymnasium.utils.env_checker import check_env
from test_geometry import link2_closest_point

import arm_nav_env
from arm_nav_env import Scenario, TwoLinkArmObstaclesEnv, unpack_observation
from arm_nav_env.core import REWARD_TERMS

ENV_ID = "TwoLinkArmObstacles-v0"


def greedy_action(obs):
    """Full speed straight at the target."""
    fields = unpack_observation(obs)
    direction = np.array([fields.to_target_x, fields.to_target_y])
    return (direction / np.linalg.norm(direction)).astype(np.float32)


def run_episode(env, policy, seed=0, options=None):
    obs, info = env.reset(seed=seed, options=options)
    observations, rewards, infos = [obs], [], [info]
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        observations.append(obs)
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            return np.array(observations), np.array(rewards), infos, terminated, truncated


def test_registration_and_fresh_interpreter_make():
    assert ENV_ID in arm_nav_env.ENV_IDS
    spec = gym.spec(ENV_ID)
    assert spec.max_episode_steps == arm_nav_env.MAX_EPISODE_STEPS
    code = (
        "import gymnasium as gym; env = gym.make('arm_nav_env:TwoLinkArmObstacles-v0'); "
        "print(env.reset(seed=0)[0].shape)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "(75,)"


@pytest.mark.parametrize("env_id", arm_nav_env.ENV_IDS)
def test_made_env_enforces_reset_order_itself(env_id):
    # gym.make adds no OrderEnforcing (registered with order_enforce=False): the env must refuse alone.
    needs("render")
    env = gym.make(env_id, render_mode="rgb_array")
    wrapper = env
    while isinstance(wrapper, gym.Wrapper):
        assert not isinstance(wrapper, gym.wrappers.OrderEnforcing)
        wrapper = wrapper.env
    with pytest.raises(gym.error.ResetNeeded, match="reset"):
        env.step(env.action_space.sample())
    with pytest.raises(gym.error.ResetNeeded, match="reset"):
        env.render()
    env.reset(seed=0)
    assert env.render().shape[2] == 3
    assert not any(env.step(np.zeros(env.action_space.shape, dtype=np.float32))[2:4])


@pytest.mark.parametrize("scenario", ["random", "paper-sim1", "paper-ex1", "paper-ex2"])
def test_gymnasium_check_env_passes_without_warnings(scenario):
    needs("render")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(ENV_ID, scenario=scenario).unwrapped)
        check_env(gym.make(ENV_ID, scenario=scenario, render_mode="rgb_array").unwrapped)


def test_sb3_check_env_passes_without_warnings():
    needs("train")
    import stable_baselines3.common.env_checker as sb3_checker

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(TwoLinkArmObstaclesEnv(), warn=True)


def test_same_seed_gives_identical_rollouts():
    def rollout(seed):
        env = gym.make(ENV_ID)
        env.action_space.seed(seed)
        return run_episode(env, lambda _obs: env.action_space.sample(), seed=seed)

    first, again, other = rollout(3), rollout(3), rollout(4)
    np.testing.assert_array_equal(first[0], again[0])
    np.testing.assert_array_equal(first[1], again[1])
    assert first[0].shape != other[0].shape or not np.array_equal(first[0], other[0])


def test_pickle_round_trip_continues_identically():
    needs("render")
    env = TwoLinkArmObstaclesEnv(render_mode="rgb_array")
    env.reset(seed=11)
    env.render()  # a renderer exists now; pickling must drop it
    for _ in range(5):
        env.step(np.array([0.3, -0.4], dtype=np.float32))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(20):
        action = np.array([0.5, 0.2], dtype=np.float32)
        a, b = env.step(action), clone.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]
    assert clone.render().shape == (600, 600, 3)
    env.close()
    clone.close()


def test_random_actions_never_give_nan_or_leave_the_observation_space():
    env = gym.make(ENV_ID)
    space = env.observation_space
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.5, 1.5, size=(100_000, 2)).astype(np.float32)
    low, high = space.low, space.high
    reasons = set()
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        if not (np.all(obs >= low) and np.all(obs <= high)) or not math.isfinite(reward):
            pytest.fail(f"bad step: obs={obs} reward={reward} info={info}")
        if terminated or truncated:
            reasons.add(info.get("termination_reason", "truncated"))
            obs, _ = env.reset()
    assert {"collision", "singularity"} <= reasons


def test_observation_holds_the_state_and_unpacks():
    env = TwoLinkArmObstaclesEnv(scenario="paper-ex1")
    obs, info = env.reset(seed=0)
    fields = unpack_observation(obs)
    theta1, theta2 = env.joint_angles
    assert fields.theta1 == pytest.approx(theta1, abs=1e-6)
    assert fields.theta2 == pytest.approx(theta2, abs=1e-6)
    assert (fields.end_effector_x, fields.end_effector_y) == pytest.approx((8.0, -5.0), abs=1e-5)
    assert (fields.target_x, fields.target_y, fields.start_x, fields.start_y) == pytest.approx((5, 8, 8, -5))
    assert fields.obstacle_present.tolist() == [1.0] + [0.0] * 7
    assert (fields.obstacle_x[0], fields.obstacle_y[0], fields.obstacle_radius[0]) == pytest.approx(
        (6, 4, 0.8)
    )
    assert fields.distance == pytest.approx(info["distance"], rel=1e-6)
    assert fields.singularity_distance == pytest.approx(info["singularity_distance"], rel=1e-6)
    # The away vector runs from the centre to link 2's closest point: its norm is clearance + r.
    x_star, y_star, _ = link2_closest_point(theta1, theta2, 6.0, 6.0, 6.0, 4.0)
    assert (fields.obstacle_away_x[0], fields.obstacle_away_y[0]) == pytest.approx(
        (x_star - 6, y_star - 4), abs=1e-5
    )
    away = math.hypot(fields.obstacle_away_x[0], fields.obstacle_away_y[0])
    assert away == pytest.approx(fields.obstacle_clearance[0] + 0.8, abs=1e-5)
    assert fields.obstacle_away_x[1:].tolist() == [0.0] * 7
    batch = unpack_observation(np.stack([obs, obs]))
    assert batch.obstacle_x.shape == (2, 8)
    with pytest.raises(ValueError, match="shape"):
        unpack_observation(obs[:-1])


def test_greedy_policy_reaches_the_target_in_simulation_1():
    env = gym.make(ENV_ID, scenario="paper-sim1")
    _, rewards, infos, terminated, truncated = run_episode(env, greedy_action)
    last = infos[-1]
    assert terminated and not truncated
    assert last["termination_reason"] == "success" and last["is_success"]
    assert last["distance"] <= 0.2 + 1e-9
    # 13.153 m at 1 m/s with the entry solved exactly: 13.153 − 0.2 s of motion.
    assert last["time"] == pytest.approx(math.dist((6, 7), (8, -6)) - 0.2, abs=1e-6)  # float32 action
    assert len(rewards) == math.ceil((math.dist((6, 7), (8, -6)) - 0.2) / 0.1)


def test_straight_action_into_the_example_1_obstacle_ends_in_collision():
    env = TwoLinkArmObstaclesEnv(scenario="paper-ex1")
    env.reset(seed=0)
    direction = np.array([6.0 - 8.0, 4.0 - (-5.0)])
    action = (direction / np.linalg.norm(direction)).astype(np.float32)
    for _ in range(200):
        _, reward, terminated, _, info = env.step(action)
        if terminated:
            break
    assert info["termination_reason"] == "collision"
    # Stopped at the first contact, not inside the obstacle: link 2 touches the
    # disk before the end-effector would, after √85 − 0.8 m at 1 m/s.
    assert 0.0 <= info["clearance"] <= 1e-6
    assert 7.0 < info["time"] < math.sqrt(85.0) - 0.8
    assert reward < -9.0


def test_collision_inside_one_step_is_not_tunnelled():
    # With dt = 3 s one step moves the end-effector 3 m: start and end are both
    # clear of the 0.3 m obstacle between them, but the arm sweeps through it.
    scenario = Scenario(start=(8.0, -3.0), target=(8.0, 3.0), obstacles=((8.0, 0.0, 0.3),))
    env = TwoLinkArmObstaclesEnv(scenario=scenario, dt=3.0, v_max=1.0)
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(np.array([0.0, 1.0], dtype=np.float32))
    assert terminated and info["termination_reason"] == "collision"
    assert info["time"] < 3.0
    assert env.end_effector[1] < 0.0


def test_driving_outwards_ends_in_singularity():
    env = TwoLinkArmObstaclesEnv(scenario="paper-sim1")
    env.reset(seed=0)
    radial = np.array([6.0, 7.0]) / math.hypot(6.0, 7.0)
    for _ in range(100):
        _, _, terminated, _, info = env.step(radial.astype(np.float32))
        if terminated:
            break
    assert info["termination_reason"] == "singularity"
    assert info["singularity_distance"] == pytest.approx(0.25, abs=1e-6)


def test_zero_action_is_truncated_by_the_time_limit():
    env = gym.make(ENV_ID, scenario="paper-ex2")
    _, _, infos, terminated, truncated = run_episode(env, lambda _obs: np.zeros(2, dtype=np.float32))
    assert truncated and not terminated
    assert len(infos) == arm_nav_env.MAX_EPISODE_STEPS + 1
    assert "termination_reason" not in infos[-1] and infos[-1]["termination_code"] == 0


def test_info_and_reward_terms():
    env = TwoLinkArmObstaclesEnv(scenario="paper-ex1", reward_weights={"time": 0.5})
    _, info = env.reset(seed=0)
    for key in (
        "is_success",
        "termination_code",
        "distance",
        "clearance",
        "singularity_distance",
        "lyapunov",
        "cost",
    ):
        assert key in info
    assert info["lyapunov"] == pytest.approx(0.5 * info["distance"] ** 2)
    _, reward, _, _, info = env.step(np.array([0.0, 1.0], dtype=np.float32))
    assert reward == pytest.approx(sum(info[name] for name in REWARD_TERMS))
    assert info["reward_time"] == -0.5
    assert set(REWARD_TERMS) <= set(info)
    assert isinstance(reward, float)


def test_cost_flags_the_safety_margin():
    scenario = Scenario(start=(8.0, -3.0), target=(8.0, 3.0), obstacles=((8.0, 0.0, 0.3),))
    env = TwoLinkArmObstaclesEnv(scenario=scenario)
    _, info = env.reset(seed=0)
    assert info["cost"] == 0.0
    costs = []
    for _ in range(40):
        _, _, terminated, _, info = env.step(np.array([0.0, 1.0], dtype=np.float32))
        costs.append((info["clearance"], info["cost"]))
        if terminated:
            break
    assert all(cost == float(clearance < 0.25) for clearance, cost in costs)
    assert any(cost == 1.0 for _, cost in costs)


def test_reset_option_overrides_the_scenario_for_one_episode():
    env = TwoLinkArmObstaclesEnv(scenario="paper-sim1")
    env.reset(seed=0, options={"scenario": "paper-ex1"})
    assert env.scenario == arm_nav_env.PRESETS["paper-ex1"]
    env.reset()
    assert env.scenario == arm_nav_env.PRESETS["paper-sim1"]
    with pytest.raises(ValueError, match="unknown keys"):
        env.reset(options={"scenery": "paper-ex1"})


@pytest.mark.parametrize("bad", [[math.nan, 0.0], [0.0, math.inf]])
def test_non_finite_action_raises(bad):
    env = TwoLinkArmObstaclesEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be finite"):
        env.step(np.array(bad, dtype=np.float32))


def test_wrong_action_shape_raises():
    env = TwoLinkArmObstaclesEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(2,\)"):
        env.step(np.zeros(3, dtype=np.float32))


def test_large_actions_are_clipped_to_unit_norm():
    a, b = TwoLinkArmObstaclesEnv(scenario="paper-sim1"), TwoLinkArmObstaclesEnv(scenario="paper-sim1")
    a.reset(seed=0)
    b.reset(seed=0)
    a.step(np.array([3.0, 4.0], dtype=np.float32))
    b.step(np.array([0.6, 0.8], dtype=np.float32))
    assert a.end_effector == pytest.approx(b.end_effector)
    assert a.end_effector == pytest.approx((6.06, 7.08))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"scenario": "paper-ex9"}, "scenario must be"),
        ({"l1": -1.0}, "l1 must be > 0"),
        ({"dt": 0.0}, "dt must be"),
        ({"singularity_margin": 7.0}, "singularity_margin"),
        ({"max_obstacles": 0}, "max_obstacles"),
        ({"max_random_obstacles": 9}, "max_random_obstacles"),
        ({"reward_weights": {"progress": math.nan}}, "reward_weights.progress must be finite"),
        ({"render_mode": "ascii"}, "render_mode"),
        (
            {"scenario": Scenario(start=(8, -5), target=(5, 8), obstacles=((30.0, 0.0, 1.0),))},
            "observation bounds",
        ),
        ({"scenario": "paper-ex2", "max_obstacles": 2}, "max_obstacles=2"),
    ],
)
def test_bad_constructor_arguments_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        TwoLinkArmObstaclesEnv(**kwargs)


def test_properties_require_reset():
    env = TwoLinkArmObstaclesEnv()
    with pytest.raises(gym.error.ResetNeeded):
        _ = env.joint_angles
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(2, dtype=np.float32))


@pytest.mark.parametrize(
    "action",
    [
        [0.3, -0.4],
        (0.3, -0.4),
        np.array([0.3, -0.4], dtype=np.float32),
        np.array([0.3, -0.4], dtype=np.float16),
        np.array([0.3, -0.4], dtype=np.longdouble),
        np.array([1, -1], dtype=np.int8),
    ],
    ids=["list", "tuple", "float32", "float16", "longdouble", "int8"],
)
def test_every_real_action_kind_steps_as_its_float64_value(action):
    # The step checks float32/float64 arrays cheaply and everything else through the full check.
    env, reference = TwoLinkArmObstaclesEnv(), TwoLinkArmObstaclesEnv()
    env.reset(seed=5)
    reference.reset(seed=5)
    as_float64 = np.asarray(action).astype(np.float64)
    for _ in range(3):
        got, expected = env.step(action), reference.step(as_float64)
        np.testing.assert_array_equal(got[0], expected[0])
        assert got[1:] == expected[1:]


def test_a_refused_action_changes_nothing():
    env, reference = TwoLinkArmObstaclesEnv(), TwoLinkArmObstaclesEnv()
    for e in (env, reference):
        e.reset(seed=2)
        e.step(np.array([0.5, 0.1], dtype=np.float32))
    for bad in (np.array([np.nan, 0.0], dtype=np.float32), np.array([0.0, np.inf])):
        with pytest.raises(ValueError, match=r"action must be finite: action\[0\]"):
            env.step(bad)
    for _ in range(5):
        got, expected = (
            env.step(np.array([0.2, 0.6], dtype=np.float32)),
            reference.step(np.array([0.2, 0.6], dtype=np.float32)),
        )
        np.testing.assert_array_equal(got[0], expected[0])
        assert got[1:] == expected[1:]
