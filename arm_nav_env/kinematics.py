"""Kinematics of the paper's 2-link revolute arm (system (1)).

Conventions are the paper's (DESIGN.md): the end-effector is
``P = (l1 cos θ1 − l2 cos(θ1+θ2), l1 sin θ1 − l2 sin(θ1+θ2))``, the elbow is
``(l1 cos θ1, l1 sin θ1)`` and the arm lives on the branch ``0 < θ2 < π``.

Every function is pure numpy and broadcasts: pass Python floats for one arm
or arrays of any shape for a batch. Lengths are in metres, angles in radians,
rates in rad/s and velocities in m/s.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

TWO_PI = 2.0 * np.pi


def forward_kinematics(theta1: ArrayLike, theta2: ArrayLike, l1: float, l2: float) -> tuple[Array, Array]:
    """End-effector ``(x, y)`` of the arm at joint angles ``(θ1, θ2)``."""
    phi = np.add(theta1, theta2)
    x = l1 * np.cos(theta1) - l2 * np.cos(phi)
    y = l1 * np.sin(theta1) - l2 * np.sin(phi)
    return x, y


def elbow_position(theta1: ArrayLike, l1: float) -> tuple[Array, Array]:
    """The elbow joint ``(l1 cos θ1, l1 sin θ1)``, where link 1 meets link 2."""
    return l1 * np.cos(theta1), l1 * np.sin(theta1)


def _clip_unit(value: Array) -> Array:
    # Round-off can push a cosine a few ulps outside [-1, 1] at the reach limits.
    return np.minimum(np.maximum(value, -1.0), 1.0)


def inverse_kinematics(
    x: ArrayLike,
    y: ArrayLike,
    l1: float,
    l2: float,
    theta1_reference: ArrayLike | None = None,
) -> tuple[Array, Array]:
    """Joint angles of the end-effector position ``(x, y)``: θ1(0), θ2(0) of system (1).

    ``θ1 = atan2(y, x) + acos((x²+y²+l1²−l2²) / (2 l1 √(x²+y²)))`` (erratum E4:
    the printed ``tan²`` is ``atan2``) and ``θ2 = acos((l1²+l2²−x²−y²) / (2 l1 l2))``,
    which is the branch ``0 ≤ θ2 ≤ π``. With ``theta1_reference``, θ1 is shifted by
    a whole number of turns to the value nearest the reference, so that θ1 is
    unwrapped continuously along a path. Positions outside the reachable annulus
    are clipped to its edge.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    d_squared = x * x + y * y
    d = np.sqrt(d_squared)
    # At d = 0 (only reachable with l1 = l2) any θ1 is valid; the max keeps it finite.
    cos_shoulder = _clip_unit((d_squared + l1 * l1 - l2 * l2) / (2.0 * l1 * np.maximum(d, 1e-300)))
    theta1 = np.arctan2(y, x) + np.arccos(cos_shoulder)
    theta2 = np.arccos(_clip_unit((l1 * l1 + l2 * l2 - d_squared) / (2.0 * l1 * l2)))
    if theta1_reference is not None:
        theta1 = theta1 + TWO_PI * np.round((theta1_reference - theta1) / TWO_PI)
    return theta1, theta2


def joint_rates_as_printed(
    theta1: ArrayLike, theta2: ArrayLike, u1: ArrayLike, u2: ArrayLike, l1: float, l2: float
) -> tuple[Array, Array]:
    """System (1) exactly as printed in the paper, with ϑ = atan2(y, x) and d = |P|.

    The tests show that it equals ``θ̇ = J(θ)⁻¹ u``.
    """
    phi = np.add(theta1, theta2)
    x, y = forward_kinematics(theta1, theta2, l1, l2)
    d = np.hypot(x, y)
    vartheta = np.arctan2(y, x)
    cos_v, sin_v = np.cos(vartheta), np.sin(vartheta)
    radial = u1 * cos_v + u2 * sin_v
    theta1_dot = (u2 * cos_v - u1 * sin_v) / d + radial * (l1 * np.cos(theta1 - vartheta) - d) / (
        l1 * d * np.sin(theta1 - vartheta)
    )
    theta2_dot = (l1 * np.cos(theta1) - l2 * np.cos(phi)) / (l1 * l2 * np.sin(theta2)) * u1 + (
        l1 * np.sin(theta1) - l2 * np.sin(phi)
    ) / (l1 * l2 * np.sin(theta2)) * u2
    return theta1_dot, theta2_dot


def exact_flow(
    theta1: ArrayLike,
    x: ArrayLike,
    y: ArrayLike,
    u1: ArrayLike,
    u2: ArrayLike,
    t: ArrayLike,
    l1: float,
    l2: float,
) -> tuple[Array, Array, Array, Array]:
    """State after holding the end-effector velocity ``u`` for ``t`` seconds.

    Under a zero-order hold system (1) moves the end-effector on the straight
    line ``P(t) = P(0) + u t``; the joint angles are the inverse kinematics of
    that point on the same branch, θ1 unwrapped from its value at ``t = 0``.
    Valid while the segment stays off the singular configurations (the caller
    checks that with :func:`arm_nav_env.geometry.annulus_exit_time`).
    Returns ``(θ1, θ2, x, y)`` at time ``t``.
    """
    x_t = np.add(x, np.multiply(u1, t))
    y_t = np.add(y, np.multiply(u2, t))
    theta1_t, theta2_t = inverse_kinematics(x_t, y_t, l1, l2, theta1_reference=theta1)
    return theta1_t, theta2_t, x_t, y_t
