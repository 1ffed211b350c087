"""Geometry: segment-circle clearance, the paper's closest point on link 2, R0, crossing times."""

from __future__ import annotations

import math

import numpy as np
import pytest
from extras import needs
from hypothesis import given
from hypothesis import strategies as st
from numpy.typing import ArrayLike, NDArray

from arm_nav_env.geometry import (
    annulus_exit_time,
    closest_point_on_segment_scalar,
    disk_entry_time,
    link1_blocked_turns,
    link_clearances,
    segment_circle_gap,
    singularity_distance,
    singularity_free_radii,
)
from arm_nav_env.kinematics import elbow_position, forward_kinematics

Array = NDArray[np.float64]
L1 = L2 = 6.0


def closest_point_on_segment(ax, ay, bx, by, px, py):
    """The kernel's ``(x, y, λ)`` over arrays (segment length measured)."""
    return np.vectorize(closest_point_on_segment_scalar)(ax, ay, bx, by, px, py, math.nan)


@pytest.mark.parametrize(
    ("centre", "radius", "expected"),
    [
        ((1.0, 1.0), 0.5, 0.5),  # beside the middle
        ((3.0, 0.0), 0.5, 0.5),  # beyond end B: distance to B
        ((-1.0, 0.0), 0.25, 0.75),  # before end A: distance to A
        ((2.0, 0.6), 0.6, 0.0),  # touching end B
        ((1.0, 0.2), 0.5, -0.3),  # the segment cuts the disk
        ((3.0, 4.0), 1.0, np.hypot(1.0, 4.0) - 1.0),
    ],
)
def test_segment_circle_clearance_known_cases(centre, radius, expected):
    clearance, _, _ = segment_circle_gap(0.0, 0.0, 2.0, 0.0, centre[0], centre[1], radius)
    assert clearance == pytest.approx(expected, abs=1e-12)


def link2_closest_point(
    theta1: ArrayLike,
    theta2: ArrayLike,
    l1: float,
    l2: float,
    ox: ArrayLike,
    oy: ArrayLike,
) -> tuple[Array, Array, Array]:
    """The paper's ``(x*_l, y*_l)`` and ``λ_l``: the point of link 2 nearest the centre ``o``.

    ``X* = elbow + (λ − 1) l2 (cos(θ1+θ2), sin(θ1+θ2))`` with λ clamped to [0, 1]:
    λ = 0 is the end-effector and λ = 1 the elbow, as in the paper. State arrays
    broadcast against the obstacle arrays, so add a trailing axis for several
    obstacles. Returns ``(x*, y*, λ)``.
    """
    x, y = forward_kinematics(theta1, theta2, l1, l2)
    elbow_x, elbow_y = elbow_position(theta1, l1)
    return closest_point_on_segment(x, y, elbow_x, elbow_y, ox, oy)


def test_closest_point_parameter_is_clamped_at_both_ends():
    assert closest_point_on_segment(0, 0, 2, 0, -5, 1)[2] == 0.0
    assert closest_point_on_segment(0, 0, 2, 0, 7, 1)[2] == 1.0
    assert closest_point_on_segment(0, 0, 2, 0, 0.5, 1)[2] == pytest.approx(0.25)


@given(st.floats(-3, 3), st.floats(0.1, 3.0), st.floats(-15, 15), st.floats(-15, 15))
def test_link2_closest_point_matches_the_paper(theta1, theta2, ox, oy):
    # λ_l = 1 + [(o1 − l1 c1) l2 c12 + (o2 − l1 s1) l2 s12] / l2², clamped to [0, 1].
    c1, s1, c12, s12 = np.cos(theta1), np.sin(theta1), np.cos(theta1 + theta2), np.sin(theta1 + theta2)
    lam = 1 + ((ox - L1 * c1) * L2 * c12 + (oy - L1 * s1) * L2 * s12) / L2**2
    lam = min(max(lam, 0.0), 1.0)
    expected = (L1 * c1 + (lam - 1) * L2 * c12, L1 * s1 + (lam - 1) * L2 * s12)
    x, y, got = link2_closest_point(theta1, theta2, L1, L2, ox, oy)
    assert got == pytest.approx(lam, abs=1e-9)
    assert (x, y) == pytest.approx(expected, abs=1e-9)


def test_link2_end_points_are_lambda_zero_and_one():
    theta1, theta2 = 0.4, 1.3
    ee = forward_kinematics(theta1, theta2, L1, L2)
    elbow = elbow_position(theta1, L1)
    # A centre beyond the end-effector along link 2 picks λ = 0, beyond the elbow λ = 1.
    beyond_ee = (2 * ee[0] - elbow[0], 2 * ee[1] - elbow[1])
    beyond_elbow = (2 * elbow[0] - ee[0], 2 * elbow[1] - ee[1])
    x, y, lam = link2_closest_point(theta1, theta2, L1, L2, *beyond_ee)
    assert lam == 0.0 and (x, y) == pytest.approx(ee)
    x, y, lam = link2_closest_point(theta1, theta2, L1, L2, *beyond_elbow)
    assert lam == 1.0 and (x, y) == pytest.approx(elbow)


def test_link_clearances_of_both_links():
    # Arm at θ1 = π/2, θ2 = π/2: elbow (0, 6), end-effector (6, 6).
    link1, link2 = link_clearances(0.0, 6.0, 6.0, 6.0, np.array([3.0, -1.0]), np.array([7.0, 3.0]), 0.5)
    assert link1 == pytest.approx([np.hypot(3.0, 1.0) - 0.5, 0.5])
    assert link2 == pytest.approx([0.5, np.hypot(1.0, 3.0) - 0.5])


@given(st.floats(-3, 3), st.floats(0.01, np.pi - 0.01))
def test_singularity_distance_is_distance_to_the_line_of_link_1(theta1, theta2):
    x, y = forward_kinematics(theta1, theta2, L1, L2)
    ex, ey = elbow_position(theta1, L1)
    line_distance = abs(ex * y - ey * x) / L1  # point-to-line through the origin and the elbow
    assert singularity_distance(theta2, L2) == pytest.approx(line_distance, abs=1e-9)


def test_singularity_free_radii():
    assert singularity_free_radii(6.0, 6.0, 0.0) == pytest.approx((0.0, 12.0))
    low, high = singularity_free_radii(6.0, 6.0, 1.0)
    for radius in (low, high):
        cos_theta2 = (72.0 - radius**2) / 72.0
        assert 6.0 * np.sqrt(1 - cos_theta2**2) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="singularity_margin"):
        singularity_free_radii(6.0, 6.0, 6.0)


def test_disk_entry_time_known_cases():
    # From (0, 0) at 1 m/s along x towards a disk at (5, 0) of radius 1: entry at t = 4.
    assert disk_entry_time(0.0, 0.0, 1.0, 0.0, 5.0, 0.0, 1.0, 10.0) == pytest.approx(4.0)
    assert disk_entry_time(0.0, 0.0, 1.0, 0.0, 5.0, 0.0, 1.0, 3.0) == np.inf  # not within t_max
    assert disk_entry_time(0.0, 0.0, -1.0, 0.0, 5.0, 0.0, 1.0, 10.0) == np.inf  # moving away
    assert disk_entry_time(0.0, 0.0, 1.0, 0.0, 5.0, 2.0, 1.0, 10.0) == np.inf  # passes beside
    assert disk_entry_time(5.0, 0.5, 0.0, 0.0, 5.0, 0.0, 1.0, 1.0) == 0.0  # already inside


def test_annulus_exit_time_known_cases():
    # Outer crossing: from (9, 0) outward at 1 m/s, r_high = 10.
    assert annulus_exit_time(9.0, 0.0, 1.0, 0.0, 1.0, 10.0, 2.0) == pytest.approx(1.0)
    # Inner crossing: from (3, 0) inward, r_low = 1.
    assert annulus_exit_time(3.0, 0.0, -1.0, 0.0, 1.0, 10.0, 5.0) == pytest.approx(2.0)
    # Tangent past the inner circle: closest approach 2 > 1, never.
    assert annulus_exit_time(3.0, 2.0, -1.0, 0.0, 1.0, 10.0, 6.0) == np.inf
    assert annulus_exit_time(5.0, 0.0, 0.0, 0.0, 1.0, 10.0, 6.0) == np.inf


@given(st.floats(-10, 10), st.floats(-10, 10), st.floats(-3, 3), st.floats(-3, 3), st.floats(0.0, 2.0))
def test_crossing_times_agree_with_dense_sampling(x, y, u1, u2, radius_shift):
    times = np.linspace(0.0, 2.0, 20001)
    px, py = x + u1 * times, y + u2 * times
    r_low, r_high = 1.0 + radius_shift, 10.0
    radius = np.hypot(px, py)
    outside = (radius <= r_low) | (radius >= r_high)
    exit_time = annulus_exit_time(x, y, u1, u2, r_low, r_high, 2.0)
    if outside.any():
        assert exit_time == pytest.approx(times[outside.argmax()], abs=2e-4)
    else:
        assert exit_time == np.inf
    inside = np.hypot(px - 2.0, py + 1.0) <= 1.5
    entry = disk_entry_time(x, y, u1, u2, 2.0, -1.0, 1.5, 2.0)
    if inside.any():
        assert entry == pytest.approx(times[inside.argmax()], abs=2e-4)
    else:
        assert entry == np.inf


def _link1_sweeps_into(theta: NDArray[np.float64], ox: float, oy: float, radius: float, l1: float) -> bool:
    """Brute force: whether link 1 at any of the angles ``theta`` comes closer than ``radius`` to the centre."""
    ex, ey = l1 * np.cos(theta), l1 * np.sin(theta)
    along = np.clip((ox * ex + oy * ey) / l1**2, 0.0, 1.0)
    return bool((np.hypot(ox - along * ex, oy - along * ey) < radius).any())


def test_link1_blocked_turns_by_hand():
    l1 = 6.0
    # Link 1 up (θ1 = π/2), the target's θ1 straight down: an obstacle on the right at (3, 0) blocks the
    # clockwise way only, one on the left the other; out of reach (8 m ≥ l1 + r) it blocks nothing.
    assert link1_blocked_turns(math.pi / 2, -math.pi / 2, 3.0, 0.0, 1.0, l1) == (False, True)
    assert link1_blocked_turns(math.pi / 2, 3 * math.pi / 2, -3.0, 0.0, 1.0, l1) == (True, False)
    assert link1_blocked_turns(math.pi / 2, -math.pi / 2, 8.0, 0.0, 1.0, l1) == (False, False)
    # Past the link's end ((6.5, 0), r = 1) only the elbow meets it: half-width acos(77.25 / 78) = 0.1389 rad.
    half = math.acos(77.25 / 78.0)
    assert link1_blocked_turns(half + 1e-6, 1.0, 6.5, 0.0, 1.0, l1) == (False, True)
    assert link1_blocked_turns(1.0, half + 1e-4, 6.5, 0.0, 1.0, l1) == (True, False)  # stops short of it
    assert link1_blocked_turns(1.0, half - 1e-4, 6.5, 0.0, 1.0, l1) == (True, True)
    # An obstacle over the shoulder shuts both ways.
    assert link1_blocked_turns(0.5, 1.0, 0.2, 0.0, 0.5, l1) == (True, True)


def test_link1_blocked_turns_agrees_with_sweeping_the_link():
    """3,000 random turns and obstacles, against link 1 swept through 20,001 angles of each way."""
    l1, count = 6.0, 3000
    rng = np.random.default_rng(1)
    theta1, target = rng.uniform(-4.0, 4.0, count), rng.uniform(-4.0, 4.0, count)
    distance, bearing, radius = (
        rng.uniform(0.3, 9.0, count),
        rng.uniform(-np.pi, np.pi, count),
        rng.uniform(0.1, 2.0, count),
    )
    ox, oy = distance * np.cos(bearing), distance * np.sin(bearing)
    counter, clockwise = link1_blocked_turns(theta1, target, ox, oy, radius, l1)
    steps = np.linspace(0.0, 1.0, 20001)
    for i in range(count):
        turn = (target[i] - theta1[i]) % (2 * np.pi)
        ways = (theta1[i] + steps * turn, theta1[i] - steps * (2 * np.pi - turn))
        swept = tuple(_link1_sweeps_into(way, ox[i], oy[i], radius[i], l1) for way in ways)
        assert swept == (counter[i], clockwise[i]), i
    assert 0.3 < counter.mean() < 0.7 and 0.3 < clockwise.mean() < 0.7
    needs("train")  # the features extractor calls it on torch tensors
    import torch

    in_torch = link1_blocked_turns(
        *(torch.as_tensor(v) for v in (theta1, target, ox, oy, radius)), l1, xp=torch
    )
    np.testing.assert_array_equal(in_torch[0].numpy(), counter)
    np.testing.assert_array_equal(in_torch[1].numpy(), clockwise)
