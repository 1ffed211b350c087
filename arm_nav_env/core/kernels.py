"""The compiled kernels of the functional core: one scalar function per row, and batched loops over rows.

Each batched kernel is one loop over a range of rows, compiled once without
the GIL (:func:`arm_nav_env.compiled.row_kernel`); batches of
:data:`~arm_nav_env.compiled.PARALLEL_MIN_ROWS` rows or more are split over
threads (:func:`arm_nav_env.compiled.run_rows`).
Every index is a name of the declaration (:mod:`arm_nav_env.core.layout`):
``arm[i, ARM.x]``, ``constants[CONSTANT.weight_time]``. Kernels index 2-D
arrays by row and column: row slices cost more.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from arm_nav_env.collision import CONTACT_TOLERANCE, first_contact_time_scalar
from arm_nav_env.compiled import KERNEL_ONLY, row_kernel
from arm_nav_env.core.layout import (
    ARM,
    ARM_SLOT,
    COLLISION,
    CONSTANT,
    INFO,
    OBSERVATION_HEAD,
    OBSERVATION_SLOT,
    OBSTACLE,
    REWARD_ROWS,
    SINGULARITY,
    SUCCESS,
    TASK,
)
from arm_nav_env.geometry import (
    annulus_exit_time_scalar,
    disk_entry_time_scalar,
    link_gaps_scalar,
    norm_scalar,
    singularity_distance_of_sine_scalar,
)
from arm_nav_env.kinematics import (
    commanded_velocity_scalar,
    elbow_of_cosine_sine_scalar,
    exact_flow_pose_scalar,
    pose_scalar,
)

Array = NDArray[np.float64]

# The declaration's indices by short names: K constant, A arm column, A_SLOT arm slot column, T task
# column, T_SLOT table slot column (an obstacle), OBS and OBS_SLOT observation entries, RR (reward) and INFO_AT rows.
K, A, A_SLOT, T, T_SLOT = CONSTANT.index, ARM.index, ARM_SLOT.index, TASK.index, OBSTACLE.index
OBS, OBS_SLOT, RR, INFO_AT = OBSERVATION_HEAD.index, OBSERVATION_SLOT.index, REWARD_ROWS.index, INFO.index
ARM_SIZE, TASK_SIZE = ARM.size, TASK.size  # where the slots start in a state's and a table's row
ARM_SLOT_SIZE, OBSTACLE_SIZE = ARM_SLOT.size, OBSTACLE.size
HEAD_SIZE, SLOT_SIZE = OBSERVATION_HEAD.size, OBSERVATION_SLOT.size
REWARD_ROWS_SIZE, INFO_SIZE = REWARD_ROWS.size, INFO.size


@njit(**KERNEL_ONLY)
def measure_pose_row(
    elbow_x: float, elbow_y: float, x: float, y: float, table: Array, i: int, l1: float, l2: float, out: Array,
    row: int,
) -> float:  # fmt: skip
    """Write link 2's clearance and ``X* − o`` per slot of ``table[i]``'s obstacles into ``out[row]``'s
    slots; the smallest clearance of both links."""
    count = int(table[i, T.obstacle_count])
    smallest = math.inf
    for k in range((out.shape[1] - ARM_SIZE) // ARM_SLOT_SIZE):
        slot, obstacle = ARM_SIZE + ARM_SLOT_SIZE * k, TASK_SIZE + OBSTACLE_SIZE * k
        if k < count:
            link1, link2, away_x, away_y = link_gaps_scalar(
                elbow_x, elbow_y, x, y, table[i, obstacle + T_SLOT.x], table[i, obstacle + T_SLOT.y],
                table[i, obstacle + T_SLOT.radius], l1, l2,
            )  # fmt: skip
            out[row, slot + A_SLOT.link2_clearance] = link2
            out[row, slot + A_SLOT.away_x], out[row, slot + A_SLOT.away_y] = away_x, away_y
            smallest = min(smallest, link1, link2)
        else:
            out[row, slot + A_SLOT.link2_clearance] = math.inf
            out[row, slot + A_SLOT.away_x] = out[row, slot + A_SLOT.away_y] = 0.0
    return smallest


@njit(**KERNEL_ONLY)
def reward_row(
    constants: Array, action_norm_squared: float, previous_distance: float, distance: float, clearance: float,
    reached: bool, collided: bool, singular: bool, rewards: Array, i: int,
) -> float:  # fmt: skip
    """Write each weighted reward term (:data:`~arm_nav_env.core.layout.REWARD`) and their sum into
    ``rewards[:, i]``; the reward."""
    # The clearance never falls below zero (the step stops at the first contact), so this is at most 1.
    proximity = min(max(0.0, 1.0 - clearance / max(constants[K.safety_margin], 1e-12)), 1.0)
    rewards[RR.progress, i] = constants[K.weight_progress] * (previous_distance - distance)
    rewards[RR.success, i] = constants[K.weight_success] * reached
    rewards[RR.collision, i] = -constants[K.weight_collision] * collided
    rewards[RR.singularity, i] = -constants[K.weight_singularity] * singular
    rewards[RR.time, i] = -constants[K.weight_time]
    rewards[RR.control, i] = -constants[K.weight_control] * action_norm_squared
    rewards[RR.proximity, i] = -constants[K.weight_proximity] * proximity
    total = 0.0
    for j in range(REWARD_ROWS_SIZE):
        if j != RR.reward:
            total += rewards[j, i]
    rewards[RR.reward, i] = total
    return total


@njit(**KERNEL_ONLY)
def transition_row(
    constants: Array, table: Array, arm: Array, a1: float, a2: float, out: Array, rewards: Array, i: int
) -> tuple[bool, float, float, float, float]:
    """Row ``i`` of a transition under the normalised action ``(a1, a2)``: clip it, step, measure, earn.

    ``out[i]`` receives the next state's row, ``rewards[:, i]`` the reward and its terms.
    Returns whether the action was finite (nothing is written if not) and
    ``cos θ1, sin θ1, cos θ2, sin θ2`` of the new pose, for the observation.
    """
    l1, l2, dt, v_max = constants[K.l1], constants[K.l2], constants[K.dt], constants[K.v_max]
    if not (math.isfinite(a1) and math.isfinite(a2)):
        return False, 0.0, 0.0, 0.0, 0.0
    u1, u2 = commanded_velocity_scalar(a1, a2, v_max)
    theta1, x, y = arm[i, A.theta1], arm[i, A.x], arm[i, A.y]
    target_x, target_y, target_radius = table[i, T.target_x], table[i, T.target_y], table[i, T.target_radius]
    speed = norm_scalar(u1, u2)
    reach = speed * dt  # length of the end-effector's segment
    # The exact event times are solved only where the segment can get there.
    t_goal = math.inf
    if arm[i, A.distance] - reach <= target_radius:
        t_goal = disk_entry_time_scalar(x, y, u1, u2, target_x, target_y, target_radius, dt)
    radius = norm_scalar(x, y)
    r_low, r_high = constants[K.r_low], constants[K.r_high]
    t_singular = math.inf
    if radius - reach <= r_low or radius + reach >= r_high:
        t_singular = annulus_exit_time_scalar(x, y, u1, u2, r_low, r_high, dt)
    t_end = min(t_goal, t_singular, dt)
    t_contact = first_contact_time_scalar(
        theta1, x, y, u1, u2, t_end, arm[i, A.clearance], table, i, TASK_SIZE, int(table[i, T.obstacle_count]),
        0.0, l1, l2, constants[K.sin_floor],
    )  # fmt: skip
    t_stop = min(t_contact, t_end)
    theta1, theta2, x, y, cos1, sin1, cos2, sin2 = exact_flow_pose_scalar(
        theta1, x, y, u1, u2, t_stop, l1, l2
    )
    elbow_x, elbow_y = elbow_of_cosine_sine_scalar(cos1, sin1, l1)
    clearance = measure_pose_row(elbow_x, elbow_y, x, y, table, i, l1, l2, out, i)
    collided = t_contact < math.inf or clearance <= CONTACT_TOLERANCE
    reached = not collided and t_goal <= t_stop
    singular = not collided and not reached and t_singular <= t_stop
    distance = norm_scalar(target_x - x, target_y - y)
    action_norm = speed / v_max
    reward = reward_row(
        constants, action_norm * action_norm, arm[i, A.distance], distance, clearance, reached, collided, singular,
        rewards, i,
    )  # fmt: skip
    out[i, A.theta1], out[i, A.theta2], out[i, A.x], out[i, A.y] = theta1, theta2, x, y
    out[i, A.distance], out[i, A.clearance] = distance, clearance
    out[i, A.outcome] = SUCCESS if reached else COLLISION if collided else SINGULARITY if singular else 0
    out[i, A.steps] = arm[i, A.steps] + 1.0
    out[i, A.elapsed] = arm[i, A.elapsed] + t_stop
    out[i, A.path_length] = arm[i, A.path_length] + speed * t_stop
    out[i, A.min_clearance] = min(arm[i, A.min_clearance], clearance)
    out[i, A.cost] = arm[i, A.cost] + (clearance < constants[K.safety_margin])
    out[i, A.action_norm] = arm[i, A.action_norm] + action_norm
    out[i, A.episode_return] = arm[i, A.episode_return] + reward
    return True, cos1, sin1, cos2, sin2


@njit(**KERNEL_ONLY)
def observation_fill(
    constants: Array, table: Array, arm: Array, i: int, obs: Array, row: int, cos1: float, sin1: float,
    cos2: float, sin2: float,
) -> None:  # fmt: skip
    """Fill ``obs[row]`` from ``table[i]`` and ``arm[i]``, whose pose has ``cos θ1, sin θ1, cos θ2, sin θ2``."""
    x, y, distance = arm[i, A.x], arm[i, A.y], arm[i, A.distance]
    to_target_x, to_target_y = table[i, T.target_x] - x, table[i, T.target_y] - y
    inverse = 1.0 / max(distance, 1e-9)
    obs[row, OBS.cos_theta1], obs[row, OBS.sin_theta1] = cos1, sin1
    obs[row, OBS.cos_theta2], obs[row, OBS.sin_theta2] = cos2, sin2
    obs[row, OBS.end_effector_x], obs[row, OBS.end_effector_y] = x, y
    obs[row, OBS.to_target_x], obs[row, OBS.to_target_y] = to_target_x, to_target_y
    obs[row, OBS.distance] = distance
    obs[row, OBS.target_direction_x] = to_target_x * inverse
    obs[row, OBS.target_direction_y] = to_target_y * inverse
    obs[row, OBS.singularity_distance] = singularity_distance_of_sine_scalar(sin2, constants[K.l2])
    obs[row, OBS.elbow_x], obs[row, OBS.elbow_y] = elbow_of_cosine_sine_scalar(cos1, sin1, constants[K.l1])
    obs[row, OBS.target_x], obs[row, OBS.target_y] = table[i, T.target_x], table[i, T.target_y]
    obs[row, OBS.start_x], obs[row, OBS.start_y] = table[i, T.start_x], table[i, T.start_y]
    obs[row, OBS.target_radius] = table[i, T.target_radius]
    count = int(table[i, T.obstacle_count])
    for k in range((arm.shape[1] - ARM_SIZE) // ARM_SLOT_SIZE):
        base, slot, obstacle = (
            HEAD_SIZE + SLOT_SIZE * k,
            ARM_SIZE + ARM_SLOT_SIZE * k,
            TASK_SIZE + OBSTACLE_SIZE * k,
        )
        obs[row, base + OBS_SLOT.clearance] = min(
            arm[i, slot + A_SLOT.link2_clearance], constants[K.clearance_cap]
        )
        present = k < count  # an empty slot is zeros with the clearance at its cap
        obs[row, base + OBS_SLOT.x] = table[i, obstacle + T_SLOT.x] if present else 0.0
        obs[row, base + OBS_SLOT.y] = table[i, obstacle + T_SLOT.y] if present else 0.0
        obs[row, base + OBS_SLOT.radius] = table[i, obstacle + T_SLOT.radius] if present else 0.0
        obs[row, base + OBS_SLOT.present] = 1.0 if present else 0.0
        obs[row, base + OBS_SLOT.away_x] = arm[i, slot + A_SLOT.away_x] if present else 0.0
        obs[row, base + OBS_SLOT.away_y] = arm[i, slot + A_SLOT.away_y] if present else 0.0


@njit(**KERNEL_ONLY)
def info_fill(constants: Array, arm: Array, i: int, sin2: float, out: Array, column: int) -> None:
    """Write the :data:`~arm_nav_env.core.layout.INFO` entries of ``arm[i]`` (whose ``sin θ2`` is ``sin2``)
    into ``out[:, column]``."""
    distance, clearance = arm[i, A.distance], arm[i, A.clearance]
    out[INFO_AT.distance, column] = distance
    out[INFO_AT.clearance, column] = clearance
    out[INFO_AT.singularity_distance, column] = singularity_distance_of_sine_scalar(sin2, constants[K.l2])
    out[INFO_AT.lyapunov, column] = 0.5 * distance * distance
    out[INFO_AT.cost, column] = 1.0 if clearance < constants[K.safety_margin] else 0.0
    out[INFO_AT.time, column] = arm[i, A.elapsed]
    out[INFO_AT.episode_path_length, column] = arm[i, A.path_length]
    out[INFO_AT.episode_min_clearance, column] = arm[i, A.min_clearance]
    out[INFO_AT.episode_cost, column] = arm[i, A.cost]
    out[INFO_AT.episode_mean_action_norm, column] = arm[i, A.action_norm] / max(arm[i, A.steps], 1.0)
    out[INFO_AT.episode_return, column] = arm[i, A.episode_return]


@njit(**KERNEL_ONLY)
def pose_trigonometry(constants: Array, arm: Array, i: int) -> tuple[float, float, float, float]:
    """``cos θ1, sin θ1, cos θ2, sin θ2`` of ``arm[i]``'s pose as every kernel computes them."""
    _, _, cos1, sin1, cos2, sin2 = pose_scalar(
        arm[i, A.x], arm[i, A.y], constants[K.l1], constants[K.l2], math.nan
    )
    return cos1, sin1, cos2, sin2


# -- batched kernels: a loop over a range of rows each, run by compiled.run_rows ----------------------
# They write into output arrays the caller passes (returning new arrays from a compiled function costs more
# than the single env's whole step); the functional core allocates them.


@row_kernel
def transition_rows(constants, table, arm, actions, out, rewards, start, stop):  # type: ignore[no-untyped-def]
    """Rows ``start:stop`` of a transition into ``out`` and ``rewards``; how many had a non-finite action."""
    refused = 0
    for i in range(start, stop):
        refused += (
            0
            if transition_row(constants, table, arm, actions[i, 0], actions[i, 1], out, rewards, i)[0]
            else 1
        )
    return refused


@row_kernel
def step_rows(constants, table, arm, actions, out, rewards, obs, measured, start, stop):  # type: ignore[no-untyped-def]
    """Rows ``start:stop`` of a transition, then the new rows' observations and info measurements;
    how many had a non-finite action."""
    refused = 0
    for i in range(start, stop):
        finite, cos1, sin1, cos2, sin2 = transition_row(
            constants, table, arm, actions[i, 0], actions[i, 1], out, rewards, i
        )
        refused += 0 if finite else 1
        observation_fill(constants, table, out, i, obs, i, cos1, sin1, cos2, sin2)
        info_fill(constants, out, i, sin2, measured, i)
    return refused


@njit(cache=True)
def step_one(
    constants: Array, table: Array, arm: Array, a1: float, a2: float, out: Array, values: Array, obs: Array
) -> tuple[int, int]:
    """One env's step under the action ``(a1, a2)``, computed as :func:`step_rows` computes a row, into
    arrays the caller keeps (the single env's step allocates nothing): ``out`` the new state, ``values``
    the info measurements then the reward rows (``(INFO.size + REWARD_ROWS.size, 1)``: one array, so that
    the call passes one argument for both), ``obs`` the observation, each of one row or column. Returns
    the outcome code and the episode's steps, or ``(-1, 0)`` for a non-finite action (then the outputs are
    undefined and ``arm`` is as it was)."""
    row = len(arm) - 1  # 0, but not a literal: a literal would compile every callee a second time
    measured, rewards = values[:INFO_SIZE], values[INFO_SIZE:]
    finite, cos1, sin1, cos2, sin2 = transition_row(constants, table, arm, a1, a2, out, rewards, row)
    if not finite:
        return -1, 0
    observation_fill(constants, table, out, row, obs, row, cos1, sin1, cos2, sin2)
    info_fill(constants, out, row, sin2, measured, row)
    return int(out[row, A.outcome]), int(out[row, A.steps])


@row_kernel
def start_rows(constants, table, arm, measure, obs, measured, start, stop):  # type: ignore[no-untyped-def]
    """The observations and info measurements of rows ``start:stop`` into ``obs`` and ``measured[:, start:stop]``;
    with ``measure``, each row is first set up at its end-effector (a reset's rows, written into ``arm``):
    the paper's joint angles θ1(0), θ2(0), then ``ARM.clearance`` and the slots measured there.

    One kernel for a reset's three jobs, so a program compiles one entry for them, not three."""
    l1 = constants[K.l1]
    for i in range(start, stop):
        if measure:
            theta1, theta2, cos1, sin1, _, _ = pose_scalar(
                arm[i, A.x], arm[i, A.y], l1, constants[K.l2], math.nan
            )
            arm[i, A.theta1], arm[i, A.theta2] = theta1, theta2
            elbow_x, elbow_y = elbow_of_cosine_sine_scalar(cos1, sin1, l1)
            arm[i, A.clearance] = measure_pose_row(
                elbow_x, elbow_y, arm[i, A.x], arm[i, A.y], table, i, l1, constants[K.l2], arm, i
            )
        cos1, sin1, cos2, sin2 = pose_trigonometry(constants, arm, i)
        observation_fill(constants, table, arm, i, obs, i, cos1, sin1, cos2, sin2)
        info_fill(constants, arm, i, sin2, measured, i)
