"""The paper's controller: hand-evaluated eq. (5), variants, batching, and the paper's simulations."""

import math

import gymnasium as gym
import numpy as np
import pytest

import arm_nav_env
from arm_nav_baselines.lyapunov import LyapunovPolicy, avoidance_sum, lyapunov_velocity
from arm_nav_baselines.reproduce import simulate_continuous, simulate_env
from arm_nav_env import Scenario, core
from arm_nav_env.kinematics import elbow_position, forward_kinematics, inverse_kinematics

L1 = L2 = 6.0
D_MAX = 1.0


def observation_at(point, scenario):
    """The env's observation with the end-effector at ``point`` in ``scenario``."""
    env = gym.make("TwoLinkArmObstacles-v0", scenario=scenario).unwrapped
    _obs, _ = env.reset(seed=0)
    theta1, theta2 = inverse_kinematics(*point, L1, L2)
    assert forward_kinematics(theta1, theta2, L1, L2) == pytest.approx(point)
    state = moved_to(env.params, env._state, *point)
    assert state.theta2[0] == pytest.approx(theta2) and math.dist(
        point, state.batch.target[0]
    ) == pytest.approx(state.distance[0])
    return core.observation(env.params, state)[0], (float(theta1), float(theta2))


def moved_to(params, state, x, y):
    """``state`` (one row) with the end-effector placed at ``(x, y)`` and measured there; start and metrics kept."""
    a = core.ARM.index
    arm = state.arm.copy()
    arm[0, a.x], arm[0, a.y] = x, y
    arm[:, a.theta1], arm[:, a.theta2] = inverse_kinematics(arm[:, a.x], arm[:, a.y], params.l1, params.l2)
    arm[0, a.distance] = math.dist((x, y), state.batch.target[0])
    obs, measured = np.empty((1, params.observation_size), np.float32), np.empty((core.INFO.size, 1))
    core.start_rows(params.constants, state.batch.table, arm, True, obs, measured, 0, 1)  # measure=True
    return core.State(state.scenarios, state.batch, arm)


def paper_u(point, target, start, s, v0=1.0):
    """Eq. (5) with the corrected u2 sign, evaluated by hand."""
    (x, y), (p1, p2) = point, target
    d0 = math.dist(start, target)
    gain = v0 / (d0 * math.sqrt(1 + s * s))
    return gain * ((p1 - x) - (p2 - y) * s), gain * ((p2 - y) + (p1 - x) * s)


def point_segment_distance(p, a, b):
    a, b, p = map(np.asarray, (a, b, p))
    t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0, 1)
    return float(np.linalg.norm(a + t * (b - a) - p))


def test_no_obstacle_in_range_goes_straight_at_the_target():
    scenario = Scenario(start=(8, -5), target=(5, 8), obstacles=((-9.0, 0.0, 0.5),))
    policy = LyapunovPolicy()
    obs, _ = observation_at((7.0, -1.0), scenario)
    u = policy.velocity(obs)
    assert u == pytest.approx(paper_u((7.0, -1.0), (5, 8), (8, -5), 0.0), rel=1e-5)


@pytest.mark.parametrize(
    ("point", "target", "expected_beta"),
    [
        # f_l = y p1 − x p2: at (7, 2) towards (5, 8), f = 10 − 56 < 0 so β = +1.
        ((7.0, 2.0), (5.0, 8.0), 1.0),
        # Towards (8, −6) from (7, 2): f = 16 + 42 > 0 so β = −1.
        ((7.0, 2.0), (8.0, -6.0), -1.0),
    ],
)
def test_obstacle_inside_the_sensing_region_turns_by_eq_5(point, target, expected_beta):
    theta1, theta2 = inverse_kinematics(*point, L1, L2)
    elbow = elbow_position(theta1, L1)
    # An obstacle 0.4 m off link 2's middle, on the side away from the origin.
    middle = (np.asarray(elbow) + np.asarray(point)) / 2
    normal = np.array([-(point[1] - elbow[1]), point[0] - elbow[0]]) / L2
    if np.dot(normal, middle) < 0:
        normal = -normal
    centre = middle + (0.4 + 0.5) * normal
    scenario = Scenario(
        start=(8.0, -5.0) if target[1] > 0 else (6.0, 7.0),
        target=target,
        obstacles=((float(centre[0]), float(centre[1]), 0.5),),
    )
    obs, _ = observation_at(point, scenario)
    clearance = point_segment_distance(centre, elbow, point) - 0.5
    assert clearance == pytest.approx(0.4)
    f_l = point[1] * target[0] - point[0] * target[1]
    beta = 1.0 if f_l <= 0 else -1.0
    assert beta == expected_beta
    r0 = L2 * abs(math.sin(theta2))
    assert r0 > D_MAX  # the singular line is out of range here
    s = (D_MAX - clearance) * beta / clearance
    expected = paper_u(point, target, scenario.start, s)
    assert LyapunovPolicy().velocity(obs) == pytest.approx(expected, rel=1e-5)


def test_singular_line_term_is_in_the_sum():
    # Near the outer edge: |P| = 11.97 gives R0 = 0.85 m < d_max.
    point, target, start = (11.97, 0.0), (5.0, 8.0), (8.0, -5.0)
    obs, (_theta1, theta2) = observation_at(point, Scenario(start=start, target=target))
    r0 = L2 * abs(math.sin(theta2))
    assert r0 < D_MAX
    f0 = point[0] * target[1] - point[1] * target[0]  # f_0 = x p2 − y p1 > 0, so β0 = −1
    s = (D_MAX - r0) * (1.0 if f0 <= 0 else -1.0) / r0
    assert LyapunovPolicy().velocity(obs) == pytest.approx(paper_u(point, target, start, s), rel=1e-5)


def test_as_printed_variant_differs_only_in_u2():
    env = gym.make("TwoLinkArmObstacles-v0", scenario="paper-ex2")
    policy = LyapunovPolicy.from_env(env)
    obs, _ = env.reset(seed=0)
    observations = [obs]
    for _ in range(300):  # the paper's law passes close to Example 2's obstacles
        obs, *_ = env.step(policy.predict(obs)[0])
        observations.append(obs)
    obs = np.stack(observations)
    corrected = LyapunovPolicy().velocity(obs)
    printed = LyapunovPolicy(variant="as-printed").velocity(obs)
    np.testing.assert_array_equal(printed[0], corrected[0])
    f = arm_nav_env.unpack_observation(obs.astype(np.float64))
    s = avoidance_sum(
        f.theta1,
        f.theta2,
        f.target_x,
        f.target_y,
        f.obstacle_x,
        f.obstacle_y,
        f.obstacle_radius,
        f.obstacle_present,
        l1=L1,
        l2=L2,
        d_max=D_MAX,
    )
    assert np.count_nonzero(s) > 20
    x, _y = forward_kinematics(f.theta1, f.theta2, L1, L2)
    d0 = np.hypot(f.target_x - f.start_x, f.target_y - f.start_y)
    gain = 1.0 / (d0 * np.sqrt(1 + s * s))
    np.testing.assert_allclose(corrected[1] - printed[1], 2 * gain * (f.target_x - x) * s, atol=1e-12)


def test_function_and_policy_agree_and_clip_like_the_env():
    u1, u2 = lyapunov_velocity(
        1.0,
        1.5,
        5.0,
        8.0,
        13.0,
        np.zeros(1),
        np.zeros(1),
        np.zeros(1),
        np.zeros(1),
        l1=L1,
        l2=L2,
        v0=2.0,
        d_max=D_MAX,
    )
    x, y = forward_kinematics(1.0, 1.5, L1, L2)
    assert (u1, u2) == pytest.approx((2.0 * (5 - x) / 13.0, 2.0 * (8 - y) / 13.0))
    env = gym.make("TwoLinkArmObstacles-v0", scenario="paper-ex1", v_max=0.5)
    obs, _ = env.reset(seed=0)
    action, state = LyapunovPolicy.from_env(env).predict(obs)
    assert state is None and action.dtype == np.float32 and action.shape == (2,)
    assert np.linalg.norm(action) == pytest.approx(1.0, rel=1e-6)  # |u| = 1 m/s > v_max: clipped


def test_batch_prediction_equals_a_loop_of_single_predictions():
    env = gym.make("TwoLinkArmObstacles-v0")
    policy = LyapunovPolicy.from_env(env)
    observations = []
    for seed in range(64):
        obs, _ = env.reset(seed=seed)
        for _ in range(seed % 7):
            obs, *_ = env.step(env.action_space.sample())
        observations.append(obs)
    batch, _ = policy.predict(np.stack(observations))
    single = np.stack([policy.predict(o)[0] for o in observations])
    np.testing.assert_array_equal(batch, single)


@pytest.mark.parametrize("name", ["paper-sim1", "paper-ex1"])
def test_paper_cases_reach_the_target_and_lyapunov_decreases(name):
    env = gym.make("TwoLinkArmObstacles-v0")
    model, d_max = env.unwrapped.params, LyapunovPolicy().d_max
    continuous = simulate_continuous(arm_nav_env.PRESETS[name], model, d_max=d_max, v0=1.0)
    assert continuous.outcome == "success"
    assert continuous.min_clearance > 0 and continuous.min_r0 > model.singularity_margin
    # Theorem 1: dL/dt < 0 at every sampled state away from the target.
    assert continuous.max_lyapunov_rate < 0
    assert np.all(np.diff(continuous.lyapunov) < 0)
    discrete = simulate_env(name)
    assert discrete.outcome == "success"
    assert discrete.min_clearance > 0 and discrete.min_r0 > model.singularity_margin
    assert np.all(np.diff(discrete.lyapunov) < 0)
    # The two agree: about (D0/|v0|) ln(D0/r_T) seconds (E8), within a step.
    assert discrete.time == pytest.approx(continuous.time, abs=0.3)
    assert discrete.path_length == pytest.approx(continuous.path_length, rel=0.01)


def test_arm_slows_down_near_the_target():
    run = simulate_env("paper-sim1")
    x, y = forward_kinematics(run.theta1, run.theta2, L1, L2)
    speeds = np.hypot(np.diff(x), np.diff(y)) / 0.1
    assert speeds[0] == pytest.approx(1.0, rel=1e-3)
    assert np.all(np.diff(speeds[:-1]) < 0)
    assert speeds[-2] < 0.03


def test_wrong_observation_shape_is_rejected():
    with pytest.raises(ValueError, match=r"observation must have shape \(75,\)"):
        LyapunovPolicy().predict(np.zeros(56, dtype=np.float32))
    with pytest.raises(ValueError, match="observation must have shape"):
        LyapunovPolicy().predict(np.zeros((2, 3, 75), dtype=np.float32))


def test_observation_from_an_arm_with_other_lengths_is_rejected():
    env = gym.make("TwoLinkArmObstacles-v0", l1=7.0, l2=5.0, scenario=Scenario(start=(8, -5), target=(5, 8)))
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match=r"l1 ≈ 7.000 m, l2 ≈ 5.000 m.*from_env"):
        LyapunovPolicy().predict(obs)
    LyapunovPolicy.from_env(env).predict(obs)


def test_bad_parameters_are_rejected():
    with pytest.raises(ValueError, match="variant"):
        LyapunovPolicy(variant="improved")
    with pytest.raises(ValueError, match="d_max"):
        LyapunovPolicy(d_max=0.0)
