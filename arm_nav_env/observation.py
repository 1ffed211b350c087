"""The observation vector: its layout's names, unpacking and checks, and the rounding of its entries.

The layout is the same for the single and the vector env. Positions are in m,
in the arm's base frame. Each of the ``max_obstacles`` slots holds
``(x, y, radius, present, clearance, away_x, away_y)``: the centre, the radius,
1 for an obstacle (0 for an empty slot), link 2's clearance ``R_l`` and the
vector ``X*_l − o_l`` from the centre to link 2's closest point. Empty slots
are zeros with the clearance at its upper bound.

The layout is declared once, in :mod:`arm_nav_env.core.layout`
(``OBSERVATION_HEAD``, ``OBSERVATION_SLOT``): the kernels' indices, the
bounds, :func:`unpack_observation`, the goal env's goal-dependent entries and
the env docstring's table (checked by a test) all come from it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from arm_nav_env.compiled import INLINED, lazy_vectorize
from arm_nav_env.core.layout import (
    CLEARANCE_BOUND,
    OBSERVATION_HEAD,
    OBSERVATION_SLOT,
    OBSTACLE_CENTRE_BOUND,
    TASK_START,
    ObservationField,
    observation_bounds,
    observation_size,
)
from arm_nav_env.core.tables import observation_rows as layout_table_rows

__all__ = [
    "ARM_FIELDS",
    "CLEARANCE_BOUND",
    "END_EFFECTOR",
    "GOAL_DEPENDENT",
    "HEAD_FIELDS",
    "HEAD_SIZE",
    "OBSERVATION_ROUNDING",
    "OBSTACLE_CENTRE_BOUND",
    "SLOT_FIELDS",
    "TASK_ENTRIES",
    "TASK_FIELDS",
    "ObservationField",
    "ObservationFields",
    "checked_observation",
    "entry_name",
    "layout_table_rows",
    "observation_bounds",
    "observation_size",
    "rounding_bound",
    "rounding_bound_scalar",
    "unpack_observation",
]


OBSERVATION_ROUNDING = 2.0**-24
"""Relative error of an observation entry: each is the env's float64 value rounded to float32 (half an ulp)."""


@njit(**INLINED)
def rounding_bound_scalar(value: float) -> float:
    """How far the float64 value behind the float32 observation entry ``value`` may lie from it.

    ``|v − v₃₂| ≤ 2⁻²⁴ |v|`` for round-to-nearest, so ``|v| ≤ |v₃₂| / (1 − 2⁻²⁴)``; a margin of 2 on top
    covers the float64 arithmetic that uses the bound, and a floor the subnormals.
    """
    return 2.0 * OBSERVATION_ROUNDING * abs(value) + 1e-40


@lazy_vectorize(["f8(f8)"], cache=True)
def rounding_bound(values):  # type: ignore[no-untyped-def]
    """:func:`rounding_bound_scalar` of each of ``values`` (float64); broadcasts."""
    return rounding_bound_scalar(values)


ARM_FIELDS = OBSERVATION_HEAD.names[:TASK_START]
"""Names of the entries that change every step, in order."""
TASK_FIELDS = OBSERVATION_HEAD.names[TASK_START:]
"""Names of the entries fixed for an episode, after the arm's."""
SLOT_FIELDS = OBSERVATION_SLOT.names
"""Names of the entries of each obstacle slot."""
HEAD_FIELDS = OBSERVATION_HEAD.names
"""Names of the entries before the obstacle slots, in order."""
HEAD_SIZE = OBSERVATION_HEAD.size
TASK_ENTRIES = slice(TASK_START, HEAD_SIZE)
"""Where the task's entries (target, start, target radius) lie in an observation."""
END_EFFECTOR = [OBSERVATION_HEAD.index.end_effector_x, OBSERVATION_HEAD.index.end_effector_y]
"""Where the end-effector's ``(x, y)`` lie in an observation."""
GOAL_DEPENDENT = tuple(entry.name for entry in OBSERVATION_HEAD if entry.goal_dependent)
"""Entries that change with the goal: the goal env leaves them out of its ``observation``."""


class ObservationFields(
    NamedTuple(  # type: ignore[misc]
        "ObservationFields",
        [(name, np.ndarray) for name in HEAD_FIELDS]
        + [(f"obstacle_{name}", np.ndarray) for name in SLOT_FIELDS],
    )
):
    """Named views of an observation (single ``(D,)`` or batch ``(N, D)``): one per
    :data:`~arm_nav_env.core.layout.OBSERVATION_HEAD` entry, then ``obstacle_<name>`` per
    :data:`~arm_nav_env.core.layout.OBSERVATION_SLOT` entry.

    Head fields have the batch shape; obstacle fields add a last axis of
    ``max_obstacles`` slots.
    """

    __slots__ = ()

    @property
    def theta1(self) -> np.ndarray:
        """θ1 in (−π, π] recovered from its cosine and sine."""
        return np.arctan2(self.sin_theta1, self.cos_theta1)

    @property
    def theta2(self) -> np.ndarray:
        """θ2 recovered from its cosine and sine."""
        return np.arctan2(self.sin_theta2, self.cos_theta2)


def checked_observation(observation: np.ndarray, max_obstacles: int, owner: str = "this env") -> np.ndarray:
    """``observation`` as an array, or a ``ValueError`` if it is not one ``(D,)`` or a batch ``(N, D)``
    of observations with ``max_obstacles`` slots (``owner`` names who expects them)."""
    obs = np.asarray(observation)
    expected = observation_size(max_obstacles)
    if obs.ndim not in (1, 2) or obs.shape[-1] != expected:
        raise ValueError(
            f"observation must have shape ({expected},) or (N, {expected}) for {owner} "
            f"(max_obstacles={max_obstacles}), got {obs.shape}"
        )
    if obs.dtype.kind not in "iuf":
        raise ValueError(f"observation must hold real numbers for {owner}, got dtype {obs.dtype}")
    if not np.isfinite(obs).all():
        row, column = np.argwhere(~np.isfinite(obs.reshape(-1, expected)))[0]
        raise ValueError(
            f"observation must be finite for {owner}: row {row}, entry {column} ({entry_name(int(column))}) "
            f"is {obs.reshape(-1, expected)[row, column]}"
        )
    return obs


def entry_name(index: int) -> str:
    """The name of observation entry ``index``: a head field, or ``slot_k.field``."""
    if index < HEAD_SIZE:
        return HEAD_FIELDS[index]
    slot, field = divmod(index - HEAD_SIZE, len(SLOT_FIELDS))
    return f"slot_{slot}.{SLOT_FIELDS[field]}"


def unpack_observation(observation: np.ndarray, max_obstacles: int = 8) -> ObservationFields:
    """Split an observation, or a batch of them, into named fields.

    Raises ``ValueError`` if the last axis does not match ``max_obstacles``.
    """
    obs = checked_observation(observation, max_obstacles)
    head = [obs[..., i] for i in range(HEAD_SIZE)]
    slots = obs[..., HEAD_SIZE:].reshape(*obs.shape[:-1], max_obstacles, len(SLOT_FIELDS))
    per_slot = [slots[..., k] for k in range(len(SLOT_FIELDS))]
    return ObservationFields(*head, *per_slot)
