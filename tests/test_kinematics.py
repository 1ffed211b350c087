"""Kinematics of system (1): known cases, identities, and the exact flow against integration."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from arm_nav_env.kinematics import (
    elbow_position,
    exact_flow_scalar,
    forward_kinematics,
    inverse_kinematics,
    joint_rates_as_printed,
)

Array = NDArray[np.float64]
L1 = L2 = 6.0
angle1 = st.floats(-np.pi, np.pi)
angle2 = st.floats(0.05, np.pi - 0.05)  # the branch 0 < θ2 < π, off the singular ends


@pytest.mark.parametrize(
    ("theta1", "theta2", "expected"),
    [
        (np.pi / 2, np.pi / 2, (6.0, 6.0)),
        (0.0, np.pi, (12.0, 0.0)),  # fully stretched
        (0.0, 0.0, (0.0, 0.0)),  # folded back
        (np.pi, np.pi / 2, (-6.0, 6.0)),
        (np.pi / 3, 2 * np.pi / 3, (6 * np.cos(np.pi / 3) + 6, 6 * np.sin(np.pi / 3))),
    ],
)
def test_forward_kinematics_known_cases(theta1, theta2, expected):
    x, y = forward_kinematics(theta1, theta2, L1, L2)
    assert (x, y) == pytest.approx(expected, abs=1e-12)


# The reference for system (1): θ̇ = J(θ)⁻¹ u, with J written out by hand.
def jacobian(theta1: ArrayLike, theta2: ArrayLike, l1: float, l2: float) -> Array:
    """The Jacobian ``∂(x, y)/∂(θ1, θ2)``, shape ``(..., 2, 2)``."""
    phi = np.add(theta1, theta2)
    s1, c1 = np.sin(theta1), np.cos(theta1)
    s12, c12 = np.sin(phi), np.cos(phi)
    row_x = np.stack([-l1 * s1 + l2 * s12, l2 * s12], axis=-1)
    row_y = np.stack([l1 * c1 - l2 * c12, -l2 * c12], axis=-1)
    return np.stack([row_x, row_y], axis=-2)


def joint_rates(
    theta1: ArrayLike, theta2: ArrayLike, u1: ArrayLike, u2: ArrayLike, l1: float, l2: float
) -> tuple[Array, Array]:
    """Joint rates ``θ̇ = J(θ)⁻¹ u`` for the end-effector velocity ``u = (u1, u2)``.

    ``det J = −l1 l2 sin θ2``, so the rates are unbounded at the singular
    configurations ``sin θ2 = 0``.
    """
    phi = np.add(theta1, theta2)
    s1, c1 = np.sin(theta1), np.cos(theta1)
    s12, c12 = np.sin(phi), np.cos(phi)
    det = -l1 * l2 * np.sin(theta2)
    theta1_dot = (-l2 * c12 * u1 - l2 * s12 * u2) / det
    theta2_dot = (-(l1 * c1 - l2 * c12) * u1 + (-l1 * s1 + l2 * s12) * u2) / det
    return theta1_dot, theta2_dot


def test_elbow_and_link_lengths():
    theta1, theta2 = 0.7, 1.9
    ex, ey = elbow_position(theta1, L1)
    x, y = forward_kinematics(theta1, theta2, L1, L2)
    assert np.hypot(ex, ey) == pytest.approx(L1)
    assert np.hypot(x - ex, y - ey) == pytest.approx(L2)


def test_inverse_kinematics_known_case_and_unequal_links():
    assert inverse_kinematics(6.0, 6.0, L1, L2) == pytest.approx((np.pi / 2, np.pi / 2))
    theta1, theta2 = inverse_kinematics(5.0, 0.0, 4.0, 3.0)
    # 3-4-5 triangle: the elbow angle between the links is 90°.
    assert theta2 == pytest.approx(np.pi / 2)
    assert forward_kinematics(theta1, theta2, 4.0, 3.0) == pytest.approx((5.0, 0.0))


@given(angle1, angle2)
def test_inverse_of_forward_is_identity(theta1, theta2):
    x, y = forward_kinematics(theta1, theta2, L1, L2)
    t1, t2 = inverse_kinematics(x, y, L1, L2, theta1_reference=theta1)
    assert (t1, t2) == pytest.approx((theta1, theta2), abs=1e-9)


def test_inverse_kinematics_unwraps_theta1_towards_the_reference():
    x, y = forward_kinematics(3.0, 1.0, L1, L2)
    t1, _ = inverse_kinematics(x, y, L1, L2, theta1_reference=3.0 + 4 * np.pi)
    assert t1 == pytest.approx(3.0 + 4 * np.pi)


def test_batched_calls_equal_scalar_calls():
    rng = np.random.default_rng(1)
    t1, t2 = rng.uniform(-3, 3, 50), rng.uniform(0.1, 3.0, 50)
    xs, ys = forward_kinematics(t1, t2, L1, L2)
    for i in range(50):
        assert (xs[i], ys[i]) == pytest.approx(forward_kinematics(t1[i], t2[i], L1, L2), abs=1e-14)


def test_system_1_as_printed_equals_inverse_jacobian_rates():
    rng = np.random.default_rng(0)
    n = 20_000
    t1, t2 = rng.uniform(-np.pi, np.pi, n), rng.uniform(0.05, np.pi - 0.05, n)
    u1, u2 = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    rates = np.array(joint_rates(t1, t2, u1, u2, L1, L2))
    printed = np.array(joint_rates_as_printed(t1, t2, u1, u2, L1, L2))
    assert np.max(np.abs(rates - printed) / np.maximum(1.0, np.abs(rates))) < 1e-12


@given(angle1, angle2, st.floats(-1, 1), st.floats(-1, 1))
def test_joint_rates_reproduce_the_end_effector_velocity(theta1, theta2, u1, u2):
    rates = np.array(joint_rates(theta1, theta2, u1, u2, L1, L2))
    velocity = jacobian(theta1, theta2, L1, L2) @ rates
    assert velocity == pytest.approx([u1, u2], abs=1e-9)


@pytest.mark.parametrize(
    ("start", "velocity", "duration"),
    [((6.0, 7.0), (0.15, -0.98), 5.0), ((8.0, -5.0), (-0.3, 0.9), 8.0), ((-7.0, 8.0), (1.0, -0.1), 6.0)],
)
def test_exact_flow_equals_tight_integration_of_system_1(start, velocity, duration):
    theta1, theta2 = inverse_kinematics(*start, L1, L2)
    u1, u2 = velocity

    def rhs(_t, state):
        return joint_rates_as_printed(state[0], state[1], u1, u2, L1, L2)

    times = np.linspace(0.0, duration, 11)
    solution = solve_ivp(rhs, (0.0, duration), [theta1, theta2], rtol=1e-10, atol=1e-12, t_eval=times)
    flow_t1, flow_t2, x, y = np.vectorize(exact_flow_scalar)(
        theta1, start[0], start[1], u1, u2, times, L1, L2
    )
    assert flow_t1 == pytest.approx(solution.y[0], abs=1e-8)
    assert flow_t2 == pytest.approx(solution.y[1], abs=1e-8)
    assert np.array([x, y]) == pytest.approx(np.array(forward_kinematics(flow_t1, flow_t2, L1, L2)), abs=1e-9)
