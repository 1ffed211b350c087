"""The observation vector: its layout, bounds, construction and unpacking.

The layout is the same for the single and the vector env. Positions are in m,
in the arm's base frame. Each of the ``max_obstacles`` slots holds
``(x, y, radius, present, clearance, away_x, away_y)``: the centre, the radius,
1 for an obstacle (0 for an empty slot), link 2's clearance ``R_l`` and the
vector ``X*_l − o_l`` from the centre to link 2's closest point. Empty slots
are zeros with the clearance at its upper bound.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from arm_nav_env.dynamics import ArmModel, ArmState, Clearances, ScenarioBatch
from arm_nav_env.geometry import norm, singularity_distance
from arm_nav_env.kinematics import elbow_position

# Fields that change every step, in order; then the per-episode ones.
ARM_FIELDS = (
    "cos_theta1",
    "sin_theta1",
    "cos_theta2",
    "sin_theta2",
    "end_effector_x",
    "end_effector_y",
    "to_target_x",
    "to_target_y",
    "distance",
    "target_direction_x",
    "target_direction_y",
    "singularity_distance",
    "elbow_x",
    "elbow_y",
)
TASK_FIELDS = ("target_x", "target_y", "start_x", "start_y", "target_radius")
SLOT_FIELDS = ("x", "y", "radius", "present", "clearance", "away_x", "away_y")


def observation_size(max_obstacles: int) -> int:
    """Length of the observation vector for ``max_obstacles`` slots."""
    return len(ARM_FIELDS) + len(TASK_FIELDS) + len(SLOT_FIELDS) * max_obstacles


def observation_bounds(
    model: ArmModel, max_obstacles: int
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Finite ``(low, high)`` bounds of every entry, float32.

    Obstacle centres are bounded by ``2 (l1 + l2)`` (validation keeps them there),
    clearances by ``[−(l1 + l2), 4 (l1 + l2)]``, the away vectors by ``±4 (l1 + l2)``.
    """
    reach = model.reach
    arm = {
        "cos_theta1": 1.0,
        "sin_theta1": 1.0,
        "cos_theta2": 1.0,
        "sin_theta2": 1.0,
        "end_effector_x": reach,
        "end_effector_y": reach,
        "to_target_x": 2 * reach,
        "to_target_y": 2 * reach,
        "distance": 2 * reach,
        "target_direction_x": 1.0,
        "target_direction_y": 1.0,
        "singularity_distance": model.l2,
        "elbow_x": model.l1,
        "elbow_y": model.l1,
    }
    low = [-arm[name] for name in ARM_FIELDS]
    high = [arm[name] for name in ARM_FIELDS]
    low[ARM_FIELDS.index("distance")] = 0.0
    low[ARM_FIELDS.index("singularity_distance")] = 0.0
    low += [-reach, -reach, -reach, -reach, 0.0]
    high += [reach, reach, reach, reach, reach]
    centre, far = OBSTACLE_CENTRE_BOUND * reach, CLEARANCE_BOUND * reach
    slot_low = [-centre, -centre, 0.0, 0.0, -reach, -far, -far]
    slot_high = [centre, centre, reach, 1.0, far, far, far]
    low += slot_low * max_obstacles
    high += slot_high * max_obstacles
    return np.asarray(low, dtype=np.float32), np.asarray(high, dtype=np.float32)


OBSTACLE_CENTRE_BOUND = 2.0
CLEARANCE_BOUND = 4.0


def task_observation(model: ArmModel, batch: ScenarioBatch) -> NDArray[np.float32]:
    """The per-episode part of the observation, ``(N, obs_dim)`` with the arm fields zero."""
    num_envs, max_obstacles = batch.obstacle_x.shape
    obs = np.zeros((num_envs, observation_size(max_obstacles)), dtype=np.float32)
    first = len(ARM_FIELDS)
    obs[:, first : first + 2] = batch.target
    obs[:, first + 2 : first + 4] = batch.start
    obs[:, first + 4] = batch.target_radius
    slots = obs[:, first + len(TASK_FIELDS) :].reshape(num_envs, max_obstacles, len(SLOT_FIELDS))
    present = batch.present
    slots[..., 0] = np.where(present, batch.obstacle_x, 0.0)
    slots[..., 1] = np.where(present, batch.obstacle_y, 0.0)
    slots[..., 2] = np.where(present, batch.obstacle_radius, 0.0)
    slots[..., 3] = present
    return obs


def write_arm_observation(
    model: ArmModel,
    obs: NDArray[np.float32],
    state: ArmState,
    batch: ScenarioBatch,
    clearances: Clearances,
) -> None:
    """Fill the per-step fields of ``obs`` (``(N, obs_dim)``, task part already set) in place."""
    to_target_x = batch.target[:, 0] - state.x
    to_target_y = batch.target[:, 1] - state.y
    elbow_x, elbow_y = elbow_position(state.theta1, model.l1)
    distance = norm(to_target_x, to_target_y)
    inverse = 1.0 / np.maximum(distance, 1e-9)
    arm = np.stack(
        (
            np.cos(state.theta1),
            np.sin(state.theta1),
            np.cos(state.theta2),
            np.sin(state.theta2),
            state.x,
            state.y,
            to_target_x,
            to_target_y,
            distance,
            to_target_x * inverse,
            to_target_y * inverse,
            singularity_distance(state.theta2, model.l2),
            elbow_x,
            elbow_y,
        ),
        axis=-1,
    )
    obs[:, : len(ARM_FIELDS)] = arm
    slots = obs[:, len(ARM_FIELDS) + len(TASK_FIELDS) :].reshape(len(obs), -1, len(SLOT_FIELDS))
    present = batch.present
    slots[..., SLOT_FIELDS.index("clearance")] = np.minimum(clearances.link2, CLEARANCE_BOUND * model.reach)
    slots[..., SLOT_FIELDS.index("away_x")] = np.where(present, clearances.away_x, 0.0)
    slots[..., SLOT_FIELDS.index("away_y")] = np.where(present, clearances.away_y, 0.0)


class ObservationFields(NamedTuple):
    """Named views of an observation (single ``(D,)`` or batch ``(N, D)``).

    Arm and task fields have the batch shape; obstacle fields add a last axis
    of ``max_obstacles`` slots.
    """

    cos_theta1: np.ndarray
    sin_theta1: np.ndarray
    cos_theta2: np.ndarray
    sin_theta2: np.ndarray
    end_effector_x: np.ndarray
    end_effector_y: np.ndarray
    to_target_x: np.ndarray
    to_target_y: np.ndarray
    distance: np.ndarray
    target_direction_x: np.ndarray
    target_direction_y: np.ndarray
    singularity_distance: np.ndarray
    elbow_x: np.ndarray
    elbow_y: np.ndarray
    target_x: np.ndarray
    target_y: np.ndarray
    start_x: np.ndarray
    start_y: np.ndarray
    target_radius: np.ndarray
    obstacle_x: np.ndarray
    obstacle_y: np.ndarray
    obstacle_radius: np.ndarray
    obstacle_present: np.ndarray
    obstacle_clearance: np.ndarray
    obstacle_away_x: np.ndarray
    obstacle_away_y: np.ndarray

    @property
    def theta1(self) -> np.ndarray:
        """θ1 in (−π, π] recovered from its cosine and sine."""
        return np.arctan2(self.sin_theta1, self.cos_theta1)

    @property
    def theta2(self) -> np.ndarray:
        """θ2 recovered from its cosine and sine."""
        return np.arctan2(self.sin_theta2, self.cos_theta2)


def unpack_observation(observation: np.ndarray, max_obstacles: int = 8) -> ObservationFields:
    """Split an observation, or a batch of them, into named fields.

    Raises ``ValueError`` if the last axis does not match ``max_obstacles``.
    """
    obs = np.asarray(observation)
    expected = observation_size(max_obstacles)
    if obs.ndim not in (1, 2) or obs.shape[-1] != expected:
        raise ValueError(
            f"observation must have shape ({expected},) or (N, {expected}) for max_obstacles="
            f"{max_obstacles}, got {obs.shape}"
        )
    head = len(ARM_FIELDS) + len(TASK_FIELDS)
    scalars = [obs[..., i] for i in range(head)]
    slots = obs[..., head:].reshape(*obs.shape[:-1], max_obstacles, len(SLOT_FIELDS))
    per_slot = [slots[..., k] for k in range(len(SLOT_FIELDS))]
    return ObservationFields(*scalars, *per_slot)
