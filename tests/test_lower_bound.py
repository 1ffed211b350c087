"""The lower bound on the optimal time: by-hand shortest paths, and no motion beating it.

The expected lengths are written out from plane geometry (tangent lengths and
arcs), not computed with the package.
"""

import math

import numpy as np
import pytest
from test_collision import L1, L2

from arm_nav_baselines import LyapunovPolicy, Planner
from arm_nav_baselines.lower_bound import path_length_lower_bound, shortest_point_path
from arm_nav_env.scenario import FAMILIES, Scenario
from arm_nav_harness.evaluation import run_episodes

MARGIN = 0.25
TARGET_RADIUS = 0.2


def bound(start, target, obstacles=()):
    return path_length_lower_bound(Scenario(start=start, target=target, obstacles=obstacles), L1, L2, MARGIN)


def test_without_obstacles_the_bound_is_the_straight_line_to_the_disk():
    assert bound((6.0, 7.0), (8.0, -6.0)) == pytest.approx(math.hypot(2.0, 13.0) - TARGET_RADIUS, abs=1e-12)


@pytest.mark.parametrize(("d", "r"), [(2.0, 0.5), (3.0, 1.2)])
def test_one_disk_midway_costs_two_tangents_and_an_arc(d, r):
    # Start and target at distance d on either side of the disk's centre: tangent, arc, tangent.
    by_hand = 2 * math.sqrt(d * d - r * r) + r * (math.pi - 2 * math.acos(r / d))
    assert bound((9.0, -d), (9.0, d), ((9.0, 0.0, r),)) == pytest.approx(by_hand - TARGET_RADIUS, abs=1e-9)


def test_two_overlapping_disks_are_passed_over_the_top():
    # Disks of radius r at (±a, 0) overlap (a < r); the way from (−D, 0) to (D, 0) runs along a tangent to
    # the left disk, its arc up to the top, the common tangent y = r of length 2a, and back down.
    a, r, far = 0.3, 0.5, 3.0
    d = far - a
    by_hand = 2 * math.sqrt(d * d - r * r) + 2 * r * (math.pi / 2 - math.acos(r / d)) + 2 * a
    circles = np.array([(-a, 0.0, r), (a, 0.0, r)])
    assert shortest_point_path(-far, 0.0, far, 0.0, circles) == pytest.approx(by_hand, abs=1e-9)


def test_disks_that_overlap_by_a_micrometre_leave_no_gap_and_touching_ones_let_the_point_through():
    # Disks of radius 0.5 at (±c, 0). Touching (c = 0.5): the relaxation lets the point through the contact
    # point (a valid, smaller bound). Overlapping by 1e-6 m: from (0, −2) to (0, 2) the way goes round
    # the right disk, a tangent, the arc between the tangent points at angles ±φ, the mirror tangent.
    r = 0.5
    touching = np.array([(-r, 0.0, r), (r, 0.0, r)])
    assert shortest_point_path(0.0, -2.0, 0.0, 2.0, touching) == pytest.approx(4.0, abs=1e-12)
    centre_x = r - 0.5e-6
    d = math.hypot(centre_x, 2.0)
    phi = math.atan2(-2.0, -centre_x) + math.acos(r / d)  # the lower tangent point, seen from the centre
    by_hand = 2 * math.sqrt(d * d - r * r) + r * (-2 * phi)
    circles = np.array([(-centre_x, 0.0, r), (centre_x, 0.0, r)])
    assert shortest_point_path(0.0, -2.0, 0.0, 2.0, circles) == pytest.approx(by_hand, abs=1e-9)
    assert by_hand > 4.0 + 0.4


def test_a_closed_ring_of_disks_has_no_way_out():
    ring = np.array(
        [(math.cos(a), math.sin(a), 0.3) for a in np.linspace(0, 2 * math.pi, 12, endpoint=False)]
    )
    assert shortest_point_path(0.0, 0.0, 3.0, 3.0, ring) == math.inf
    assert bound((9.0, 0.0), (3.0, 8.0), tuple((9.0 + x, y, r) for x, y, r in ring)) == math.inf


def test_a_disk_over_the_target_is_dropped_so_the_bound_stays_valid():
    # The obstacle covers part of the target disk: the bound falls back to what the other disks allow.
    assert bound((9.0, -3.0), (9.0, 3.0), ((9.0, 3.3, 0.2),)) == pytest.approx(6.0 - TARGET_RADIUS, abs=1e-12)


def test_the_inner_singularity_disk_is_an_obstacle_for_the_point():
    # Start and target on opposite sides of the origin at radius 1: the point must go round |P| <= d_low.
    d_low = math.sqrt(L1 * L1 + L2 * L2 - 2 * L1 * L2 * math.sqrt(1 - (MARGIN / L2) ** 2))
    by_hand = 2 * math.sqrt(1 - d_low * d_low) + d_low * (math.pi - 2 * math.acos(d_low))
    assert bound((-1.0, 0.0), (1.0, 0.0)) == pytest.approx(by_hand - TARGET_RADIUS, abs=1e-9)


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_no_plan_and_no_episode_beats_the_bound(family):
    scenarios = FAMILIES[family].draw(np.random.default_rng(5), 30, l1=L1, l2=L2, singularity_margin=MARGIN)
    planner = Planner(l1=L1, l2=L2, singularity_margin=MARGIN)
    plans = planner.plan_all(scenarios)
    for scenario, plan in zip(scenarios, plans, strict=True):
        straight = math.dist(scenario.start, scenario.target) - scenario.target_radius
        assert straight / planner.v_max - 1e-12 <= plan.lower_bound <= plan.optimal_time + 1e-9
    kwargs = {"enforce_assumption_1": FAMILIES[family].assumption_1}
    for policy in (LyapunovPolicy(), None):
        runs = run_episodes(policy or planner_policy(planner, plans, scenarios), scenarios, env_kwargs=kwargs)
        for run, plan in zip(runs, plans, strict=True):
            if run.outcome == "success":
                assert run.time >= plan.lower_bound - 1e-9


def planner_policy(planner, plans, scenarios):
    from arm_nav_baselines import PlannerPolicy

    policy = PlannerPolicy(planner)
    policy.share_plans(scenarios, plans)
    return policy
