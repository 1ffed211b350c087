"""Kinematics of the paper's 2-link revolute arm (system (1)).

Conventions are the paper's: the end-effector is
``P = (l1 cos θ1 − l2 cos(θ1+θ2), l1 sin θ1 − l2 sin(θ1+θ2))``, the elbow is
``(l1 cos θ1, l1 sin θ1)`` and the arm lives on the branch ``0 < θ2 < π``.

The math is written once, as compiled scalar functions (``*_scalar``, numba
``@njit``) that the step kernels of :mod:`arm_nav_env.core` call. The public
functions without the suffix are the same functions as numpy generalised
ufuncs: they broadcast over arrays of any shape and also take Python floats.
Lengths are in metres, angles in radians, rates in rad/s, velocities in m/s.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from arm_nav_env.compiled import INLINED, lazy_guvectorize

Array = NDArray[np.float64]

TWO_PI = 2.0 * math.pi

_SCALAR = INLINED
_LEAF = {"cache": True, "inline": "always"}
"""Tiny helpers are inlined where they are called: compiling each on its own costs more at a cold start."""


@njit(**_SCALAR)
def forward_kinematics_scalar(theta1: float, theta2: float, l1: float, l2: float) -> tuple[float, float]:
    """End-effector ``(x, y)`` at joint angles ``(θ1, θ2)``."""
    phi = theta1 + theta2
    return l1 * math.cos(theta1) - l2 * math.cos(phi), l1 * math.sin(theta1) - l2 * math.sin(phi)


@njit(**_LEAF)
def commanded_velocity_scalar(a1: float, a2: float, v_max: float) -> tuple[float, float]:
    """The end-effector velocity ``u`` (m/s) that the finite normalised action ``a`` commands: ``v_max a``, with
    ``a`` first scaled to norm 1 where its norm is above 1. The step and the safety filter both take it from
    here, so the filter checks the velocity the env runs."""
    # The norm comes from hypot: correctly rounded, and no overflow for huge finite actions. It costs a tenth
    # of a step's row, so an action whose sum of squares is below 1 by far more than that sum's rounding (a
    # few 1e-16) skips it: its norm is below 1 either way, and nothing is scaled.
    scale = v_max
    if a1 * a1 + a2 * a2 >= 1.0 - 1e-9:
        size = math.hypot(a1, a2)
        if size > 1.0:
            scale = v_max / size
    return a1 * scale, a2 * scale


@njit(**_LEAF)
def elbow_position_scalar(theta1: float, l1: float) -> tuple[float, float]:
    """The elbow ``(l1 cos θ1, l1 sin θ1)``, where link 1 meets link 2."""
    return elbow_of_cosine_sine_scalar(math.cos(theta1), math.sin(theta1), l1)


@njit(**_LEAF)
def elbow_of_cosine_sine_scalar(cos_theta1: float, sin_theta1: float, l1: float) -> tuple[float, float]:
    """The elbow from ``cos θ1, sin θ1`` (where the caller has them already)."""
    return l1 * cos_theta1, l1 * sin_theta1


@njit(**_LEAF)
def _clip_unit(value: float) -> float:
    # Round-off can push a cosine a few ulps outside [-1, 1] at the reach limits.
    return min(max(value, -1.0), 1.0)


@njit(**_SCALAR)
def pose_scalar(
    x: float, y: float, l1: float, l2: float, theta1_reference: float
) -> tuple[float, float, float, float, float, float]:
    """``(θ1, θ2, cos θ1, sin θ1, cos θ2, sin θ2)`` of the end-effector at ``(x, y)``: θ1(0), θ2(0) of system (1).

    ``θ1 = atan2(y, x) + acos((x²+y²+l1²−l2²) / (2 l1 √(x²+y²)))`` (erratum E4:
    the printed ``tan²`` is ``atan2``) and ``θ2 = acos((l1²+l2²−x²−y²) / (2 l1 l2))``,
    the branch ``0 ≤ θ2 ≤ π``. θ1 is shifted by whole turns to the value nearest
    ``theta1_reference`` (unwrapped along a path); a NaN reference leaves it as is.
    Positions outside the reachable annulus are clipped to its edge. The cosines
    and sines come from the same quantities by the angle-sum identity (no
    further trigonometric calls, which dominate a step's cost); every kernel
    takes a pose's trigonometry from here.
    """
    d_squared = x * x + y * y
    d = math.sqrt(d_squared)
    # At d = 0 (only reachable with l1 = l2) any θ1 is valid; the max keeps it finite.
    cos_shoulder = _clip_unit((d_squared + l1 * l1 - l2 * l2) / (2.0 * l1 * max(d, 1e-300)))
    cos_theta2 = _clip_unit((l1 * l1 + l2 * l2 - d_squared) / (2.0 * l1 * l2))
    theta1 = math.atan2(y, x) + math.acos(cos_shoulder)
    theta2 = math.acos(cos_theta2)
    if not math.isnan(theta1_reference):
        # np.rint rounds half to even, as np.round does, without compiling np.round's overload.
        theta1 += TWO_PI * np.rint((theta1_reference - theta1) / TWO_PI)
    # θ1 = φ + α with cos φ = x/d, sin φ = y/d (atan2(0, 0) = 0) and cos α = cos_shoulder, sin α ≥ 0.
    cos_phi, sin_phi = (x / d, y / d) if d > 0.0 else (1.0, 0.0)
    sin_shoulder = math.sqrt(max((1.0 - cos_shoulder) * (1.0 + cos_shoulder), 0.0))
    cos_theta1 = cos_phi * cos_shoulder - sin_phi * sin_shoulder
    sin_theta1 = sin_phi * cos_shoulder + cos_phi * sin_shoulder
    sin_theta2 = math.sqrt(max((1.0 - cos_theta2) * (1.0 + cos_theta2), 0.0))  # θ2 ∈ [0, π]
    return theta1, theta2, cos_theta1, sin_theta1, cos_theta2, sin_theta2


@njit(**_SCALAR)
def inverse_kinematics_scalar(
    x: float, y: float, l1: float, l2: float, theta1_reference: float
) -> tuple[float, float]:
    """Joint angles ``(θ1, θ2)`` of the end-effector at ``(x, y)`` (:func:`pose_scalar`)."""
    pose = pose_scalar(x, y, l1, l2, theta1_reference)
    return pose[0], pose[1]


@njit(**_LEAF)
def exact_flow_pose_scalar(
    theta1: float, x: float, y: float, u1: float, u2: float, t: float, l1: float, l2: float
) -> tuple[float, float, float, float, float, float, float, float]:
    """``(θ1, θ2, x, y, cos θ1, sin θ1, cos θ2, sin θ2)`` after holding the end-effector velocity ``u`` for ``t`` s.

    Under a zero-order hold system (1) moves the end-effector on the straight
    line ``P(t) = P(0) + u t``; the joint angles are the inverse kinematics of
    that point on the same branch, θ1 unwrapped from its value at ``t = 0``.
    Valid while the segment stays off the singular configurations (the caller
    checks that with :func:`arm_nav_env.geometry.annulus_exit_time`).
    """
    x_t = x + u1 * t
    y_t = y + u2 * t
    theta1_t, theta2_t, cos1, sin1, cos2, sin2 = pose_scalar(x_t, y_t, l1, l2, theta1)
    return theta1_t, theta2_t, x_t, y_t, cos1, sin1, cos2, sin2


@njit(**_SCALAR)
def exact_flow_scalar(
    theta1: float, x: float, y: float, u1: float, u2: float, t: float, l1: float, l2: float
) -> tuple[float, float, float, float]:
    """``(θ1, θ2, x, y)`` of :func:`exact_flow_pose_scalar`."""
    pose = exact_flow_pose_scalar(theta1, x, y, u1, u2, t, l1, l2)
    return pose[0], pose[1], pose[2], pose[3]


# -- the same functions, broadcasting over arrays ---------------------------------

_UFUNC = {"cache": True}


@lazy_guvectorize(["void(f8, f8, f8, f8, f8[:], f8[:])"], "(),(),(),()->(),()", **_UFUNC)
def forward_kinematics(theta1, theta2, l1, l2, x, y):  # type: ignore[no-untyped-def]
    """End-effector ``(x, y)`` of the arm at joint angles ``(θ1, θ2)``; broadcasts."""
    x[0], y[0] = forward_kinematics_scalar(theta1, theta2, l1, l2)


@lazy_guvectorize(["void(f8, f8, f8[:], f8[:])"], "(),()->(),()", **_UFUNC)
def elbow_position(theta1, l1, x, y):  # type: ignore[no-untyped-def]
    """The elbow joint ``(l1 cos θ1, l1 sin θ1)``; broadcasts."""
    x[0], y[0] = elbow_position_scalar(theta1, l1)


@lazy_guvectorize(["void(f8, f8, f8, f8, f8, f8[:], f8[:])"], "(),(),(),(),()->(),()", **_UFUNC)
def _inverse_kinematics(x, y, l1, l2, reference, theta1, theta2):  # type: ignore[no-untyped-def]
    theta1[0], theta2[0] = inverse_kinematics_scalar(x, y, l1, l2, reference)


def inverse_kinematics(
    x: ArrayLike, y: ArrayLike, l1: float, l2: float, theta1_reference: ArrayLike | None = None
) -> tuple[Array, Array]:
    """Joint angles ``(θ1, θ2)`` of end-effector positions ``(x, y)``; broadcasts.

    See :func:`inverse_kinematics_scalar`; without ``theta1_reference`` θ1 is
    the paper's θ1(0), in ``(−π, 2π)``.
    """
    reference = math.nan if theta1_reference is None else theta1_reference
    return _inverse_kinematics(x, y, l1, l2, reference)


def joint_rates_as_printed(
    theta1: ArrayLike, theta2: ArrayLike, u1: ArrayLike, u2: ArrayLike, l1: float, l2: float
) -> tuple[Array, Array]:
    """System (1) exactly as printed in the paper, with ϑ = atan2(y, x) and d = |P|.

    The reference that the exact flow is tested against (numerically
    integrated); the tests show that it equals ``θ̇ = J(θ)⁻¹ u``.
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
