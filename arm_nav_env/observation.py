"""The observation vector's layout: one table of names, offsets, bounds and units, and unpacking.

The layout is the same for the single and the vector env. Positions are in m,
in the arm's base frame. Each of the ``max_obstacles`` slots holds
``(x, y, radius, present, clearance, away_x, away_y)``: the centre, the radius,
1 for an obstacle (0 for an empty slot), link 2's clearance ``R_l`` and the
vector ``X*_l − o_l`` from the centre to link 2's closest point. Empty slots
are zeros with the clearance at its upper bound.

:data:`ARM_LAYOUT`, :data:`TASK_LAYOUT` and :data:`SLOT_LAYOUT` are the single
source of the layout: the bounds, :func:`unpack_observation` and the env
docstring's table (checked by a test) all come from them.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class ObservationField:
    """One entry of the observation: its name, meaning, bounds (in terms of ``L``, ``l1``, ``l2``) and unit."""

    name: str
    description: str
    low: str
    """Lower bound as written in the docs: a number or ``[-][k]L``, ``[-]l1``, ``[-]l2``."""
    high: str
    unit: str

    def bounds(self, l1: float, l2: float) -> tuple[float, float]:
        """Numeric ``(low, high)`` for links ``l1``, ``l2``."""
        return _bound(self.low, l1, l2), _bound(self.high, l1, l2)


def _bound(text: str, l1: float, l2: float) -> float:
    match = re.fullmatch(r"(-?)(\d*)(L|l1|l2)?", text)
    if match is None:
        raise ValueError(f"bad bound {text!r}")
    sign, number, symbol = match.groups()
    if symbol is None:
        return float(text)
    scale = {"L": l1 + l2, "l1": l1, "l2": l2}[symbol] * (float(number) if number else 1.0)
    return -scale if sign else scale


OBSERVATION_ROUNDING = 2.0**-24
"""Relative error of an observation entry: each is the env's float64 value rounded to float32 (half an ulp)."""


def rounding_bound(values: NDArray[np.floating]) -> NDArray[np.float64]:
    """How far the float64 values behind float32 observation entries ``values`` may lie from them; broadcasts.

    ``|v − v₃₂| ≤ 2⁻²⁴ |v|`` for round-to-nearest, so ``|v| ≤ |v₃₂| / (1 − 2⁻²⁴)``; a margin of 2 on top
    covers the float64 arithmetic that uses the bound, and a floor the subnormals.
    """
    return 2.0 * OBSERVATION_ROUNDING * np.abs(np.asarray(values, dtype=np.float64)) + 1e-40


OBSTACLE_CENTRE_BOUND = 2.0
"""Obstacle centres lie within ``±2L`` (scenario validation keeps them there)."""
CLEARANCE_BOUND = 4.0
"""Clearances are clipped to ``4L``; an empty slot reports that."""

ARM_LAYOUT = (
    ObservationField("cos_theta1", "cos θ1", "-1", "1", "-"),
    ObservationField("sin_theta1", "sin θ1", "-1", "1", "-"),
    ObservationField("cos_theta2", "cos θ2", "-1", "1", "-"),
    ObservationField("sin_theta2", "sin θ2", "-1", "1", "-"),
    ObservationField("end_effector_x", "end-effector x", "-L", "L", "m"),
    ObservationField("end_effector_y", "end-effector y", "-L", "L", "m"),
    ObservationField("to_target_x", "target x − end-effector x", "-2L", "2L", "m"),
    ObservationField("to_target_y", "target y − end-effector y", "-2L", "2L", "m"),
    ObservationField("distance", "distance to the target centre", "0", "2L", "m"),
    ObservationField("target_direction_x", "unit direction to the target, x", "-1", "1", "-"),
    ObservationField("target_direction_y", "unit direction to the target, y", "-1", "1", "-"),
    ObservationField("singularity_distance", "R0 = l2 sin θ2, distance to the singular line", "0", "l2", "m"),
    ObservationField("elbow_x", "elbow x", "-l1", "l1", "m"),
    ObservationField("elbow_y", "elbow y", "-l1", "l1", "m"),
)
"""Fields that change every step, in order."""
TASK_LAYOUT = (
    ObservationField("target_x", "target x (p1)", "-L", "L", "m"),
    ObservationField("target_y", "target y (p2)", "-L", "L", "m"),
    ObservationField("start_x", "start x, x(0)", "-L", "L", "m"),
    ObservationField("start_y", "start y, y(0)", "-L", "L", "m"),
    ObservationField("target_radius", "target radius r_T", "0", "L", "m"),
)
"""Fields fixed for an episode, after the arm fields."""
SLOT_LAYOUT = (
    ObservationField("x", "obstacle k centre x", "-2L", "2L", "m"),
    ObservationField("y", "obstacle k centre y", "-2L", "2L", "m"),
    ObservationField("radius", "obstacle k radius", "0", "L", "m"),
    ObservationField("present", "obstacle k present (1) or empty slot (0)", "0", "1", "-"),
    ObservationField("clearance", "link-2 clearance R_k to obstacle k", "-L", "4L", "m"),
    ObservationField("away_x", "x of X*_k − o_k, centre to link 2's nearest", "-4L", "4L", "m"),
    ObservationField("away_y", "y of X*_k − o_k", "-4L", "4L", "m"),
)
"""Fields of obstacle slot k, repeated ``max_obstacles`` times."""

ARM_FIELDS = tuple(field.name for field in ARM_LAYOUT)
TASK_FIELDS = tuple(field.name for field in TASK_LAYOUT)
SLOT_FIELDS = tuple(field.name for field in SLOT_LAYOUT)
HEAD_FIELDS = (*ARM_FIELDS, *TASK_FIELDS)
"""Names of the entries before the obstacle slots, in order."""
HEAD_SIZE = len(HEAD_FIELDS)
END_EFFECTOR = [ARM_FIELDS.index("end_effector_x"), ARM_FIELDS.index("end_effector_y")]
"""Where the end-effector's ``(x, y)`` lie in an observation."""


def observation_size(max_obstacles: int) -> int:
    """Length of the observation vector for ``max_obstacles`` slots."""
    return HEAD_SIZE + len(SLOT_FIELDS) * max_obstacles


def observation_bounds(
    l1: float, l2: float, max_obstacles: int
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Finite ``(low, high)`` bounds of every entry, float32, from the layout table."""
    fields = (*ARM_LAYOUT, *TASK_LAYOUT, *SLOT_LAYOUT * max_obstacles)
    low, high = zip(*(field.bounds(l1, l2) for field in fields), strict=True)
    return np.asarray(low, dtype=np.float32), np.asarray(high, dtype=np.float32)


def layout_table_rows() -> list[tuple[str, str, str, str, str]]:
    """``(Num, Observation, Min, Max, Unit)`` rows of the env docstring's table, slot rows as ``19 + 7k``."""
    rows = [(str(i), f.description, f.low, f.high, f.unit) for i, f in enumerate((*ARM_LAYOUT, *TASK_LAYOUT))]
    width = len(SLOT_LAYOUT)
    for offset, f in enumerate(SLOT_LAYOUT):
        rows.append((f"{HEAD_SIZE + offset} + {width}k", f.description, f.low, f.high, f.unit))
    return rows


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
    scalars = [obs[..., i] for i in range(HEAD_SIZE)]
    slots = obs[..., HEAD_SIZE:].reshape(*obs.shape[:-1], max_obstacles, len(SLOT_FIELDS))
    per_slot = [slots[..., k] for k in range(len(SLOT_FIELDS))]
    return ObservationFields(*scalars, *per_slot)
