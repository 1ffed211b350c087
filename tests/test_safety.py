"""The safety filter: its barrier condition under the exact next step, its 2-D QP, and its wrappers.

The barrier values after a step are measured with ``test_collision``'s oracle
(its own elbow and segment distances), the step itself by the core's exact
transition (conservative advancement over the whole sweep).
"""

import math

import gymnasium as gym
import numpy as np
import pytest
from extras import examples, needs
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from test_collision import L1, L2, beside_link2, elbow_of, segment_gap

import arm_nav_env  # noqa: F401
from arm_nav_baselines import LyapunovPolicy, PlannerPolicy, SafetyFilter
from arm_nav_env import core
from arm_nav_env.core import EnvParams
from arm_nav_env.safety import FilterParams, closest_feasible_scalar, filter_actions
from arm_nav_env.scenario import FAMILIES, Scenario
from arm_nav_env.wrappers import SafetyFilterWrapper
from arm_nav_harness.evaluation import RandomPolicy, run_episodes

PARAMS = EnvParams(enforce_assumption_1=False)
FILTER = FilterParams.of_env(PARAMS)


def oracle_barriers(x, y, obstacles):
    """Link 1 and link 2 clearance minus the margin per obstacle, then R0 minus its level."""
    px, py = np.array([x]), np.array([y])
    ex, ey = elbow_of(px, py)
    values = []
    for ox, oy, r in obstacles:
        values.append(float(segment_gap(0.0 * ex, 0.0 * ey, ex, ey, ox, oy, r)[0]) - FILTER.margin)
        values.append(float(segment_gap(px, py, ex, ey, ox, oy, r)[0]) - FILTER.margin)
    cos_theta2 = (L1 * L1 + L2 * L2 - x * x - y * y) / (2 * L1 * L2)
    r0 = L2 * math.sqrt(max(1.0 - cos_theta2 * cos_theta2, 0.0))
    values.append(r0 - (FILTER.singularity_margin + FILTER.singularity_spare))
    return np.array(values)


def state_at(scenario):
    return core.initial_at(PARAMS, [PARAMS.resolve(scenario)])


@st.composite
def arms_near_obstacles(draw):
    """An arm, one obstacle within 0.4 m of a point of either link (Assumption 1 lifted), maybe a second
    anywhere near, a target far off, and any action (norms up to 1.5)."""
    radius = draw(st.floats(1.0, 11.5))
    angle = draw(st.floats(-math.pi, math.pi))
    x, y = radius * math.cos(angle), radius * math.sin(angle)
    ex, ey = (float(v[0]) for v in elbow_of(np.array([x]), np.array([y])))
    obstacles = []
    for _ in range(draw(st.integers(1, 2))):
        on_link_2 = draw(st.booleans())
        lam = draw(st.floats(0.0, 1.0))
        ax, ay, bx, by = (ex, ey, x, y) if on_link_2 else (0.0, 0.0, ex, ey)
        px, py = ax + lam * (bx - ax), ay + lam * (by - ay)
        r = draw(st.floats(0.01, 1.0))
        gap = draw(st.floats(0.001, 0.4))
        direction = draw(st.floats(-math.pi, math.pi))
        obstacles.append((px + (r + gap) * math.cos(direction), py + (r + gap) * math.sin(direction), r))
    action = (draw(st.floats(-1.5, 1.5)), draw(st.floats(-1.5, 1.5)))
    return (x, y), tuple(obstacles), action


@settings(max_examples=examples(300), deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(arms_near_obstacles())
def test_the_filtered_action_keeps_the_barrier_condition_over_the_exact_next_step(case):
    start, obstacles, action = case
    # A target opposite the start keeps the step from ending in the target disk.
    target = (-start[0] * 0.5, -start[1] * 0.5)
    try:
        scenario = Scenario(start=start, target=target, obstacles=obstacles)
        state = state_at(scenario)
    except ValueError:  # the arm in collision, a point outside the annulus, ...
        assume(False)
    positions = state.arm[:, [core.ARM.index.x, core.ARM.index.y]]
    filtered, correction = filter_actions(FILTER, state.batch.table, positions, np.array([action]))
    after, _ = core.transition(PARAMS, state, filtered)
    # The core's exact step (conservative advancement of both links) meets nothing.
    assert core.TERMINATION_REASONS[after.outcome[0]] is None
    now = oracle_barriers(*start, obstacles)
    later = oracle_barriers(
        float(after.arm[0, core.ARM.index.x]), float(after.arm[0, core.ARM.index.y]), obstacles
    )
    floor = np.where(now >= 0.0, (1.0 - FILTER.gamma) * now, now)
    assert np.all(later >= floor - 1e-9), (now, later)
    if correction[0] == 0.0:  # a safe action comes back as it came
        np.testing.assert_array_equal(filtered[0], np.float32(action))
    else:
        assert np.linalg.norm(filtered) <= 1.0 + 1e-6


def test_far_from_everything_the_action_passes_unchanged():
    state = state_at(Scenario(start=(6.0, 7.0), target=(8.0, -6.0), obstacles=((-8.0, -5.0, 0.5),)))
    filtered, correction = filter_actions(
        FILTER, state.batch.table, state.arm[:, [core.ARM.index.x, core.ARM.index.y]], [[0.6, -0.8]]
    )
    np.testing.assert_array_equal(filtered, np.float32([[0.6, -0.8]]))  # as float32, unchanged
    assert correction[0] == 0.0


def test_heading_straight_at_an_obstacle_approaches_it_at_the_barrier_rate():
    # End-effector at (9, 0), 0.1 m from an obstacle dead ahead (+x), link 2 pointing away from it:
    # h = 0.1 − 0.05 may shrink to (1 − γ) h in one step, so the speed towards it is at most γ h / dt.
    state = state_at(Scenario(start=(9.0, 0.0), target=(-3.0, 5.0), obstacles=((9.6, 0.0, 0.5),)))
    filtered, correction = filter_actions(
        FILTER, state.batch.table, state.arm[:, [core.ARM.index.x, core.ARM.index.y]], [[1.0, 0.0]]
    )
    limit = FILTER.gamma * (0.1 - FILTER.margin) / FILTER.dt / FILTER.v_max
    assert 0.7 * limit <= filtered[0, 0] <= limit + 1e-6
    assert abs(filtered[0, 1]) < 1e-3
    assert correction[0] == pytest.approx(1.0 - filtered[0, 0], abs=1e-3)


def test_the_qp_projects_onto_one_half_plane_and_stops_at_a_vertex_of_two():
    gradients, bounds = np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([-0.2, -0.5])
    # Wanted (−1, 0): only x ≥ −0.2 binds, the answer is its foot (−0.2, 0).
    assert closest_feasible_scalar(-1.0, 0.0, gradients, bounds, 1, 1.0) == pytest.approx((-0.2, 0.0))
    # Wanted (−1, −1) clipped by both: the vertex (−0.2, −0.5).
    assert closest_feasible_scalar(-1.0, -1.0, gradients, bounds, 2, 1.0) == pytest.approx((-0.2, -0.5))
    # Wanted (2, 0): inside both half-planes but outside the unit disk: (1, 0).
    assert closest_feasible_scalar(2.0, 0.0, gradients, bounds, 2, 1.0) == pytest.approx((1.0, 0.0))
    # x ≥ 0.6 and the disk meet where the line crosses the circle: (0.6, ±0.8); wanted (0, 1).
    assert closest_feasible_scalar(
        0.0, 1.0, np.array([[1.0, 0.0]]), np.array([0.6]), 1, 1.0
    ) == pytest.approx((0.6, 0.8))
    # Infeasible (x ≥ 2 outside the disk): no answer.
    assert all(
        math.isnan(v)
        for v in closest_feasible_scalar(0.0, 0.0, np.array([[1.0, 0.0]]), np.array([2.0]), 1, 1.0)
    )


@pytest.mark.parametrize("family", ["near-start", "tiny", "unassumed"])
def test_filtered_random_and_lyapunov_policies_never_collide(family):
    env = gym.make("TwoLinkArmObstacles-v0")
    scenarios = FAMILIES[family].draw(np.random.default_rng(2), 60, l1=L1, l2=L2, singularity_margin=0.25)
    kwargs = {"enforce_assumption_1": False}
    for policy in (RandomPolicy(seed=1), LyapunovPolicy.from_env(env)):
        raw = run_episodes(policy, scenarios, env_kwargs=kwargs, max_episode_steps=300)
        filtered = run_episodes(
            SafetyFilter.from_env(policy, env), scenarios, env_kwargs=kwargs, max_episode_steps=300
        )
        assert sum(r.outcome == "collision" for r in raw) > 0  # the test set has teeth
        assert all(r.outcome not in ("collision", "singularity") for r in filtered)
        assert sum(r.interventions for r in filtered) > 0
        assert all(r.interventions == 0 and r.correction == 0.0 for r in raw)


def test_the_filter_composes_with_the_planner_and_a_trained_model():
    needs("train")
    from arm_nav_app.policies import shipped_model
    from arm_nav_train.policy import load_policy

    env = gym.make("TwoLinkArmObstacles-v0")
    scenarios = FAMILIES["clutter"].draw(np.random.default_rng(4), 30, l1=L1, l2=L2, singularity_margin=0.25)
    for policy in (PlannerPolicy.from_env(env), load_policy(shipped_model())):
        results = run_episodes(SafetyFilter.from_env(policy, env, margin=0.01), scenarios)
        assert all(r.outcome not in ("collision", "singularity") for r in results)
        assert sum(r.outcome == "success" for r in results) >= 10


def test_the_filter_passes_the_wrapped_policys_state_and_checks_shapes():
    class Recurrent:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.zeros((*np.shape(observation)[:-1], 2), dtype=np.float32), ("hidden", state)

    env = gym.make("TwoLinkArmObstacles-v0", scenario="paper-ex2")
    obs, _ = env.reset(seed=0)
    policy = SafetyFilter.from_env(Recurrent(), env)
    action, state = policy.predict(obs, state="h0")
    assert action.shape == (2,) and state == ("hidden", "h0")
    with pytest.raises(ValueError, match="observation must have shape"):
        policy.predict(obs[:-1])
    with pytest.raises(ValueError, match="policy must have a predict method"):
        SafetyFilter(object(), FILTER)
    with pytest.raises(ValueError, match="gamma must lie in"):
        FilterParams(gamma=1.5)


def test_the_env_wrapper_filters_with_the_envs_own_state_and_reports_it():
    needs("render")  # gymnasium's check renders in every render mode
    from gymnasium.utils.env_checker import check_env

    env = SafetyFilterWrapper(gym.make("TwoLinkArmObstacles-v0", scenario="paper-ex2"))
    check_env(env.unwrapped)
    env.reset(seed=0)
    seen, reasons = [], set()
    toward_first_obstacle = np.array([1.0, 0.1], dtype=np.float32)  # paper-ex2's first obstacle is ahead
    for _ in range(400):
        _, _, terminated, truncated, info = env.step(toward_first_obstacle)
        seen.append(info["filter_intervened"])
        assert info["filter_correction"] >= 0.0
        if terminated or truncated:
            reasons.add(info.get("termination_reason"))
            break
    assert any(seen) and "collision" not in reasons
    with pytest.raises(ValueError, match="wraps TwoLinkArmObstacles-v0"):
        SafetyFilterWrapper(gym.make("CartPole-v1"))


def test_the_qp_finds_the_nearest_feasible_velocity_a_dense_search_finds():
    # An independent oracle: the nearest feasible point of a fine grid over the disk |u| <= v_max. The exact
    # optimum is feasible and at least as near as every grid point; the grid's best lies within a cell of it.
    v_max, step = 2.0, 0.01
    axis = np.arange(-v_max, v_max + step / 2, step)
    grid = np.stack(np.meshgrid(axis, axis), axis=-1).reshape(-1, 2)
    grid = grid[np.hypot(*grid.T) <= v_max]
    rng = np.random.default_rng(3)
    solved = 0
    for _ in range(80):
        count = int(rng.integers(1, 4))
        gradients = rng.normal(size=(count, 2))
        bounds = rng.uniform(-1.5, 0.6, count)
        want = rng.normal(size=2) * 1.6
        u = np.array(closest_feasible_scalar(want[0], want[1], gradients, bounds, count, v_max))
        feasible = grid[(grid @ gradients.T >= bounds).all(axis=1)]
        if len(feasible) < 20:  # empty or a sliver the grid cannot resolve
            continue
        solved += 1
        best_on_grid = np.hypot(*(feasible - want).T).min()
        assert np.hypot(*u) <= v_max * (1 + 1e-9)
        assert (gradients @ u >= bounds - 1e-9).all()
        assert np.hypot(*(u - want)) <= best_on_grid + 1e-9
        assert best_on_grid <= np.hypot(*(u - want)) + 2 * step
    assert solved >= 50


def test_the_filters_velocity_is_the_action_clipped_to_norm_one_times_v_max():
    from arm_nav_env.kinematics import commanded_velocity_scalar as velocity

    assert velocity(3.0, 4.0, 2.0) == pytest.approx((1.2, 1.6))  # |a| = 5: clipped to the unit circle
    assert velocity(0.3, -0.4, 2.0) == pytest.approx((0.6, -0.8))  # inside: scaled by v_max only
    assert velocity(0.0, -1.5, 0.5) == pytest.approx((0.0, -0.5))


def test_the_barriers_are_each_obstacles_link_clearances_less_the_margin_then_the_singular_distance():
    from arm_nav_env.safety import barriers_scalar

    params = FilterParams(margin=0.05, singularity_spare=0.05)
    obstacles = ((9.0, 4.0, 0.6), (-2.0, 10.0, 0.8), (3.0, -9.0, 0.5))
    table = np.zeros((1, core.TASK.size + 3 * core.OBSTACLE.size))
    table[0, core.TASK.index.obstacle_count] = 3
    table[0, core.TASK.size :] = np.ravel(obstacles)
    x, y = 7.0, 5.0
    out = np.empty(7)
    assert barriers_scalar(x, y, table, 0, params.constants(), out) == 7
    ex, ey = (float(v[0]) for v in elbow_of(np.array([x]), np.array([y])))
    for k, (ox, oy, r) in enumerate(obstacles):
        assert out[2 * k] == pytest.approx(segment_gap(0.0, 0.0, ex, ey, ox, oy, r) - 0.05, abs=1e-9)
        assert out[2 * k + 1] == pytest.approx(segment_gap(x, y, ex, ey, ox, oy, r) - 0.05, abs=1e-9)
    # R0 = l2 |sin θ2| from the law of cosines at |P|, less the env's margin 0.25 and the spare 0.05.
    cos2 = (L1**2 + L2**2 - (x * x + y * y)) / (2 * L1 * L2)
    assert out[6] == pytest.approx(L2 * math.sqrt(1 - cos2**2) - 0.30, abs=1e-9)


def test_the_filter_removes_the_part_of_an_action_that_breaks_the_barrier_and_keeps_the_rest():
    # The filter's answer against the QP worked out here from an independent gradient: central differences
    # of the dense link clearance (test_collision's kinematics), on an arm with v_max = 2.
    start = (8.0, -5.0)
    obstacle, _ = beside_link2(start, 0.15)
    params = EnvParams(v_max=2.0, scenario=Scenario(start=start, target=(-3.0, -3.0), obstacles=(obstacle,)),
                       enforce_assumption_1=False)  # fmt: skip
    state = core.initial_at(params, [params.scenario])
    filter_params = FilterParams.of_env(params, gamma=0.3, margin=0.05)

    def link2_gap(px, py):
        ex, ey = elbow_of(np.array([px]), np.array([py]))
        return float(segment_gap(px, py, ex[0], ey[0], *obstacle))

    step = 1e-5
    gradient = np.array(
        [
            (link2_gap(start[0] + step, start[1]) - link2_gap(start[0] - step, start[1])) / (2 * step),
            (link2_gap(start[0], start[1] + step) - link2_gap(start[0], start[1] - step)) / (2 * step),
        ]
    )
    h = link2_gap(*start) - 0.05
    bound = -0.3 * h / 0.1  # ∇h·u ≥ −γ h / dt
    want = -2.0 * gradient / np.linalg.norm(gradient)  # full speed straight into the obstacle's side
    want = want + 0.5 * np.array([-gradient[1], gradient[0]]) / np.linalg.norm(gradient)
    want *= 2.0 / np.linalg.norm(want)
    assert gradient @ want < bound  # the wanted step breaks the barrier condition
    expected = want + (bound - gradient @ want) / (gradient @ gradient) * gradient  # its projection
    positions = state.arm[:, [core.ARM.index.x, core.ARM.index.y]]
    filtered, moved = filter_actions(filter_params, state.batch.table, positions, [want / 2.0])
    velocity = filtered[0].astype(np.float64) * 2.0
    # The exact check may shrink the linearised optimum a few times by 0.75: same direction, 42-100 % of it.
    cosine = velocity @ expected / (np.linalg.norm(velocity) * np.linalg.norm(expected))
    assert cosine > 0.9995
    assert (
        0.42 * np.linalg.norm(expected) <= np.linalg.norm(velocity) <= np.linalg.norm(expected) * (1 + 1e-6)
    )
    assert moved[0] > 0.1


def test_the_step_the_filter_checks_is_the_step_the_env_runs():
    # The filter checks the velocity of the action as sent (float32); the env runs the velocity of that same
    # float32 action in float64. In compiled code float(np.float32(x)) stays a float32, so the filter once
    # clipped the action with a float32 hypot: a step ~1e-8 of its length away from the one run.
    from numba import njit

    from arm_nav_env.kinematics import commanded_velocity_scalar
    from arm_nav_env.safety import _as_sent

    @njit
    def checked_velocity(a1, a2, v_max):
        return commanded_velocity_scalar(_as_sent(a1), _as_sent(a2), v_max)

    scenario = Scenario(start=(8.0, 0.0), target=(-8.0, 0.0))
    env = gym.make("TwoLinkArmObstacles-v0", scenario=scenario).unwrapped
    params = EnvParams(scenario=scenario)
    rng = np.random.default_rng(3)
    clipped = 0
    for _ in range(200):
        wanted = rng.uniform(-3.0, 3.0, size=2)
        env.reset()
        x, y = env.end_effector
        u1, u2 = checked_velocity(wanted[0], wanted[1], params.v_max)
        env.step(wanted.astype(np.float32))
        assert tuple(env.end_effector) == (x + u1 * params.dt, y + u2 * params.dt)
        clipped += math.hypot(*np.float32(wanted).tolist()) > 1.0
    assert clipped >= 150  # most actions needed the clip, where the hypot's precision shows
