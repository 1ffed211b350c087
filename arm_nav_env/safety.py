"""A safety filter for any action: the closest action whose exact next step keeps a discrete-time barrier.

For an arm at end-effector ``P`` and a wanted velocity ``u_d``, the barrier
functions are ``h = clearance − margin`` for each link and each obstacle, and
``h = R0 − (singularity_margin + singularity_spare)`` for the singular
configurations. An action is **safe** when its exact next step (the env's
zero-order hold, ``P + u t`` for ``t ∈ [0, dt]``):

- sweeps both links without touching an obstacle and stays inside the env's
  singularity-free annulus (the core's conservative advancement,
  :func:`arm_nav_env.collision.sweep_is_clear_scalar`, not only the end pose), and
- ends where every barrier satisfies ``h(next) ≥ (1 − γ) h(now)`` if
  ``h(now) ≥ 0``, and ``h(next) ≥ h(now)`` where the arm is already inside the
  margin.

The filter linearises each barrier through the arm's kinematics (central
differences in ``P``: ``h(P + u dt) ≈ h(P) + dt ∇h·u``), which turns the
conditions into half-planes ``∇h·u ≥ −γ h / dt`` (or ``≥ 0``); with
``|u| ≤ v_max`` the closest ``u`` to ``u_d`` is a 2-D problem solved exactly
by enumerating its candidate optima (``u_d``, projections on each line and on
the circle, pairwise intersections). The exact check then accepts it or
shrinks it, and after :data:`SHRINKS` shrinks the filter returns ``u = 0``. Under
kinematic control ``u = 0`` keeps every ``h`` unchanged, which meets both
conditions: the filter is safe by construction.

Compiled (numba); :func:`filter_actions` is the batched entry point used by
the policy wrapper :class:`arm_nav_baselines.SafetyFilter` and the env wrapper
:class:`arm_nav_env.wrappers.SafetyFilterWrapper`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from arm_nav_env.collision import CONTACT_TOLERANCE, sweep_is_clear_scalar
from arm_nav_env.compiled import INLINED, row_kernel, run_rows
from arm_nav_env.core import EnvParams, env_default, real_number
from arm_nav_env.core.layout import FILTER_CONSTANT, OBSERVATION_HEAD, OBSERVATION_SLOT, OBSTACLE, TASK
from arm_nav_env.geometry import link_gaps_scalar, singularity_free_radii
from arm_nav_env.kinematics import commanded_velocity_scalar, elbow_of_cosine_sine_scalar, pose_scalar
from arm_nav_env.observation import checked_observation, rounding_bound_scalar

Array = NDArray[np.float64]

SHRINKS = 24
"""Shrinks (by :data:`SHRINK`) of a rejected action before the filter stops the arm (``u = 0``)."""
SHRINK = 0.75
"""Factor of each shrink: the linearised optimum often lies on a barrier's boundary, a little past the
exact one, so small shrinks keep most of it (24 of them reach 0.1% of the action)."""
DIFFERENCE_STEP = 1e-6
"""End-effector displacement (m) of the central differences of the barriers."""
INTERVENTION_THRESHOLD = 1e-6
"""An action the filter moved by more than this (units of ``v_max``) counts as an intervention."""
SWEEP_MARGIN = 1e-5
"""Clearance (m) the exact sweep keeps, for the float32 rounding of poses read from observations."""
HUGE_ACTION = 1e30
"""Entries above this are clipped to norm 1 (the env's clip) before the float32 rounding, which would overflow."""
K, T, T_SLOT = FILTER_CONSTANT.index, TASK.index, OBSTACLE.index  # constants, task and obstacle columns
TASK_SIZE, OBSTACLE_SIZE = TASK.size, OBSTACLE.size  # where a table row's obstacles start, and each's width
OBS, OBS_SLOT = OBSERVATION_HEAD.index, OBSERVATION_SLOT.index  # observation entries
HEAD_SIZE, SLOT_SIZE = OBSERVATION_HEAD.size, OBSERVATION_SLOT.size  # where the slots start, and each's width


@dataclass(frozen=True)
class FilterParams:
    """The arm and step the filter protects, and its barrier parameters.

    ``gamma`` is the barrier's rate ``γ ∈ (0, 1]`` (the fraction of the way to
    the margin one step may close); ``margin`` the clearance (m) kept to every
    obstacle; ``singularity_spare`` the ``R0`` kept beyond the env's
    singularity margin (m).
    """

    l1: float = env_default("l1")
    l2: float = env_default("l2")
    dt: float = env_default("dt")
    v_max: float = env_default("v_max")
    singularity_margin: float = env_default("singularity_margin")
    gamma: float = 0.3
    margin: float = 0.05
    singularity_spare: float = 0.05

    def __post_init__(self) -> None:
        for name in ("l1", "l2", "dt", "v_max", "singularity_margin"):
            object.__setattr__(self, name, real_number(name, getattr(self, name), above=0.0))
        for name in ("margin", "singularity_spare"):
            object.__setattr__(self, name, real_number(name, getattr(self, name), minimum=0.0))
        gamma = real_number("gamma", self.gamma, above=0.0)
        if gamma > 1.0:
            raise ValueError(f"gamma must lie in (0, 1], got {gamma}")
        object.__setattr__(self, "gamma", gamma)
        singularity_free_radii(self.l1, self.l2, self.singularity_margin + self.singularity_spare)

    @classmethod
    def of_env(cls, params: EnvParams, **changes: float) -> FilterParams:
        """The filter for an env's arm, step, speed and singularity margin."""
        base = {
            "l1": params.l1,
            "l2": params.l2,
            "dt": params.dt,
            "v_max": params.v_max,
            "singularity_margin": params.singularity_margin,
        }
        return cls(**{**base, **changes})

    def constants(self) -> Array:
        """The numbers the kernels read: :data:`~arm_nav_env.core.layout.FILTER_CONSTANT`."""
        return np.array([constant.value(self) for constant in FILTER_CONSTANT])


@njit(**INLINED)
def barriers_scalar(x: float, y: float, table: Array, row: int, constants: Array, out: Array) -> int:
    """Write the barrier values at end-effector ``(x, y)`` into ``out``; their number.

    Order: link 1 and link 2 of each of the row's obstacles, then the singularity.
    """
    l1, l2, margin = constants[K.l1], constants[K.l2], constants[K.margin]
    _, _, cos1, sin1, _, sin2 = pose_scalar(x, y, l1, l2, math.nan)
    elbow_x, elbow_y = elbow_of_cosine_sine_scalar(cos1, sin1, l1)
    count = int(table[row, T.obstacle_count])
    for k in range(count):
        column = TASK_SIZE + OBSTACLE_SIZE * k
        link1, link2, _, _ = link_gaps_scalar(
            elbow_x, elbow_y, x, y, table[row, column + T_SLOT.x], table[row, column + T_SLOT.y],
            table[row, column + T_SLOT.radius], l1, l2,
        )  # fmt: skip
        out[2 * k], out[2 * k + 1] = link1 - margin, link2 - margin
    out[2 * count] = l2 * sin2 - constants[K.singular_level]
    return 2 * count + 1


@njit(cache=True, inline="always")
def _feasible(u1: float, u2: float, gradients: Array, bounds: Array, count: int, v_max: float) -> bool:
    if u1 * u1 + u2 * u2 > v_max * v_max * (1.0 + 1e-12):
        return False
    for k in range(count):
        if gradients[k, 0] * u1 + gradients[k, 1] * u2 < bounds[k] - 1e-12 * (1.0 + abs(bounds[k])):
            return False
    return True


@njit(cache=True)
def closest_feasible_scalar(
    want1: float, want2: float, gradients: Array, bounds: Array, count: int, v_max: float
) -> tuple[float, float]:
    """The ``u`` nearest ``want`` with ``gradients[k]·u ≥ bounds[k]`` for all ``k < count`` and ``|u| ≤ v_max``.

    Exact for this convex 2-D problem: the optimum is ``want`` itself, a
    projection onto one constraint's boundary (a line or the circle) or a
    vertex where two boundaries meet, so the nearest feasible candidate among
    those is it. ``u = 0`` is a candidate, so a problem whose bounds are all
    ``≤ 0`` always has an answer; otherwise ``(nan, nan)`` if none is feasible.
    """
    best, best1, best2 = math.inf, math.nan, math.nan
    size = math.hypot(want1, want2)
    scale = v_max / size if size > v_max else 1.0
    candidates = [(want1, want2), (want1 * scale, want2 * scale), (0.0, 0.0)]
    for k in range(count):
        g1, g2, c = gradients[k, 0], gradients[k, 1], bounds[k]
        g_squared = g1 * g1 + g2 * g2
        if g_squared == 0.0:
            continue
        shift = (c - g1 * want1 - g2 * want2) / g_squared
        candidates.append((want1 + shift * g1, want2 + shift * g2))
        # The line g·u = c meets the circle |u| = v_max where its foot c g/|g|² is near enough.
        foot1, foot2 = c * g1 / g_squared, c * g2 / g_squared
        along_squared = v_max * v_max - (foot1 * foot1 + foot2 * foot2)
        if along_squared >= 0.0:
            along = math.sqrt(along_squared / g_squared)
            candidates.append((foot1 - along * g2, foot2 + along * g1))
            candidates.append((foot1 + along * g2, foot2 - along * g1))
        for j in range(k):
            h1, h2, d = gradients[j, 0], gradients[j, 1], bounds[j]
            determinant = g1 * h2 - g2 * h1
            if abs(determinant) > 1e-14 * (g_squared + h1 * h1 + h2 * h2):
                candidates.append(((c * h2 - d * g2) / determinant, (g1 * d - h1 * c) / determinant))
    for u1, u2 in candidates:
        distance = (u1 - want1) ** 2 + (u2 - want2) ** 2
        if distance < best and _feasible(u1, u2, gradients, bounds, count, v_max):
            best, best1, best2 = distance, u1, u2
    return best1, best2


@njit(**INLINED)
def step_is_safe_scalar(
    x: float, y: float, u1: float, u2: float, table: Array, row: int, constants: Array, now: Array, count: int,
    after: Array, position_error: float,
) -> bool:  # fmt: skip
    """Whether holding ``u`` for ``dt`` from ``(x, y)`` sweeps clear and keeps every barrier (``now``: their values).

    ``position_error`` bounds how far the arm's true end-effector may lie from ``(x, y)`` (0 for the env's own
    state; the float32 rounding for one read from an observation): every link point then lies within
    ``position_error / sin_floor`` of where the filter puts it, so the sweep keeps that much more clearance
    and the annulus shrinks by ``position_error``. An arm whose clearance is within that error of contact
    cannot be told from one in contact: only ``u = 0`` is safe for it.
    """
    dt = constants[K.dt]
    link_error = position_error / constants[K.sin_floor]
    smallest = math.inf
    for k in range(count - 1):
        smallest = min(smallest, now[k] + constants[K.margin])
    spare = smallest - link_error
    if not spare > CONTACT_TOLERANCE:
        return False
    sweep_margin = link_error + min(SWEEP_MARGIN, 0.5 * spare)
    if not sweep_is_clear_scalar(
        x, y, u1, u2, dt, table, row, TASK_SIZE, int(table[row, T.obstacle_count]), sweep_margin,
        constants[K.r_low] + position_error, constants[K.r_high] - position_error, constants[K.l1], constants[K.l2],
    ):  # fmt: skip
        return False
    barriers_scalar(x + u1 * dt, y + u2 * dt, table, row, constants, after)
    gamma = constants[K.gamma]
    for k in range(count):
        floor = (1.0 - gamma) * now[k] if now[k] >= 0.0 else now[k]
        if after[k] < floor:
            return False
    return True


@njit(cache=True, inline="always")
def _as_sent(value: float) -> float:
    """``value`` rounded to float32, as the action leaves the filter, so the step checked is the one run;
    a float64 (compiled, ``float()`` of a float32 stays a float32, whose arithmetic the env does not do)."""
    return np.float64(np.float32(value))


@njit(cache=True, inline="always")
def _sent_action(a1: float, a2: float) -> tuple[float, float]:
    """The action ``a`` as it leaves the filter: clipped to norm 1 first where an entry exceeds
    :data:`HUGE_ACTION` (its float32 form would overflow; the env clips so too), then rounded to float32.
    A row with a NaN is never huge."""
    if (abs(a1) > HUGE_ACTION or abs(a2) > HUGE_ACTION) and a1 == a1 and a2 == a2:
        size = math.hypot(a1, a2)
        a1, a2 = a1 / size, a2 / size
    return _as_sent(a1), _as_sent(a2)


@njit(cache=True)
def filter_row(
    constants: Array, table: Array, row: int, x: float, y: float, a1: float, a2: float, position_error: float
) -> tuple[float, float]:
    """The filtered action (in units of ``v_max``, float32 values) for the arm at ``(x, y)`` in ``table[row]``.

    ``position_error``: see :func:`step_is_safe_scalar`.
    """
    if not (math.isfinite(a1) and math.isfinite(a2)):
        return a1, a2  # the env refuses it with its own message
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(position_error)):
        return 0.0, 0.0  # where the arm is, is unknown: only stopping is safe
    v_max, dt, gamma = constants[K.v_max], constants[K.dt], constants[K.gamma]
    a1, a2 = _sent_action(a1, a2)
    want1, want2 = commanded_velocity_scalar(a1, a2, v_max)
    slots = 2 * int(table[row, T.obstacle_count]) + 1
    now, after = np.empty(slots), np.empty(slots)
    count = barriers_scalar(x, y, table, row, constants, now)
    if step_is_safe_scalar(x, y, want1, want2, table, row, constants, now, count, after, position_error):
        return a1, a2
    # Half-planes ∇h·u ≥ −γ h / dt (≥ 0 inside the margin) from central differences of the barriers.
    gradients, bounds = np.empty((count, 2)), np.empty(count)
    plus, minus = np.empty(slots), np.empty(slots)
    for axis in range(2):
        ex, ey = (DIFFERENCE_STEP, 0.0) if axis == 0 else (0.0, DIFFERENCE_STEP)
        barriers_scalar(x + ex, y + ey, table, row, constants, plus)
        barriers_scalar(x - ex, y - ey, table, row, constants, minus)
        for k in range(count):
            gradients[k, axis] = (plus[k] - minus[k]) / (2.0 * DIFFERENCE_STEP)
    for k in range(count):
        bounds[k] = -gamma * now[k] / dt if now[k] >= 0.0 else 0.0
    u1, u2 = closest_feasible_scalar(want1, want2, gradients, bounds, count, v_max)
    for _ in range(SHRINKS):
        b1, b2 = _as_sent(u1 / v_max), _as_sent(u2 / v_max)
        sent1, sent2 = commanded_velocity_scalar(b1, b2, v_max)
        if step_is_safe_scalar(x, y, sent1, sent2, table, row, constants, now, count, after, position_error):
            return b1, b2
        u1, u2 = SHRINK * u1, SHRINK * u2
    return 0.0, 0.0


@njit(cache=True, inline="always")
def _at_least_one(value: float) -> float:
    """``np.maximum(value, 1.0)``: NaN stays NaN."""
    return value if value != value or value > 1.0 else 1.0


@row_kernel
def _filter_rows(
    constants: Array, table: Array, positions: Array, actions: Array, errors: Array, out: Array, moved: Array,
    start: int, stop: int,
) -> None:  # fmt: skip
    for i in range(start, stop):
        a1, a2 = actions[i, 0], actions[i, 1]
        f1, f2 = filter_row(constants, table, i, positions[i, 0], positions[i, 1], a1, a2, errors[i])
        out[i, 0], out[i, 1] = f1, f2
        # How far the filter moved the action: between the clipped forms of what it sent and what came in.
        a1, a2 = _sent_action(a1, a2)
        sent_norm, filtered_norm = _at_least_one(math.hypot(a1, a2)), _at_least_one(math.hypot(f1, f2))
        moved[i] = math.hypot(f1 / filtered_norm - a1 / sent_norm, f2 / filtered_norm - a2 / sent_norm)


def filter_actions(
    params: FilterParams, table: Array, positions: Array, actions: Array, position_errors: Array | None = None
) -> tuple[NDArray[np.float32], Array]:
    """Filtered actions ``(N, 2)`` (float32, units of ``v_max``) and how far each moved from its input.

    ``table`` is a :class:`arm_nav_env.core.ScenarioBatch` table ``(N, 7 + 3M)``
    (only the obstacle count and the obstacles are read), ``positions`` the
    end-effectors ``(N, 2)`` in m and ``actions`` the wanted actions ``(N, 2)``.
    ``position_errors`` ``(N,)`` bounds how far each true end-effector may lie from ``positions`` (m; zero,
    the default, for the env's own state; :func:`scenario_table_of_observations` gives the bound for
    positions read from float32 observations, with the obstacles grown by theirs).
    The distance is between the two actions' clipped forms (``min(1, 1/|a|) a``),
    zero where the action was already safe; a safe action comes back as it
    came (as float32; clipped to norm 1 first where an entry exceeds :data:`HUGE_ACTION`).
    """
    table = np.ascontiguousarray(table, dtype=np.float64)
    positions = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 2)
    wanted = np.ascontiguousarray(actions, dtype=np.float64).reshape(-1, 2)
    errors = (
        np.zeros(len(wanted))
        if position_errors is None
        else np.ascontiguousarray(position_errors, dtype=np.float64).reshape(len(wanted))
    )
    filtered, moved = np.empty((len(wanted), 2), dtype=np.float32), np.empty(len(wanted))
    constants = _constants_of(params)
    run_rows(_filter_rows, len(wanted), constants, table, positions, wanted, errors, filtered, moved)
    return filtered, moved


@functools.lru_cache(maxsize=64)
def _constants_of(params: FilterParams) -> Array:
    """``params.constants()``, computed once per parameters (a filter's every step reads the same)."""
    return params.constants()


def scenario_table_of_observations(observation: np.ndarray, max_obstacles: int) -> tuple[Array, Array, Array]:
    """``(table, positions, position_errors)`` for :func:`filter_actions` from observations ``(N, D)``: the
    present obstacle slots packed first in a :class:`arm_nav_env.core.ScenarioBatch`-shaped table, and the
    end-effectors.

    Observations are the env's float64 values rounded to float32, so each obstacle is grown by the bound on
    its centre's and radius's rounding (:func:`arm_nav_env.observation.rounding_bound`), and each position
    comes with the bound on its own.
    """
    # A non-finite entry is refused here, so every bound the kernel computes is finite.
    checked = checked_observation(np.asarray(observation).reshape(-1, observation.shape[-1]), max_obstacles)
    values = np.ascontiguousarray(checked, dtype=np.float64)  # float32 to float64 is exact
    table = np.zeros((len(values), TASK.size + OBSTACLE.size * max_obstacles))
    positions, errors = np.empty((len(values), 2)), np.empty(len(values))
    _observation_tables(values, max_obstacles, table, positions, errors)
    return table, positions, errors


@njit(cache=True)
def _observation_tables(
    observations: Array, max_obstacles: int, table: Array, positions: Array, errors: Array
) -> None:
    """Fill :func:`scenario_table_of_observations`' arrays from float64 ``observations``, row by row."""
    for i in range(len(observations)):
        count = 0
        for k in range(max_obstacles):
            slot = HEAD_SIZE + SLOT_SIZE * k
            if observations[i, slot + OBS_SLOT.present] > 0.5:
                ox, oy = observations[i, slot + OBS_SLOT.x], observations[i, slot + OBS_SLOT.y]
                radius = observations[i, slot + OBS_SLOT.radius]
                column = TASK_SIZE + OBSTACLE_SIZE * count
                table[i, column + T_SLOT.x], table[i, column + T_SLOT.y] = ox, oy
                table[i, column + T_SLOT.radius] = (
                    radius + rounding_bound_scalar(math.hypot(ox, oy)) + rounding_bound_scalar(radius)
                )
                count += 1
        table[i, T.obstacle_count] = count
        x, y = observations[i, OBS.end_effector_x], observations[i, OBS.end_effector_y]
        positions[i, 0], positions[i, 1] = x, y
        errors[i] = rounding_bound_scalar(math.hypot(x, y))
