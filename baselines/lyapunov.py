"""The paper's Lyapunov-based controller, eqs. (4)/(5), as a batched analytic policy.

With ``D = ‖p − P‖``, ``D0 = ‖p − P(0)‖`` and the avoidance sum
``S = Σ_{l=0..q} α_l β_l / R_l`` (l = 0 is the singular line, erratum E2):

- ``variant="corrected"`` (default), eq. (4) expanded:
  ``u1 = |v0| [(p1 − x) − (p2 − y) S] / (D0 √(1 + S²))``,
  ``u2 = |v0| [(p2 − y) + (p1 − x) S] / (D0 √(1 + S²))``.
  This is ``v (cos(ξ + ε), sin(ξ + ε))`` with ``ε = atan S``, and gives the
  Lyapunov derivative of Theorem 1, ``dL/dt = −|v0| D² / (D0 √(1 + S²)) < 0``.
- ``variant="as-printed"``: eq. (5) exactly as printed, ``u2`` with
  ``− (p1 − x) S`` (erratum E1). Kept for study; it can make ``dL/dt`` positive.

``α_l = max(0, d_max − R_l)``; ``R_0 = l2 |sin θ2|`` and ``R_l`` (l ≥ 1) is link 2's
clearance to obstacle l. ``β_0 = +1 if f_0 ≤ 0 else −1`` with
``f_0 = x p2 − y p1``, and ``β_l = +1 if f_l ≤ 0 else −1`` with
``f_l = y p1 − x p2 = −f_0`` (erratum E3, as printed).

Only the pure modules of :mod:`arm_nav_env` are imported, never the env.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from arm_nav_baselines.policy import BatchedPolicy
from arm_nav_env.core import EnvParams, as_params, params_of, real_number
from arm_nav_env.geometry import link_clearances, norm, singularity_distance
from arm_nav_env.kinematics import elbow_position, forward_kinematics
from arm_nav_env.observation import unpack_observation

Variant = Literal["corrected", "as-printed"]
VARIANTS: tuple[Variant, ...] = ("corrected", "as-printed")


def avoidance_sum(
    theta1: ArrayLike,
    theta2: ArrayLike,
    target_x: ArrayLike,
    target_y: ArrayLike,
    obstacle_x: ArrayLike,
    obstacle_y: ArrayLike,
    obstacle_radius: ArrayLike,
    obstacle_present: ArrayLike,
    *,
    l1: float,
    l2: float,
    d_max: float,
) -> NDArray[np.float64]:
    """``S = Σ_{l=0..q} α_l β_l / R_l`` of eq. (5), the singular line included.

    State arrays have the batch shape; obstacle arrays add a last axis of slots,
    and slots with ``obstacle_present == 0`` contribute nothing.
    """
    theta1 = np.asarray(theta1, dtype=np.float64)
    theta2 = np.asarray(theta2, dtype=np.float64)
    x, y = forward_kinematics(theta1, theta2, l1, l2)
    f0 = x * target_y - y * target_x
    r0 = singularity_distance(theta2, l2)
    singular_term = np.maximum(0.0, d_max - r0) * np.where(f0 <= 0.0, 1.0, -1.0) / r0

    elbow_x, elbow_y = elbow_position(theta1, l1)
    _, clearance = link_clearances(
        elbow_x[..., None],
        elbow_y[..., None],
        x[..., None],
        y[..., None],
        obstacle_x,
        obstacle_y,
        obstacle_radius,
    )
    f_obstacle = -f0  # f_l = y p1 − x p2, as printed (E3)
    alpha = np.where(np.asarray(obstacle_present) > 0.5, np.maximum(0.0, d_max - clearance), 0.0)
    beta = np.where(f_obstacle <= 0.0, 1.0, -1.0)[..., None]
    obstacle_terms = np.divide(alpha * beta, clearance, out=np.zeros_like(alpha), where=alpha > 0.0)
    return singular_term + obstacle_terms.sum(axis=-1)


def lyapunov_velocity(
    theta1: ArrayLike,
    theta2: ArrayLike,
    target_x: ArrayLike,
    target_y: ArrayLike,
    start_distance: ArrayLike,
    obstacle_x: ArrayLike,
    obstacle_y: ArrayLike,
    obstacle_radius: ArrayLike,
    obstacle_present: ArrayLike,
    *,
    l1: float,
    l2: float,
    v0: float,
    d_max: float,
    variant: Variant = "corrected",
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The end-effector velocity ``(u1, u2)`` in m/s of eq. (5) (see the module docstring).

    ``start_distance`` is ``D0 = ‖p − P(0)‖``.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    s = avoidance_sum(
        theta1,
        theta2,
        target_x,
        target_y,
        obstacle_x,
        obstacle_y,
        obstacle_radius,
        obstacle_present,
        l1=l1,
        l2=l2,
        d_max=d_max,
    )
    x, y = forward_kinematics(theta1, theta2, l1, l2)
    dx, dy = np.subtract(target_x, x), np.subtract(target_y, y)
    gain = v0 / (np.asarray(start_distance) * np.sqrt(1.0 + s * s))
    u1 = gain * (dx - dy * s)
    u2 = gain * (dy + dx * s) if variant == "corrected" else gain * (dy - dx * s)
    return u1, u2


class LyapunovPolicy(BatchedPolicy):
    """The paper's controller with Stable-Baselines3's ``predict`` signature.

    Everything is computed from the observation: joint angles from their cosines
    and sines, the target, the start (for ``D0``) and the obstacle slots. The
    velocity ``u`` becomes the env's action ``u / v_max``, its norm clipped to 1
    as the env clips it. Deterministic and vectorized.

    Args:
        params: the env's parameters (arm, speed ``v_max``, observation slots); the defaults' if omitted.
        v0: the paper's ``|v0|``, the speed at the start, m/s; the env's ``v_max`` if omitted.
        d_max: the paper's sensing region, m (the controller's own; Table I: 1 m).
        variant: ``"corrected"`` (default) or ``"as-printed"``.
    """

    def __init__(
        self,
        params: EnvParams | None = None,
        *,
        v0: float | None = None,
        d_max: float = 1.0,
        variant: Variant = "corrected",
    ) -> None:
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        params = as_params(params, "LyapunovPolicy")
        self.l1, self.l2, self.v_max, self.max_obstacles = (
            params.l1,
            params.l2,
            params.v_max,
            params.max_obstacles,
        )
        self.v0 = real_number("v0", params.v_max if v0 is None else v0, above=0.0)
        self.d_max = real_number("d_max", d_max, above=0.0)
        self.variant = variant

    @classmethod
    def from_env(cls, env: Any, variant: Variant = "corrected", d_max: float = 1.0) -> LyapunovPolicy:
        """The law for an env's arm, speed and slots (single or vector, wrapped or not); ``|v0|`` is its
        ``v_max``, the paper's 1 m/s by default."""
        return cls(params_of(env), d_max=d_max, variant=variant)

    def __repr__(self) -> str:
        return (
            f"LyapunovPolicy(l1={self.l1}, l2={self.l2}, v0={self.v0}, d_max={self.d_max}, "
            f"v_max={self.v_max}, variant={self.variant!r})"
        )

    def velocity(self, observation: np.ndarray) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The paper's ``(u1, u2)`` in m/s for an observation or a batch."""
        fields = unpack_observation(np.asarray(observation, dtype=np.float64), self.max_obstacles)
        self._check_arm(fields)
        start_distance = norm(fields.target_x - fields.start_x, fields.target_y - fields.start_y)
        return lyapunov_velocity(
            fields.theta1,
            fields.theta2,
            fields.target_x,
            fields.target_y,
            start_distance,
            fields.obstacle_x,
            fields.obstacle_y,
            fields.obstacle_radius,
            fields.obstacle_present,
            l1=self.l1,
            l2=self.l2,
            v0=self.v0,
            d_max=self.d_max,
            variant=self.variant,
        )

    def predict_batch(
        self, batch: np.ndarray, state: Any, episode_start: np.ndarray | None, deterministic: bool
    ) -> tuple[np.ndarray, None]:
        """The law's actions ``u / v_max`` (norm clipped to 1) for observations ``(N, D)``."""
        with np.errstate(divide="ignore", invalid="ignore"):  # undefined rows stand still, below
            u1, u2 = self.velocity(batch)
            action = np.stack((u1, u2), axis=-1) / self.v_max
            norm = np.linalg.norm(action, axis=-1, keepdims=True)
            action = action / np.maximum(norm, 1.0)
        # Where the law is undefined (the end-effector exactly on the target or an obstacle's centre on the
        # link), the arm stands still: stopping is always safe.
        action[~np.isfinite(action).all(axis=-1)] = 0.0
        return action, None

    def _check_arm(self, fields: Any) -> None:
        # The observation carries the elbow and end-effector, so the links' lengths are checkable.
        link1 = norm(fields.elbow_x, fields.elbow_y)
        link2 = norm(fields.end_effector_x - fields.elbow_x, fields.end_effector_y - fields.elbow_y)
        if np.any(np.abs(link1 - self.l1) > 1e-3 * self.l1) or np.any(
            np.abs(link2 - self.l2) > 1e-3 * self.l2
        ):
            raise ValueError(
                f"observation comes from an arm with l1 ≈ {float(np.mean(link1)):.3f} m, "
                f"l2 ≈ {float(np.mean(link2)):.3f} m, but this policy has l1 = {self.l1}, l2 = {self.l2}; "
                "build it with LyapunovPolicy.from_env(env)"
            )
