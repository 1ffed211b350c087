"""The joint stage: its blocked cells hold no free pose, its proofs survive random search, its paths pass
an independent dense check, and nothing solvable is ever proved unsolvable.

Poses, elbows and clearances here come from this file's own joint-space
kinematics and ``test_collision``'s segment distance, not from the package.
"""

import math

import numpy as np
import pytest
from test_collision import L1, L2, segment_gap
from test_planner import SINGULARITY_MARGIN, densely_clear

from arm_nav_baselines import Planner, channel, proof
from arm_nav_baselines import certificate as joint
from arm_nav_env.scenario import FAMILIES, Scenario

LOW2 = math.asin(SINGULARITY_MARGIN / L2)


def pose(theta1, theta2):
    """``(elbow, end-effector)`` arrays of the paper's arm at joint angles (any shape)."""
    ex, ey = L1 * np.cos(theta1), L1 * np.sin(theta1)
    return (ex, ey), (ex - L2 * np.cos(theta1 + theta2), ey - L2 * np.sin(theta1 + theta2))


def joint_clearance(theta1, theta2, obstacles):
    """Smallest clearance of both links to the obstacles at joint angles (any shape)."""
    (ex, ey), (px, py) = pose(theta1, theta2)
    zero = np.zeros_like(ex)
    gaps = [segment_gap(zero, zero, ex, ey, ox, oy, r) for ox, oy, r in obstacles]
    gaps += [segment_gap(px, py, ex, ey, ox, oy, r) for ox, oy, r in obstacles]
    return np.min(gaps, axis=0)


def end_effector(theta1, theta2):
    return tuple(float(v) for v in pose(np.array(theta1), np.array(theta2))[1])


# Obstacles at (0, ±3) stop link 1 from pointing up or down: the elbow can never cross sides.
LINK1_WALL = ((0.0, 3.0, 0.5), (0.0, -3.0, 0.5))
WALL_START, WALL_TARGET = end_effector(0.3, 1.5), end_effector(math.pi - 0.3, 1.5)


def ring_around(centre, inner=0.45, count=14, radius=0.16):
    """Overlapping disks on a circle around ``centre``, none touching the target disk inside."""
    return tuple(
        (centre[0] + inner * math.cos(a), centre[1] + inner * math.sin(a), radius)
        for a in np.linspace(0, 2 * math.pi, count, endpoint=False)
    )


RING_TARGET = (8.0, 3.0)
CONSTRUCTED = {
    "link-1 wall": Scenario(start=WALL_START, target=WALL_TARGET, obstacles=LINK1_WALL),
    "ring round the target": Scenario(
        start=(8.0, -4.0), target=RING_TARGET, obstacles=ring_around(RING_TARGET)
    ),
}


@pytest.fixture(scope="module")
def planner():
    return Planner(l1=L1, l2=L2, singularity_margin=SINGULARITY_MARGIN)


def test_blocked_cells_hold_no_free_pose_and_clear_cells_no_colliding_one():
    rng = np.random.default_rng(4)
    scenarios = FAMILIES["unassumed"].draw(rng, 40, l1=L1, l2=L2, singularity_margin=SINGULARITY_MARGIN)
    checked = {proof.BLOCKED: 0, proof.CLEAR: 0}
    for scenario in [*scenarios, *CONSTRUCTED.values()]:
        obstacles = np.array(scenario.obstacles, dtype=np.float64).reshape(-1, 3)
        for _ in range(400):
            n1 = 64 * 2 ** int(rng.integers(0, 5))
            n2 = n1 // 2
            width1, width2 = 2 * math.pi / n1, (math.pi - 2 * LOW2) / n2
            i, j = int(rng.integers(n1)), int(rng.integers(n2))
            state, _ = proof.cell_state(
                (i + 0.5) * width1, LOW2 + (j + 0.5) * width2, width1 / 2, width2 / 2, obstacles, L1, L2,
                *scenario.target, scenario.target_radius,
            )  # fmt: skip
            if state == proof.MIXED:
                continue
            # Every pose of the closed cell, corners and edges included: all collide, or none does.
            grid1 = np.linspace(i * width1, (i + 1) * width1, 9)
            grid2 = np.linspace(LOW2 + j * width2, LOW2 + (j + 1) * width2, 9)
            clearance = joint_clearance(*np.meshgrid(grid1, grid2), scenario.obstacles)
            if state == proof.BLOCKED:
                assert clearance.max() < 0.0
            else:
                assert clearance.min() > 0.0
            checked[state] += 1
    assert checked[proof.BLOCKED] >= 300 and checked[proof.CLEAR] >= 300


def test_cells_said_not_to_reach_the_target_hold_no_pose_in_it():
    rng = np.random.default_rng(5)
    target, radius = (7.0, 2.0), 0.2
    for _ in range(3000):
        n1 = 64 * 2 ** int(rng.integers(0, 6))
        width1, width2 = 2 * math.pi / n1, (math.pi - 2 * LOW2) / (n1 // 2)
        i, j = int(rng.integers(n1)), int(rng.integers(n1 // 2))
        _, reaches = proof.cell_state(
            (i + 0.5) * width1, LOW2 + (j + 0.5) * width2, width1 / 2, width2 / 2, np.zeros((0, 3)), L1, L2,
            *target, radius,
        )  # fmt: skip
        if reaches:
            continue
        theta1, theta2 = np.meshgrid(
            np.linspace(i * width1, (i + 1) * width1, 9),
            np.linspace(LOW2 + j * width2, LOW2 + (j + 1) * width2, 9),
        )
        px, py = pose(theta1, theta2)[1]
        assert np.hypot(px - target[0], py - target[1]).min() > radius


@pytest.mark.parametrize("name", sorted(CONSTRUCTED))
def test_constructed_unsolvable_cases_are_proved_and_random_search_finds_no_way(planner, name):
    scenario = CONSTRUCTED[name]
    assert joint_clearance(*np.array(pose_angles(scenario.start)), scenario.obstacles) > 0.05
    plan = planner.plan(scenario)
    assert plan.verdict == "unsolvable" and not plan.solvable and plan.path.shape == (0, 2)
    # A random walk in joint space (steps of 0.02 rad, each checked at five poses) never gets there.
    rng = np.random.default_rng(7)
    theta = np.array(pose_angles(scenario.start))
    closest = math.inf
    for _ in range(20_000):
        proposal = theta + rng.normal(0.0, 0.02, 2)
        if not LOW2 < proposal[1] < math.pi - LOW2:
            continue
        line = np.linspace(theta, proposal, 5)
        if joint_clearance(line[:, 0], line[:, 1], scenario.obstacles).min() <= 0.0:
            continue
        theta = proposal
        tip = pose(theta[0], theta[1])[1]
        closest = min(closest, math.dist((float(tip[0]), float(tip[1])), scenario.target))
    assert closest > scenario.target_radius


def pose_angles(point):
    """θ1, θ2 of an end-effector point on the paper's branch (law of cosines, by hand)."""
    x, y = point
    d = math.hypot(x, y)
    theta2 = math.acos((L1 * L1 + L2 * L2 - d * d) / (2 * L1 * L2))
    theta1 = math.atan2(y, x) + math.acos((d * d + L1 * L1 - L2 * L2) / (2 * L1 * d))
    return theta1, theta2


def test_without_the_wall_the_same_scenario_is_solvable(planner):
    assert planner.plan(Scenario(start=WALL_START, target=WALL_TARGET, obstacles=LINK1_WALL[:1])).solvable
    # Link 2 reaches the ring's centre from 156° (its elbow is at (2.52, 5.44)): open the disks there.
    opened = tuple(disk for k, disk in enumerate(ring_around(RING_TARGET)) if k not in (5, 6, 7))
    assert planner.plan(Scenario(start=(8.0, -4.0), target=RING_TARGET, obstacles=opened)).solvable


def ring_with_slot(spare):
    """The ring with disk 6 taken out and disks 5 and 7 grown until the straight way in along 156° (where
    link 2 comes in) keeps ``spare`` (m) to each, by this file's kinematics every 50 µm along it."""
    heading = math.radians(156.0)
    way = np.linspace(1.0, 0.1, 18_001)[:, None] * (math.cos(heading), math.sin(heading)) + RING_TARGET
    theta1, theta2 = np.array([pose_angles(point) for point in way]).T
    disks = []
    for k, (x, y, radius) in enumerate(ring_around(RING_TARGET)):
        if k == 6:
            continue
        if k in (5, 7):
            radius = float(joint_clearance(theta1, theta2, ((x, y, 0.0),)).min()) - spare
        disks.append((x, y, radius))
    return Scenario(start=(8.0, -4.0), target=RING_TARGET, obstacles=tuple(disks))


def test_a_slot_one_millimetre_wider_than_the_way_in_is_found_and_one_narrower_is_proved_closed(planner):
    slot = ring_with_slot(0.0005)  # 0.5 mm each side: 1 mm in all
    (x5, y5, r5), (x7, y7, r7) = slot.obstacles[5], slot.obstacles[6]
    assert 0.001 < math.dist((x5, y5), (x7, y7)) - r5 - r7 < 0.002  # link 2 crosses the slot aslant
    # The plane grids (margins of 0.02 and 0.005 m) cannot pass it; the joint stage's quadtree can.
    assert Planner(l1=L1, l2=L2, singularity_margin=SINGULARITY_MARGIN, certify=False).plan(slot).verdict == (
        "undecided"
    )
    plan = planner.plan(slot)
    assert plan.verdict == "solvable" and plan.resolution < 0.0005
    clearance, r0 = densely_clear(plan.path, slot.obstacles, 0.0, SINGULARITY_MARGIN, spacing=1e-4)
    assert clearance >= planner.follow_error(slot) and r0 > SINGULARITY_MARGIN
    assert plan.lower_bound <= plan.optimal_time <= 1.02 * plan.lower_bound
    # 0.5 mm less on each side (the slot still 0.46 mm wide) and link 2 cannot get in, proved: so the
    # slot that was found is at most 1 mm wider than the narrowest one the arm can pass.
    assert planner.plan(ring_with_slot(-0.0005)).verdict == "unsolvable"


def test_the_channel_search_gives_up_at_its_budget_of_leaves_visited(planner, monkeypatch):
    # The slot above takes about 100,000 leaf visits (20 rounds); with a budget of 20,000 each search (one
    # per weight) stops before the round that would pass it, and no later stage finds the slot.
    searches = []
    find, adjacency = joint.find_channel, channel._adjacency

    def counted(*args, **kwargs):
        searches.append([])
        return find(*args, **kwargs)

    monkeypatch.setattr(joint, "find_channel", counted)
    monkeypatch.setattr(
        channel,
        "_adjacency",
        lambda leaves, *rest: searches[-1].append(len(leaves)) or adjacency(leaves, *rest),
    )
    monkeypatch.setattr(channel, "MAX_VISITS", 20_000)
    assert planner.plan(ring_with_slot(0.0005)).verdict == "undecided"
    assert len(searches) == len(channel.SPLIT_WEIGHTS)
    for visited in searches:
        assert 0 < sum(visited) <= 20_000 < sum(visited) + 4 * visited[-1]


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_nothing_with_a_verified_path_is_proved_unsolvable(planner, family):
    scenarios = FAMILIES[family].draw(
        np.random.default_rng(8), 30, l1=L1, l2=L2, singularity_margin=SINGULARITY_MARGIN
    )
    for scenario, plan in zip(scenarios, planner.plan_all(scenarios), strict=True):
        if plan.solvable:
            decision = joint.decide(scenario, L1, L2, SINGULARITY_MARGIN, 1e-4, planner.end_radii)
            assert decision.verdict != "unsolvable"


def test_the_joint_stages_paths_pass_the_dense_check(planner):
    # Called directly on ordinary scenarios, the joint stage finds paths; each keeps its margin densely.
    scenarios = FAMILIES["tiny"].draw(
        np.random.default_rng(9), 8, l1=L1, l2=L2, singularity_margin=SINGULARITY_MARGIN
    )
    margin = 1e-3
    found = 0
    for scenario in scenarios:
        decision = joint.decide(scenario, L1, L2, SINGULARITY_MARGIN, margin, planner.end_radii)
        if decision.verdict != "solvable":
            continue
        found += 1
        path = decision.path
        np.testing.assert_allclose(path[0], scenario.start)
        assert math.dist(path[-1], scenario.target) <= scenario.target_radius + 1e-12
        clearance, r0 = densely_clear(path, scenario.obstacles, margin, SINGULARITY_MARGIN, spacing=1e-3)
        assert clearance >= margin - 1e-6
        assert r0 > SINGULARITY_MARGIN
    assert found >= 6
