"""The planner: known answers, an independent dense check of every path, and the policy in the env.

The dense check shares no code with the package: the elbow and the link
clearances come from ``test_collision``'s oracle (two circles intersected, its
own segment-to-disk distance).
"""

import itertools
import math

import gymnasium as gym
import numpy as np
import pytest
from test_collision import L1, L2, arm_gap

import arm_nav_env  # noqa: F401
from arm_nav_baselines import Planner, PlannerPolicy
from arm_nav_env.scenario import FAMILIES, Scenario
from arm_nav_harness.evaluation import run_episodes

SINGULARITY_MARGIN = 0.25


def singularity_distance(px, py):
    """R0 = l2 sin θ2 from |P|² = l1² + l2² − 2 l1 l2 cos θ2 (θ2 in (0, π))."""
    cos_theta2 = (L1 * L1 + L2 * L2 - px * px - py * py) / (2 * L1 * L2)
    return L2 * np.sqrt(np.maximum(1.0 - cos_theta2 * cos_theta2, 0.0))


def densely_clear(path, obstacles, margin, singular_level, spacing=2e-3):
    """The smallest clearance and R0 over points every ``spacing`` m along the path (end points too)."""
    points = [path[:1]]
    for a, b in itertools.pairwise(path):
        count = max(2, math.ceil(math.dist(a, b) / spacing) + 1)
        points.append(np.linspace(a, b, count))
    px, py = np.concatenate(points).T
    clearance = arm_gap(px, py, obstacles).min() if obstacles else math.inf
    return clearance, singularity_distance(px, py).min()


@pytest.fixture(scope="module")
def planner():
    return Planner(l1=L1, l2=L2, singularity_margin=SINGULARITY_MARGIN)


def test_without_obstacles_the_path_is_the_straight_line(planner):
    scenario = Scenario(start=(6.0, 7.0), target=(8.0, -6.0))
    plan = planner.plan(scenario)
    assert plan.solvable
    np.testing.assert_allclose(plan.path, [(6.0, 7.0), (8.0, -6.0)])
    # The length stops where the segment enters the target disk: |S − T| − r_T.
    assert plan.length == pytest.approx(math.hypot(2.0, 13.0) - 0.2, abs=1e-12)
    assert plan.optimal_time == pytest.approx(plan.length / planner.v_max)


@pytest.mark.parametrize(
    ("start", "target", "obstacle"),
    [((8.0, -2.0), (8.0, 2.0), (8.0, 0.0, 0.5)), ((9.0, -2.5), (9.0, 2.5), (9.0, 0.0, 0.8))],
)
def test_one_obstacle_on_the_path_costs_the_detour_around_it(planner, start, target, obstacle):
    # The obstacle sits midway on the straight path, beyond link 2's reach over the inner side: the
    # shortest path hugs the disk grown by the margin, two tangents and an arc (by hand), then
    # enters the target disk. The grid's path is no shorter (it keeps the margin) and within h.
    ox, oy, r = obstacle
    plan = planner.plan(Scenario(start=start, target=target, obstacles=(obstacle,)))
    d, rho = math.dist(start, (ox, oy)), r + planner.margin
    by_hand = 2 * math.sqrt(d * d - rho * rho) + rho * (math.pi - 2 * math.acos(rho / d)) - 0.2
    assert plan.solvable
    assert by_hand - 1e-9 <= plan.length <= by_hand + planner.resolution
    assert len(plan.path) >= 3  # it had to turn


def test_one_obstacle_midway_is_bracketed_within_half_a_percent(planner):
    # The tangents-and-arc optimum around the disk itself (the tip may come as close as it likes) lies
    # inside the bracket: it is the lower bound, and the planner's verified path is within 0.5% above it.
    d, r = 2.0, 0.5
    by_hand = (2 * math.sqrt(d * d - r * r) + r * (math.pi - 2 * math.acos(r / d)) - 0.2) / planner.v_max
    plan = planner.plan(Scenario(start=(8.0, -d), target=(8.0, d), obstacles=((8.0, 0.0, r),)))
    assert plan.lower_bound == pytest.approx(by_hand, abs=1e-9)
    assert by_hand < plan.optimal_time <= 1.005 * plan.lower_bound


def test_walls_that_link_1_cannot_pass_make_a_scenario_unsolvable(planner):
    # With Assumption 1 lifted, obstacles at (0, ±3) stop link 1 (origin to elbow, 6 m) from pointing
    # up or down, so θ1 can never cross from the right half-plane to the left: start (elbow right)
    # and target (elbow left) are in different components however fine the grid.
    def end_effector(theta1, theta2):
        return (
            L1 * math.cos(theta1) - L2 * math.cos(theta1 + theta2),
            L1 * math.sin(theta1) - L2 * math.sin(theta1 + theta2),
        )

    walls = ((0.0, 3.0, 0.5), (0.0, -3.0, 0.5))
    start, target = end_effector(0.3, 1.5), end_effector(math.pi - 0.3, 1.5)
    assert arm_gap(np.array([start[0], target[0]]), np.array([start[1], target[1]]), walls).min() > 0.3
    plan = planner.plan(Scenario(start=start, target=target, obstacles=walls))
    assert not plan.solvable and plan.verdict == "unsolvable"  # proved by the joint stage
    assert plan.length == math.inf and plan.optimal_time == math.inf and plan.path.shape == (0, 2)
    assert plan.resolution == planner.resolution  # proved before any refinement
    # Take one wall away and the other way round is open.
    assert planner.plan(Scenario(start=start, target=target, obstacles=walls[:1])).solvable


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_every_path_keeps_its_margins_under_an_independent_dense_check(planner, family):
    scenarios = FAMILIES[family].draw(
        np.random.default_rng(11), 25, l1=L1, l2=L2, singularity_margin=SINGULARITY_MARGIN
    )
    plans = planner.plan_all(scenarios)
    assert sum(plan.solvable for plan in plans) >= 10
    for scenario, plan in zip(scenarios, plans, strict=True):
        if not plan.solvable:
            continue
        np.testing.assert_allclose(plan.path[0], scenario.start)
        np.testing.assert_allclose(plan.path[-1], scenario.target)
        clearance, r0 = densely_clear(plan.path, scenario.obstacles, planner.margin, SINGULARITY_MARGIN)
        # Segments leaving the start keep half the start's clearance if that is below the margin.
        start_clearance = arm_gap(
            np.array([scenario.start[0]]), np.array([scenario.start[1]]), scenario.obstacles
        )
        assert clearance >= min(planner.margin, 0.5 * float(start_clearance.min())) - 1e-6
        assert r0 > SINGULARITY_MARGIN
        # No path is shorter than the straight line to the target disk.
        assert plan.length >= math.dist(scenario.start, scenario.target) - scenario.target_radius - 1e-9
        assert plan.seconds > 0.0


def test_threaded_and_serial_planning_agree(planner):
    scenarios = FAMILIES["clutter"].draw(np.random.default_rng(3), 12, l1=L1, l2=L2, singularity_margin=0.25)
    threaded, serial = planner.plan_all(scenarios), planner.plan_all(scenarios, threads=False)
    for a, b in zip(threaded, serial, strict=True):
        assert a.solvable == b.solvable
        np.testing.assert_array_equal(a.path, b.path)


@pytest.mark.parametrize("polish", [True, False])
def test_a_batch_plans_each_scenario_as_it_is_planned_alone(polish):
    # The batch's grid search reuses its work arrays from one scenario to the next: after searches that
    # fail (unassumed scenarios with no way through) and that succeed, each plan is the one made afresh.
    # (Unpolished, a path shows more of the grid's: polishing pulls nearby grid paths to one.)
    planner = Planner(l1=L1, l2=L2, singularity_margin=SINGULARITY_MARGIN, polish=polish)
    unassumed = FAMILIES["unassumed"].draw(
        np.random.default_rng(4), 10, l1=L1, l2=L2, singularity_margin=0.25
    )
    clutter = FAMILIES["clutter"].draw(np.random.default_rng(4), 10, l1=L1, l2=L2, singularity_margin=0.25)
    scenarios = [scenario for pair in zip(unassumed, clutter, strict=True) for scenario in pair]
    batch = planner.plan_all(scenarios, threads=False)
    assert {"solvable", "unsolvable"} <= {plan.verdict for plan in batch}
    for scenario, planned in zip(scenarios, batch, strict=True):
        alone = planner.plan(scenario)
        assert (planned.verdict, planned.length, planned.resolution) == (
            alone.verdict,
            alone.length,
            alone.resolution,
        )
        np.testing.assert_array_equal(planned.path, alone.path)


def test_the_planner_policy_reaches_every_solvable_target_near_the_optimal_time():
    env = gym.make("TwoLinkArmObstacles-v0")
    policy = PlannerPolicy.from_env(env)
    scenarios = FAMILIES["tiny"].draw(np.random.default_rng(5), 40, l1=L1, l2=L2, singularity_margin=0.25)
    plans = policy.planner.plan_all(scenarios)
    results = run_episodes(policy, scenarios)
    for plan, result in zip(plans, results, strict=True):
        if plan.solvable:
            assert result.outcome == "success"
            # It lands on each vertex, losing at most one step at each.
            assert plan.optimal_time <= result.time + 1e-6
            assert result.time <= plan.optimal_time + 0.1 * (len(plan.path) - 1) + 1e-6
            assert result.min_clearance >= policy.planner.margin * 0.999
        else:
            assert result.outcome == "stalled"


def test_planner_policy_actions_follow_the_path_one_step_at_a_time():
    env = gym.make("TwoLinkArmObstacles-v0", scenario="paper-ex1")
    policy = PlannerPolicy.from_env(env)
    obs, _ = env.reset(seed=0)
    path = policy.plan_for(env.unwrapped.scenario).path
    action, state = policy.predict(obs)
    assert state is None and action.shape == (2,) and action.dtype == np.float32
    heading = (path[1] - path[0]) / np.linalg.norm(path[1] - path[0])
    np.testing.assert_allclose(action, heading, atol=1e-6)  # full speed towards the first vertex
    batch, _ = policy.predict(np.stack([obs, obs]))
    np.testing.assert_allclose(batch, [action, action])
    with pytest.raises(ValueError, match="observation must have shape"):
        policy.predict(obs[:-1])


def test_planner_arguments_are_checked():
    with pytest.raises(ValueError, match="resolution must be finite and > 0"):
        Planner(resolution=0.0)
    with pytest.raises(ValueError, match="margin must be finite and >= 0"):
        Planner(margin=-1.0)
    with pytest.raises(ValueError, match="refinements must be a whole number"):
        Planner(refinements=-1)
