"""Exact continuous collision detection against an independent dense check.

The oracle here shares no code with the package: its own inverse kinematics
(the elbow as the intersection of two circles), its own segment-to-disk
distance, and dense sampling of both links along the step, refined until no
point of either link moves more than a quarter of the smallest obstacle radius
between two samples. Its first sampled penetration is then bisected to 1e-13 s.
"""

import math
import os

import numpy as np
import pytest
from extras import examples
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from arm_nav_env import Scenario, TwoLinkArmObstaclesEnv, collision
from arm_nav_env.kinematics import inverse_kinematics_scalar

L1 = L2 = 6.0
TRIALS = int(os.environ.get("ARM_NAV_CCD_TRIALS", "2000"))  # fewer for mutation runs


def elbow_of(px, py):
    """Elbow of the branch 0 < θ2 < π: the intersection of |E| = l1 and |E − P| = l2 left of OP."""
    r = np.hypot(px, py)
    along = (r * r + L1 * L1 - L2 * L2) / (2.0 * r)
    across = np.sqrt(np.maximum(L1 * L1 - along * along, 0.0))
    return (along * px - across * py) / r, (along * py + across * px) / r


def segment_gap(ax, ay, bx, by, cx, cy, radius):
    """Distance from the disk (c, radius) to segment AB (negative inside)."""
    dx, dy = bx - ax, by - ay
    s = np.clip(((cx - ax) * dx + (cy - ay) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
    return np.hypot(ax + s * dx - cx, ay + s * dy - cy) - radius


def beside_link2(start, clearance, radius=0.5):
    """``(obstacle, outward normal)``: a disk of ``radius`` ``clearance`` from the middle of link 2 of the arm
    at ``start``, on the side the normal points to (the elbow from :func:`elbow_of`)."""
    ex, ey = (float(v[0]) for v in elbow_of(np.array([start[0]]), np.array([start[1]])))
    mx, my = (ex + start[0]) / 2, (ey + start[1]) / 2
    length = math.hypot(start[0] - ex, start[1] - ey)
    nx, ny = -(start[1] - ey) / length, (start[0] - ex) / length
    return (mx + (radius + clearance) * nx, my + (radius + clearance) * ny, radius), (nx, ny)


def arm_gap(px, py, obstacles):
    """Smallest clearance of both links over all obstacles, for end-effector points (any shape)."""
    ex, ey = elbow_of(px, py)
    gaps = []
    for ox, oy, r in obstacles:
        gaps.append(segment_gap(np.zeros_like(ex), np.zeros_like(ey), ex, ey, ox, oy, r))
        gaps.append(segment_gap(px, py, ex, ey, ox, oy, r))
    return np.min(gaps, axis=0)


def dense_first_contact(start, velocity, t_end, obstacles):
    """``(first penetration time or None, samples)`` over ``[0, t_end]``, resolved as described above."""
    resolution = min(r for _, _, r in obstacles) / 4.0
    count = 64
    while True:
        t = np.linspace(0.0, t_end, count)
        px, py = start[0] + velocity[0] * t, start[1] + velocity[1] * t
        inside = np.hypot(px, py) < L1 + L2  # the arm reaches no farther
        t, px, py = t[inside], px[inside], py[inside]
        ex, ey = elbow_of(px, py)
        moved = max(np.hypot(np.diff(px), np.diff(py)).max(), np.hypot(np.diff(ex), np.diff(ey)).max())
        if moved <= resolution:
            break
        count = int(count * min(moved / resolution * 1.2, 64)) + 1
    gap = arm_gap(px, py, obstacles)
    inside = np.flatnonzero(gap < 0.0)
    if len(inside) == 0:
        return None, gap.min()
    k = inside[0]
    if k == 0:
        return 0.0, gap.min()
    low, high = t[k - 1], t[k]
    while high - low > 1e-13:
        mid = 0.5 * (low + high)
        inside_mid = arm_gap(start[0] + velocity[0] * mid, start[1] + velocity[1] * mid, obstacles) < 0.0
        low, high = (low, mid) if inside_mid else (mid, high)
    return high, gap.min()


def random_trial(rng):
    """An env with 1-4 obstacles near the swept arm, a step length of 0.01-20 m, and its action."""
    while True:
        step_length = math.exp(rng.uniform(math.log(0.01), math.log(20.0)))
        dt = float(rng.choice([0.05, 0.1, 0.5, 1.0, 2.0]))
        v_max = step_length / dt
        radius = rng.uniform(1.5, 11.0)
        angle = rng.uniform(-math.pi, math.pi)
        start = np.array([radius * math.cos(angle), radius * math.sin(angle)])
        heading = rng.uniform(-math.pi, math.pi)
        direction = np.array([math.cos(heading), math.sin(heading)])
        obstacles = []
        for _ in range(rng.integers(1, 5)):
            r = math.exp(rng.uniform(math.log(0.001), math.log(1.0)))
            # A point of one link at a random time of the step, moved off by up to 2 r
            # and, for most obstacles, by a further random distance, so that about
            # half of the steps touch.
            tau = rng.uniform(0.0, 1.0) * step_length
            p = start + direction * tau
            if not 1.0 < np.hypot(*p) < 11.9:
                p = start
            ex, ey = elbow_of(p[0], p[1])
            s = rng.uniform()
            on_link = (
                (s * ex, s * ey) if rng.uniform() < 0.3 else (p[0] + s * (ex - p[0]), p[1] + s * (ey - p[1]))
            )
            offset = rng.uniform(0.0, 2.0) * r + (rng.exponential(0.5) if rng.uniform() < 0.8 else 0.0)
            phi = rng.uniform(-math.pi, math.pi)
            obstacles.append((on_link[0] + offset * math.cos(phi), on_link[1] + offset * math.sin(phi), r))
        target_angle = rng.uniform(-math.pi, math.pi)
        target = (9.0 * math.cos(target_angle), 9.0 * math.sin(target_angle))
        try:
            env = TwoLinkArmObstaclesEnv(
                scenario=Scenario(
                    start=tuple(start), target=target, target_radius=0.2, obstacles=tuple(obstacles)
                ),
                v_max=v_max,
                dt=dt,
                enforce_assumption_1=False,
            )
        except ValueError:
            continue  # start or target in collision, or an obstacle outside the bounds: draw again
        return env, start, direction * v_max, obstacles


def test_no_missed_and_no_spurious_collisions_over_random_single_steps():
    rng = np.random.default_rng(2026)
    counts = {"collision": 0, "timed": 0, "clear": 0, "other_end": 0}
    for _ in range(TRIALS):
        env, start, velocity, obstacles = random_trial(rng)
        env.reset(seed=0)
        _, _, _, _, info = env.step(velocity / np.linalg.norm(velocity))
        t_env, dt = info["time"], env.params.dt
        speed = float(np.linalg.norm(velocity))
        reason = info.get("termination_reason")
        if reason == "collision":
            counts["collision"] += 1
            # Not spurious: the oracle's own clearance at the reported pose is zero.
            at_contact = start + velocity * t_env
            assert abs(float(arm_gap(at_contact[0], at_contact[1], obstacles))) <= 1e-6
            assert info["clearance"] >= -1e-6
            # The first contact: the oracle, run a little past it, finds no earlier
            # penetration, and where the arm goes on into the obstacle its bisection
            # puts the contact within 1e-6 m of motion of the env's.
            t_oracle, _ = dense_first_contact(start, velocity, min(dt, t_env + 0.01 * dt), obstacles)
            if t_oracle is not None:
                assert t_oracle >= t_env - 1e-6 / speed, (start, velocity, obstacles, t_env, t_oracle)
                if t_oracle <= t_env + 1e-3 * dt:
                    assert abs(t_env - t_oracle) * speed <= 1e-6
                    counts["timed"] += 1
        else:
            # Not missed: no penetration anywhere in the part of the step the arm moved.
            t_oracle, _ = dense_first_contact(start, velocity, t_env if t_env > 0 else 1e-12, obstacles)
            assert t_oracle is None, (start, velocity, obstacles, t_env)
            counts["clear" if reason is None else "other_end"] += 1
    # Both kinds occur often, so the test measures something in each direction.
    assert counts["collision"] > TRIALS // 5 and counts["clear"] > TRIALS // 5, counts
    assert counts["timed"] > counts["collision"] // 2, counts


@pytest.mark.parametrize("radius", [0.01, 0.001])
def test_the_tunnelling_cases_of_the_issue_are_caught(radius):
    # The end-effector crosses a disk of this radius 0.025 m ahead within the first step.
    env = TwoLinkArmObstaclesEnv(
        scenario=Scenario(start=(9, 0), target=(-9, 0), obstacles=((9.025, 0, radius),))
    )
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
    assert terminated and info["termination_reason"] == "collision"
    assert info["time"] == pytest.approx(0.025 - radius, abs=1e-6)


def test_a_long_step_past_a_small_obstacle_is_caught():
    # 10 m in one step; a 0.05 m obstacle on the end-effector's path 6 m ahead.
    env = TwoLinkArmObstaclesEnv(
        scenario=Scenario(start=(-3.0, 9.0), target=(9.0, 2.0), obstacles=((3.0, 9.0, 0.05),)),
        v_max=10.0,
        dt=1.0,
    )
    env.reset(seed=0)
    _, _, _terminated, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
    assert info["termination_reason"] == "collision"
    assert info["time"] * 10.0 <= 6.0 - 0.05 + 1e-6
    assert 0.0 <= info["clearance"] <= 1e-6


def test_link_1_is_checked():
    # An obstacle beside link 1 only (allowed once Assumption 1 is lifted); the
    # arm swings link 1 into it while link 2 stays far away.
    start = (0.0, 8.0)
    ex, ey = elbow_of(np.array(start[0]), np.array(start[1]))
    # Just clockwise of the elbow's path, 3 m from the base: link 1 sweeps it as θ1 falls.
    angle = math.atan2(float(ey), float(ex)) - 0.2
    obstacle = (3.0 * math.cos(angle), 3.0 * math.sin(angle), 0.1)
    env = TwoLinkArmObstaclesEnv(
        scenario=Scenario(start=start, target=(8.0, 0.0), obstacles=(obstacle,)), enforce_assumption_1=False
    )
    env.reset(seed=0)
    for _ in range(100):
        _, _, terminated, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        if terminated:
            break
    assert info["termination_reason"] == "collision"
    x, y = env.end_effector
    ex, ey = elbow_of(np.array(x), np.array(y))
    link1 = float(segment_gap(0.0, 0.0, ex, ey, *obstacle))
    link2 = float(segment_gap(x, y, ex, ey, *obstacle))
    assert abs(link1) <= 1e-6 and link2 > 1.0


R_LOW = math.sqrt(72 - 72 * math.sqrt(1 - (0.25 / 6) ** 2))
R_HIGH = math.sqrt(72 + 72 * math.sqrt(1 - (0.25 / 6) ** 2))


@settings(max_examples=examples(300))
@given(
    radius=st.floats(R_LOW + 0.01, R_HIGH - 0.01),
    angle=st.floats(-math.pi, math.pi),
    heading=st.floats(-math.pi, math.pi),
    speed=st.floats(0.01, 10.0),
    duration=st.floats(0.001, 2.0),
)
def test_the_speed_bounds_hold_for_every_point_of_both_links(radius, angle, heading, speed, duration):
    x, y = radius * math.cos(angle), radius * math.sin(angle)
    u1, u2 = speed * math.cos(heading), speed * math.sin(heading)
    t = np.linspace(0.0, duration, 20001)
    px, py = x + u1 * t, y + u2 * t
    inside = (np.hypot(px, py) > R_LOW) & (np.hypot(px, py) < R_HIGH)
    end = np.argmin(inside) if not inside.all() else len(t)  # the step stops at the singularity margin
    assume(end > 10)
    t, px, py = t[:end], px[:end], py[:end]
    ex, ey = elbow_of(px, py)
    # No point of either link is faster than the faster of the elbow and the end-effector.
    true_speed = max(speed, float((np.hypot(np.diff(ex), np.diff(ey)) / np.diff(t)).max()))
    precise = collision.link_speed_bound_scalar(x, y, u1, u2, 0.0, t[-1], L1, L2)
    cheap = collision.step_speed_bound_scalar(x, y, u1, u2, t[-1], L1, L2, 0.25 / L2)
    # The bound is attained when u runs along link 2, and the differenced speed carries rounding of
    # about 1e-14 m over steps down to 5e-8 s (about 1e-6 relative): hence 1e-5.
    assert true_speed <= precise * (1 + 1e-5) + 1e-9
    assert precise <= cheap * (1 + 1e-9)


@settings(max_examples=examples(300), deadline=None)
@given(
    radius=st.floats(R_LOW + 0.001, R_HIGH - 0.001),
    angle=st.floats(-math.pi, math.pi),
    heading=st.floats(-math.pi, math.pi),
    speed=st.floats(0.01, 10.0),
    gap=st.floats(1e-6, 3.0),
    start_fraction=st.floats(0.0, 0.9),
)
def test_no_point_of_either_link_moves_farther_than_the_gap_within_one_advance(
    radius, angle, heading, speed, gap, start_fraction
):
    x, y = radius * math.cos(angle), radius * math.sin(angle)
    u1, u2 = speed * math.cos(heading), speed * math.sin(heading)
    # The step ends where the end-effector reaches the singularity margin (as the env stops it), or at 3 s.
    t = np.linspace(0.0, 3.0, 30001)
    px, py = x + u1 * t, y + u2 * t
    inside = (np.hypot(px, py) > R_LOW) & (np.hypot(px, py) < R_HIGH)
    end = np.argmin(inside) if not inside.all() else len(t)
    assume(end > 100)
    t_end = float(t[end - 1])
    t_from = start_fraction * t_end
    t_to = collision.safe_advance_scalar(x, y, u1, u2, t_from, gap, t_end, L1, L2)
    assert t_to > t_from
    # Independent kinematics: the path length of the elbow and of the end-effector over the advance.
    s = np.linspace(t_from, min(t_to, t_end), 20001)
    qx, qy = x + u1 * s, y + u2 * s
    ex, ey = elbow_of(qx, qy)
    elbow_path = float(np.hypot(np.diff(ex), np.diff(ey)).sum())
    end_path = float(np.hypot(np.diff(qx), np.diff(qy)).sum())
    assert max(elbow_path, end_path) <= gap * (1 + 1e-6) + 1e-12


def test_the_sweep_check_agrees_with_a_dense_check_of_the_whole_motion():
    # sweep_is_clear_scalar (the filter's and the planner's check) against dense sampling of both links: it
    # never calls a sweep clear that comes within the margin, and calls clear one that stays well away.
    from arm_nav_env.geometry import singularity_free_radii

    r_low, r_high = singularity_free_radii(L1, L2, 0.25)
    rng = np.random.default_rng(11)
    margin, verdicts = 0.05, {True: 0, False: 0}
    for _ in range(150):
        radius, angle = rng.uniform(r_low + 0.5, r_high - 0.5), rng.uniform(-math.pi, math.pi)
        x, y = radius * math.cos(angle), radius * math.sin(angle)
        u1, u2 = rng.normal(size=2) * 1.5
        obstacles = [(x + rng.normal() * 3, y + rng.normal() * 3, rng.uniform(0.2, 1.0)) for _ in range(3)]
        if arm_gap(np.array([x]), np.array([y]), obstacles)[0] <= margin:
            continue
        table = np.array([[9.0, *np.ravel(obstacles)]])  # a leading column, as a scenario table's task has
        clear = collision.sweep_is_clear_scalar(
            x, y, u1, u2, 1.0, table, 0, 1, 3, margin, r_low, r_high, L1, L2
        )
        t = np.linspace(0.0, 1.0, 4001)
        px, py = x + u1 * t, y + u2 * t
        inside = ((np.hypot(px, py) > r_low) & (np.hypot(px, py) < r_high)).all()
        gap = arm_gap(px[np.hypot(px, py) < L1 + L2], py[np.hypot(px, py) < L1 + L2], obstacles).min()
        if not inside or gap <= margin:
            assert not clear, (x, y, u1, u2, obstacles)
        elif gap > margin + 0.05:
            assert clear, (x, y, u1, u2, obstacles)
        verdicts[clear] += 1
    assert min(verdicts.values()) >= 20  # both verdicts were exercised


@settings(max_examples=examples(200), deadline=None)
@given(
    radius=st.floats(3.5, 11.5),
    angle=st.floats(-math.pi, math.pi),
    heading=st.floats(-math.pi, math.pi),
    grow=st.sampled_from([0.0, 1e-9, 1e-5, 0.05, 0.3]),
    seed=st.integers(0, 2**16),
)
def test_growing_the_obstacles_in_the_search_is_the_search_against_grown_obstacles(
    radius, angle, heading, grow, seed
):
    # The filter and the planner keep a margin by growing the obstacles on the fly (grow); the result must be
    # the clearance and the first contact against a table whose radii are grown, to the bit, and grow = 0
    # must be the step's own search.
    rng = np.random.default_rng(seed)
    x, y = radius * math.cos(angle), radius * math.sin(angle)
    u1, u2 = 1.0 * math.cos(heading), 1.0 * math.sin(heading)
    obstacles = np.array(
        [[rng.uniform(-10, 10), rng.uniform(-10, 10), rng.uniform(0.1, 1.5)] for _ in range(3)]
    )
    table = np.concatenate(([9.0], obstacles.ravel()))[
        None
    ]  # a leading column, as a scenario table's task has
    grown = table.copy()
    grown[0, 3::3] += grow
    theta1, _ = inverse_kinematics_scalar(x, y, L1, L2, math.nan)
    cos1, sin1 = math.cos(theta1), math.sin(theta1)
    on_the_fly = collision.arm_clearance_scalar(cos1, sin1, x, y, table, 0, 1, 3, grow, L1, L2)
    assert on_the_fly == collision.arm_clearance_scalar(cos1, sin1, x, y, grown, 0, 1, 3, 0.0, L1, L2)
    assert (
        on_the_fly
        <= collision.arm_clearance_scalar(cos1, sin1, x, y, table, 0, 1, 3, 0.0, L1, L2) - grow + 1e-12
    )
    if on_the_fly > 0.0:
        times = [
            collision.first_contact_time_scalar(
                theta1, x, y, u1, u2, 1.0, on_the_fly, obstacles_table, 0, 1, 3, g, L1, L2, 0.04
            )
            for obstacles_table, g in ((table, grow), (grown, 0.0))
        ]
        assert times[0] == times[1]
