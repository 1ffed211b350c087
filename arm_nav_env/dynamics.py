"""The batched transition, observation and reward: one implementation for every env.

:class:`TwoLinkArmObstaclesEnv` runs it on batches of one and
:class:`TwoLinkArmObstaclesVectorEnv` on batches of N, so the two agree by
construction. Pure numpy; state arrays have shape ``(N,)``, obstacle arrays
``(N, M)`` with ``M = max_obstacles`` slots.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from arm_nav_env.geometry import (
    annulus_exit_time,
    disk_entry_time,
    norm,
    segment_circle_gap,
    singularity_distance,
    singularity_free_radii,
)
from arm_nav_env.kinematics import elbow_position, exact_flow, inverse_kinematics
from arm_nav_env.scenario import Scenario

Array = NDArray[np.float64]

# An empty obstacle slot is a disk of radius −inf far away: its clearance is
# +inf, so no masking is needed on the hot path.
_EMPTY_SLOT_CENTRE = 1.0e6
_EMPTY_SLOT_RADIUS = -np.inf
MAX_SUBSTEPS = 64


@dataclass(frozen=True)
class ArmModel:
    """Arm, control and termination parameters (lengths in m, times in s)."""

    l1: float = 6.0
    l2: float = 6.0
    dt: float = 0.1
    v_max: float = 1.0
    """Largest end-effector speed in m/s; an action of norm 1 commands it."""
    singularity_margin: float = 0.25
    """The episode ends as singular when R0 = l2 |sin θ2| falls to this."""
    safety_margin: float = 0.25
    """``info["cost"]`` is 1 within this clearance of an obstacle."""
    collision_resolution: float = 0.05
    """Largest motion of any point of link 2 between two collision checks."""

    def __post_init__(self) -> None:
        for name in ("l1", "l2", "dt", "v_max", "collision_resolution"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        if not (math.isfinite(self.safety_margin) and self.safety_margin >= 0.0):
            raise ValueError(f"safety_margin must be finite and >= 0, got {self.safety_margin}")
        singularity_free_radii(self.l1, self.l2, self.singularity_margin)  # validates the margin

    @property
    def reach(self) -> float:
        """Outer radius ``l1 + l2`` of the reachable annulus, m."""
        return self.l1 + self.l2

    @cached_property
    def safe_radii(self) -> tuple[float, float]:
        """Radii of the annulus where ``R0 > singularity_margin``."""
        return singularity_free_radii(self.l1, self.l2, self.singularity_margin)


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the named reward terms; every weighted term is reported in ``info``.

    ``reward = progress·Δdistance + success·[reached] − collision·[collided]
    − singularity·[singular] − time − control·|a|² − proximity·max(0, 1 − clearance/safety_margin)``.
    """

    progress: float = 1.0
    """Per metre of distance to the target gained in the step."""
    success: float = 10.0
    collision: float = 50.0
    singularity: float = 50.0
    time: float = 0.01
    """Per step."""
    control: float = 0.001
    """Per unit of squared normalised action."""
    proximity: float = 1.0
    """Per step, scaled by how deep the arm is inside the safety margin."""

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if not math.isfinite(value):
                raise ValueError(f"reward weight {item.name} must be finite, got {value}")


REWARD_TERMS = tuple(f"reward_{item.name}" for item in fields(RewardWeights))


@dataclass
class ScenarioBatch:
    """N scenarios as arrays, one row per env; ``obstacle_*`` have ``max_obstacles`` columns."""

    start: Array  # (N, 2)
    target: Array  # (N, 2)
    target_radius: Array  # (N,)
    obstacle_x: Array  # (N, M)
    obstacle_y: Array  # (N, M)
    obstacle_radius: Array  # (N, M)
    present: NDArray[np.bool_]  # (N, M)
    start_distance: Array  # (N,) ‖target − start‖, the paper's ‖p − P(0)‖

    @classmethod
    def empty(cls, num_envs: int, max_obstacles: int) -> ScenarioBatch:
        """A batch with every slot empty; fill it with :meth:`set_row`."""
        shape = (num_envs, max_obstacles)
        return cls(
            start=np.zeros((num_envs, 2)),
            target=np.zeros((num_envs, 2)),
            target_radius=np.zeros(num_envs),
            obstacle_x=np.full(shape, _EMPTY_SLOT_CENTRE),
            obstacle_y=np.full(shape, _EMPTY_SLOT_CENTRE),
            obstacle_radius=np.full(shape, _EMPTY_SLOT_RADIUS),
            present=np.zeros(shape, dtype=bool),
            start_distance=np.ones(num_envs),
        )

    @classmethod
    def from_scenarios(cls, scenarios: Sequence[Scenario], max_obstacles: int) -> ScenarioBatch:
        """Stack scenarios into a batch."""
        batch = cls.empty(len(scenarios), max_obstacles)
        for index, scenario in enumerate(scenarios):
            batch.set_row(index, scenario)
        return batch

    def take(self, rows: NDArray[np.intp]) -> ScenarioBatch:
        """The sub-batch of ``rows`` (copies)."""
        return ScenarioBatch(*(getattr(self, item.name)[rows] for item in fields(self)))

    def set_row(self, index: int, scenario: Scenario) -> None:
        """Write ``scenario`` into row ``index``."""
        count = len(scenario.obstacles)
        self.start[index] = scenario.start
        self.target[index] = scenario.target
        self.target_radius[index] = scenario.target_radius
        self.start_distance[index] = math.dist(scenario.start, scenario.target)
        self.obstacle_x[index] = _EMPTY_SLOT_CENTRE
        self.obstacle_y[index] = _EMPTY_SLOT_CENTRE
        self.obstacle_radius[index] = _EMPTY_SLOT_RADIUS
        self.present[index] = False
        if count:
            ox, oy, r = np.asarray(scenario.obstacles, dtype=np.float64).T
            self.obstacle_x[index, :count] = ox
            self.obstacle_y[index, :count] = oy
            self.obstacle_radius[index, :count] = r
            self.present[index, :count] = True


@dataclass
class ArmState:
    """Joint angles and end-effector position of N arms."""

    theta1: Array
    theta2: Array
    x: Array
    y: Array

    @classmethod
    def at_start(cls, model: ArmModel, batch: ScenarioBatch) -> ArmState:
        """The paper's initial configuration θ1(0), θ2(0) for each scenario's start."""
        x, y = batch.start[:, 0].copy(), batch.start[:, 1].copy()
        theta1, theta2 = inverse_kinematics(x, y, model.l1, model.l2)
        return cls(theta1, theta2, x, y)


@dataclass
class Clearances:
    """Clearances of N arms to their M obstacle slots (empty slots: +inf)."""

    link2: Array
    """(N, M) link 2's clearance ``R_l`` to each obstacle."""
    away_x: Array
    """(N, M) x of ``X*_l − o_l``, from each centre to link 2's closest point."""
    away_y: Array
    smallest: Array
    """(N,) smallest clearance over both links and all obstacles."""

    def replace_rows(self, rows: NDArray[np.intp], other: Clearances, picks: NDArray[np.intp]) -> None:
        """Overwrite ``rows`` with rows ``picks`` of ``other``."""
        for item in fields(self):
            getattr(self, item.name)[rows] = getattr(other, item.name)[picks]


def arm_clearances(model: ArmModel, state: ArmState, batch: ScenarioBatch) -> Clearances:
    """Both links' clearances to every obstacle slot.

    Link 1 is checked too, since a user may lift Assumption 1.
    """
    elbow_x, elbow_y = elbow_position(state.theta1, model.l1)
    # Both links in one broadcast: axis 1 is (link 1, link 2), each from its far end to the elbow.
    zeros = np.zeros_like(state.x)
    link_start_x = np.stack((zeros, state.x), axis=1)[:, :, None]
    link_start_y = np.stack((zeros, state.y), axis=1)[:, :, None]
    clearance, dx, dy = segment_circle_gap(
        link_start_x,
        link_start_y,
        elbow_x[:, None, None],
        elbow_y[:, None, None],
        batch.obstacle_x[:, None, :],
        batch.obstacle_y[:, None, :],
        batch.obstacle_radius[:, None, :],
    )
    return Clearances(clearance[:, 1], dx[:, 1], dy[:, 1], clearance.min(axis=(1, 2)))


@dataclass
class Transition:
    """What one step did, per env."""

    state: ArmState
    clearances: Clearances
    distance: Array  # (N,)
    reached: NDArray[np.bool_]
    collided: NDArray[np.bool_]
    singular: NDArray[np.bool_]
    elapsed: Array  # (N,) seconds moved before the step ended

    @property
    def clearance(self) -> Array:
        """(N,) smallest clearance of either link."""
        return self.clearances.smallest


def action_to_velocity(model: ArmModel, action: Array) -> Array:
    """End-effector velocity ``u`` in m/s of normalised actions ``(N, 2)``, norm clipped to 1.

    Raises ``ValueError`` on a NaN or infinite action.
    """
    action = np.asarray(action, dtype=np.float64)
    if not np.isfinite(action).all():
        raise ValueError(f"action must be finite, got {action.tolist()}")
    scale = model.v_max / np.maximum(norm(action[:, 0], action[:, 1]), 1.0)
    return action * scale[:, None]


def _where_possible(mask: NDArray[np.bool_], solve: Callable[..., Array], *args: object) -> Array:
    """``solve(*args)`` where ``mask`` holds and ``inf`` elsewhere, skipping the work if nowhere."""
    if not mask.any():
        return np.full(mask.shape, np.inf)
    return np.where(mask, solve(*args), np.inf)


def step_arms(
    model: ArmModel,
    state: ArmState,
    batch: ScenarioBatch,
    velocity: Array,
    distance_before: Array,
) -> Transition:
    """Advance N arms by one control step of ``dt`` under the held velocity ``(N, 2)``.

    The end-effector moves on ``P + u t`` (the exact flow of system (1)); the step
    stops early at the first of: entering the target disk, reaching the
    singularity margin (both solved exactly on the segment), or a collision,
    found by checking link clearance at sub-steps no more than
    ``collision_resolution`` of link motion apart.
    """
    u1, u2 = velocity[:, 0], velocity[:, 1]
    dt = model.dt
    r_low, r_high = model.safe_radii
    reach = norm(u1, u2) * dt  # length of the end-effector's segment
    # The exact event times are solved only where the segment can get there.
    near_goal = distance_before - reach <= batch.target_radius
    t_goal = _where_possible(
        near_goal,
        disk_entry_time,
        state.x,
        state.y,
        u1,
        u2,
        batch.target[:, 0],
        batch.target[:, 1],
        batch.target_radius,
        dt,
    )
    radius = norm(state.x, state.y)
    near_singular = (radius - reach <= r_low) | (radius + reach >= r_high)
    t_singular = _where_possible(
        near_singular, annulus_exit_time, state.x, state.y, u1, u2, r_low, r_high, dt
    )
    t_end = np.minimum(np.minimum(t_goal, t_singular), dt)
    end = ArmState(*exact_flow(state.theta1, state.x, state.y, u1, u2, t_end, model.l1, model.l2))
    clearances = arm_clearances(model, end, batch)
    clearance = clearances.smallest
    collided = clearance <= 0.0

    # Points of link 2 move no farther than its ends: the end-effector along the
    # segment and the elbow along its arc.
    motion = np.maximum(model.l1 * np.abs(end.theta1 - state.theta1), reach * (t_end / dt))
    check = motion >= clearance  # a collision inside the step is possible only here
    if check.any():
        rows = np.flatnonzero(check)
        _find_first_contact(model, state, batch, velocity, t_end, motion, rows, end, clearances)
        collided = clearance <= 0.0
    reached = (t_goal <= t_end) & ~collided
    singular = (t_singular <= t_end) & ~collided & ~reached
    distance = norm(batch.target[:, 0] - end.x, batch.target[:, 1] - end.y)
    return Transition(end, clearances, distance, reached, collided, singular, t_end)


def _find_first_contact(
    model: ArmModel,
    state: ArmState,
    batch: ScenarioBatch,
    velocity: Array,
    t_end: Array,
    motion: Array,
    rows: NDArray[np.intp],
    end: ArmState,
    clearances: Clearances,
) -> None:
    """Move the rows that touch an obstacle inside the step back to the first sub-step in contact.

    Updates ``end``, ``clearances`` and ``t_end`` in place.
    """
    substeps = int(min(MAX_SUBSTEPS, max(1, math.ceil(motion[rows].max() / model.collision_resolution))))
    fractions = np.arange(1, substeps + 1) / substeps  # (K,)
    times = t_end[rows, None] * fractions  # (R, K)
    sub = ArmState(
        *exact_flow(
            state.theta1[rows, None],
            state.x[rows, None],
            state.y[rows, None],
            velocity[rows, 0, None],
            velocity[rows, 1, None],
            times,
            model.l1,
            model.l2,
        )
    )
    flat = ArmState(*(a.reshape(-1) for a in (sub.theta1, sub.theta2, sub.x, sub.y)))
    flat_batch = batch.take(np.repeat(rows, substeps))
    sub_clearances = arm_clearances(model, flat, flat_batch)
    in_contact = (sub_clearances.smallest <= 0.0).reshape(len(rows), substeps)
    hit = in_contact.any(axis=1)
    if not hit.any():
        return
    first = in_contact.argmax(axis=1)
    pick = np.arange(len(rows)) * substeps + first
    hit_rows = rows[hit]
    pick = pick[hit]
    for name in ("theta1", "theta2", "x", "y"):
        getattr(end, name)[hit_rows] = getattr(flat, name)[pick]
    clearances.replace_rows(hit_rows, sub_clearances, pick)
    t_end[hit_rows] = times.reshape(-1)[pick]


def reward_terms(
    weights: RewardWeights,
    model: ArmModel,
    transition: Transition,
    previous_distance: Array,
    action: Array,
) -> dict[str, Array]:
    """The weighted reward terms of a step, each ``(N,)``; the reward is their sum."""
    proximity = np.maximum(0.0, 1.0 - transition.clearance / max(model.safety_margin, 1e-12))
    return {
        "reward_progress": weights.progress * (previous_distance - transition.distance),
        "reward_success": weights.success * transition.reached,
        "reward_collision": -weights.collision * transition.collided,
        "reward_singularity": -weights.singularity * transition.singular,
        "reward_time": np.full(len(previous_distance), -weights.time),
        "reward_control": -weights.control * np.einsum("ij,ij->i", action, action),
        "reward_proximity": -weights.proximity * np.minimum(proximity, 1.0),
    }


# Codes of Transition outcomes; index into TERMINATION_REASONS.
TERMINATION_REASONS: tuple[str | None, ...] = (None, "success", "collision", "singularity")


def termination_codes(transition: Transition) -> NDArray[np.int8]:
    """0 while running, else the index of the reason in :data:`TERMINATION_REASONS`."""
    codes = np.zeros(len(transition.distance), dtype=np.int8)
    codes[transition.singular] = 3
    codes[transition.collided] = 2
    codes[transition.reached] = 1
    return codes


def state_info(
    model: ArmModel, state: ArmState, distance: Array, clearance: Array, elapsed: Array
) -> dict[str, Array]:
    """The per-env measurements reported in ``info``, each ``(N,)``."""
    return {
        "distance": distance,
        "clearance": clearance,
        "singularity_distance": singularity_distance(state.theta2, model.l2),
        "lyapunov": 0.5 * distance * distance,
        "cost": (clearance < model.safety_margin).astype(np.float64),
        "time": elapsed,
    }
