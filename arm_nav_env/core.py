"""The functional core: parameters, state, and the pure batched steps every env shell calls.

Shaped like Gymnasium's ``FuncEnv``: :func:`initial` builds a :class:`State`
for N scenarios, :func:`transition` advances it by one control step, and
:func:`observation`, :func:`reward`, :func:`terminal` and :func:`info` read
it. Every function returns new arrays and never writes into its arguments: a
:class:`State` is a value. :class:`TwoLinkArmObstaclesEnv` is a batch of one
over these functions and :class:`TwoLinkArmObstaclesVectorEnv` a batch of N,
so the two agree by construction. Episode metrics (path length, smallest
clearance, cost, return) accumulate in the state, so everything that runs
episodes reads them from ``info`` instead of keeping its own tally.

State arrays have shape ``(N,)``; obstacle arrays ``(N, M)`` with
``M = max_obstacles`` slots. Lengths in m, times in s.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arm_nav_env.collision import CONTACT_TOLERANCE, first_contact_time
from arm_nav_env.geometry import (
    annulus_exit_time,
    disk_entry_time,
    link_clearances,
    norm,
    segment_circle_gap,
    singularity_distance,
    singularity_free_radii,
)
from arm_nav_env.kinematics import elbow_position, exact_flow, inverse_kinematics
from arm_nav_env.observation import (
    CLEARANCE_BOUND,
    HEAD_SIZE,
    OBSTACLE_CENTRE_BOUND,
    SLOT_FIELDS,
    observation_bounds,
    observation_size,
)
from arm_nav_env.scenario import PRESETS, RandomScenarioConfig, Scenario, random_scenarios, validate_scenario

Array = NDArray[np.float64]
ScenarioSpec = str | Scenario

MAX_EPISODE_STEPS = 1000
"""Default episode limit: 100 s at ``dt = 0.1`` s, room for the paper's exponential approach (E8)."""

# An empty obstacle slot is a disk of radius −inf far away: its clearance is
# +inf, so no masking is needed on the hot path.
_EMPTY_SLOT_CENTRE = 1.0e6
_EMPTY_SLOT_RADIUS = -np.inf


# -- validation of user input ----------------------------------------------------


def real_number(name: str, value: Any, *, minimum: float | None = None, above: float | None = None) -> float:
    """``value`` as a finite float, or a ``ValueError`` naming ``name`` and the rule."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if minimum is not None and number < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value!r}")
    if above is not None and number <= above:
        raise ValueError(f"{name} must be > {above}, got {value!r}")
    return number


def whole_number(name: str, value: Any, *, minimum: int) -> int:
    """``value`` as an int (``bool`` and fractional numbers refused) that is at least ``minimum``."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an int, got {value!r} ({type(value).__name__})")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value!r}")
    return int(value)


def boolean(name: str, value: Any) -> bool:
    """``value`` if it is a bool (strings such as ``"False"`` are refused, not read as true)."""
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"{name} must be True or False, got {value!r} ({type(value).__name__})")
    return bool(value)


# -- parameters --------------------------------------------------------------------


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
            object.__setattr__(
                self, item.name, real_number(f"reward_weights.{item.name}", getattr(self, item.name))
            )

    @classmethod
    def coerce(cls, value: RewardWeights | Mapping[str, float] | None) -> RewardWeights:
        """A ``RewardWeights`` from itself, a mapping of some of its fields, or ``None`` (the defaults)."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if not isinstance(value, Mapping):
            raise ValueError(
                f"reward_weights must be a RewardWeights, a dict of its fields or None, got {value!r}"
            )
        known = {item.name for item in fields(cls)}
        unknown = sorted(set(value) - known)
        if unknown:
            raise ValueError(f"reward_weights has unknown keys {unknown}; known: {sorted(known)}")
        return cls(**value)


REWARD_TERMS = tuple(f"reward_{item.name}" for item in fields(RewardWeights))


@dataclass(frozen=True)
class EnvParams:
    """Everything an env needs besides its state: arm, control, scenarios, rewards, episode limit.

    This is the one constructor signature of the single and the vector env;
    each field is validated here, and a bad value raises ``ValueError`` naming
    the field and the rule.
    """

    scenario: ScenarioSpec = "random"
    """``"random"``, a preset name (``paper-sim1``, ``paper-ex1``, ``paper-ex2``) or a ``Scenario``."""
    l1: float = 6.0
    """Length of link 1, m."""
    l2: float = 6.0
    """Length of link 2, m."""
    dt: float = 0.1
    """Control step, s."""
    v_max: float = 1.0
    """Largest end-effector speed, m/s; an action of norm 1 commands it (the paper's ``|v0|``)."""
    max_obstacles: int = 8
    """Obstacle slots in the observation."""
    min_random_obstacles: int = 1
    """Fewest obstacles of a random scenario."""
    max_random_obstacles: int = 4
    """Most obstacles of a random scenario."""
    singularity_margin: float = 0.25
    """The episode ends as singular when ``R0 = l2 |sin θ2|`` falls to this, m (> 0)."""
    safety_margin: float = 0.25
    """``info["cost"]`` is 1 and the proximity penalty applies within this clearance, m."""
    enforce_assumption_1: bool = True
    """Refuse obstacles with ``|o| ≤ l1 + r`` (the paper's Assumption 1)."""
    reward_weights: RewardWeights = field(default_factory=RewardWeights)
    """A ``RewardWeights`` or a dict of some of its fields."""
    max_episode_steps: int | None = MAX_EPISODE_STEPS
    """Steps after which an episode is truncated (``None``: never)."""

    def __post_init__(self) -> None:
        put = object.__setattr__
        for name in ("l1", "l2", "dt", "v_max"):
            put(self, name, real_number(name, getattr(self, name), above=0.0))
        put(self, "singularity_margin", real_number("singularity_margin", self.singularity_margin, above=0.0))
        put(self, "safety_margin", real_number("safety_margin", self.safety_margin, minimum=0.0))
        singularity_free_radii(self.l1, self.l2, self.singularity_margin)  # margin < l2
        put(self, "max_obstacles", whole_number("max_obstacles", self.max_obstacles, minimum=1))
        put(
            self,
            "min_random_obstacles",
            whole_number("min_random_obstacles", self.min_random_obstacles, minimum=0),
        )
        put(
            self,
            "max_random_obstacles",
            whole_number("max_random_obstacles", self.max_random_obstacles, minimum=0),
        )
        if self.min_random_obstacles > self.max_random_obstacles:
            raise ValueError(
                f"min_random_obstacles={self.min_random_obstacles} exceeds "
                f"max_random_obstacles={self.max_random_obstacles}"
            )
        if self.max_random_obstacles > self.max_obstacles:
            raise ValueError(
                f"max_random_obstacles={self.max_random_obstacles} exceeds max_obstacles={self.max_obstacles}"
            )
        put(self, "enforce_assumption_1", boolean("enforce_assumption_1", self.enforce_assumption_1))
        put(self, "reward_weights", RewardWeights.coerce(self.reward_weights))
        if self.max_episode_steps is not None:
            put(
                self,
                "max_episode_steps",
                whole_number("max_episode_steps", self.max_episode_steps, minimum=1),
            )
        step_length = self.v_max * self.dt
        if not (math.isfinite(step_length) and step_length <= 2.0 * self.reach):
            raise ValueError(
                f"v_max * dt = {step_length:g} m must be finite and at most the workspace's diameter "
                f"2 (l1 + l2) = {2.0 * self.reach:g} m"
            )
        put(self, "scenario", self.resolve(self.scenario))

    def replace(self, **changes: Any) -> EnvParams:
        """A copy with ``changes``, validated again."""
        return dataclasses.replace(self, **changes)

    @property
    def reach(self) -> float:
        """Outer radius ``l1 + l2`` of the reachable annulus, m."""
        return self.l1 + self.l2

    @cached_property
    def safe_radii(self) -> tuple[float, float]:
        """Radii of the annulus where ``R0 > singularity_margin``."""
        return singularity_free_radii(self.l1, self.l2, self.singularity_margin)

    @cached_property
    def random_config(self) -> RandomScenarioConfig:
        """Rules of random scenarios, scaled to the arm (Table I's 12 m reach is scale 1)."""
        return RandomScenarioConfig.for_arm(
            self.l1, self.l2, min_obstacles=self.min_random_obstacles, max_obstacles=self.max_random_obstacles
        )

    def observation_bounds(self) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """``(low, high)`` of the observation space."""
        return observation_bounds(self.l1, self.l2, self.max_obstacles)

    def resolve(self, spec: Any, where: str = "scenario") -> ScenarioSpec:
        """A preset name resolved and a :class:`Scenario` validated against the arm; ``"random"`` passes."""
        if isinstance(spec, str):
            if spec == "random":
                return spec
            if spec not in PRESETS:
                raise ValueError(
                    f"{where} must be 'random', a preset name {sorted(PRESETS)} or a Scenario, got {spec!r}"
                )
            spec = PRESETS[spec]
        if not isinstance(spec, Scenario):
            raise ValueError(
                f"{where} must be 'random', a preset name or a Scenario, got {type(spec).__name__}"
            )
        validate_scenario(
            spec,
            l1=self.l1,
            l2=self.l2,
            singularity_margin=self.singularity_margin,
            max_obstacles=self.max_obstacles,
            enforce_assumption_1=self.enforce_assumption_1,
            name=where,
        )
        bound = OBSTACLE_CENTRE_BOUND * self.reach
        for index, (ox, oy, r) in enumerate(spec.obstacles):
            if max(abs(ox), abs(oy)) > bound or r > self.reach:
                raise ValueError(
                    f"{where}.obstacles[{index}]=({ox}, {oy}, {r}) lies outside the observation bounds: "
                    f"|ox|, |oy| <= {bound} m and r <= {self.reach} m"
                )
        if spec.target_radius > self.reach:
            raise ValueError(f"{where}.target_radius={spec.target_radius} exceeds l1 + l2 = {self.reach} m")
        return spec

    def draw(self, specs: Sequence[ScenarioSpec], rng: np.random.Generator) -> list[Scenario]:
        """Concrete scenarios for resolved ``specs``; the random ones are drawn together from ``rng``."""
        random_rows = [i for i, spec in enumerate(specs) if not isinstance(spec, Scenario)]
        drawn = random_scenarios(
            rng,
            len(random_rows),
            l1=self.l1,
            l2=self.l2,
            singularity_margin=self.singularity_margin,
            config=self.random_config,
        )
        scenarios: list[Any] = list(specs)
        for row, scenario in zip(random_rows, drawn, strict=True):
            scenarios[row] = scenario
        return scenarios


# -- state -------------------------------------------------------------------------


@dataclass(frozen=True)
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
    def of(cls, scenarios: Sequence[Scenario], max_obstacles: int) -> ScenarioBatch:
        """Stack scenarios into arrays; slots past a scenario's obstacles are empty."""
        n = len(scenarios)
        shape = (n, max_obstacles)
        obstacle_x = np.full(shape, _EMPTY_SLOT_CENTRE)
        obstacle_y = np.full(shape, _EMPTY_SLOT_CENTRE)
        obstacle_radius = np.full(shape, _EMPTY_SLOT_RADIUS)
        present = np.zeros(shape, dtype=bool)
        for row, scenario in enumerate(scenarios):
            count = len(scenario.obstacles)
            if count:
                obstacle_x[row, :count], obstacle_y[row, :count], obstacle_radius[row, :count] = zip(
                    *scenario.obstacles, strict=True
                )
                present[row, :count] = True
        start = np.array([s.start for s in scenarios], dtype=np.float64).reshape(n, 2)
        target = np.array([s.target for s in scenarios], dtype=np.float64).reshape(n, 2)
        return cls(
            start=start,
            target=target,
            target_radius=np.array([s.target_radius for s in scenarios], dtype=np.float64),
            obstacle_x=obstacle_x,
            obstacle_y=obstacle_y,
            obstacle_radius=obstacle_radius,
            present=present,
            start_distance=norm(target[:, 0] - start[:, 0], target[:, 1] - start[:, 1]),
        )


@dataclass(frozen=True)
class State:
    """N arms, their scenarios, what is measured at their poses, and their episodes' metrics.

    A value: functions of the core return new states and never write into one.
    """

    scenarios: tuple[Scenario, ...]
    batch: ScenarioBatch
    theta1: Array
    theta2: Array
    x: Array
    y: Array
    distance: Array
    """Distance from the end-effector to the target centre."""
    link2_clearance: Array
    """(N, M) link 2's clearance ``R_l`` to each slot (+inf for empty slots)."""
    away_x: Array
    """(N, M) x of ``X*_l − o_l``, from each centre to link 2's closest point."""
    away_y: Array
    clearance: Array
    """Smallest clearance over both links and all obstacles."""
    outcome: NDArray[np.int8]
    """0 while running, else the index of the reason in :data:`TERMINATION_REASONS`."""
    elapsed: Array
    """Seconds since the episode started."""
    steps: NDArray[np.int64]
    path_length: Array
    """Metres travelled by the end-effector this episode."""
    min_clearance: Array
    """Smallest clearance seen this episode."""
    cost: Array
    """Summed ``info["cost"]`` of the episode's steps."""
    action_norm: Array
    """Summed norm of the (clipped) actions."""
    episode_return: Array

    @property
    def num_envs(self) -> int:
        """N."""
        return len(self.theta1)


def _array_fields(cls: type) -> tuple[str, ...]:
    return tuple(item.name for item in fields(cls) if item.name not in ("scenarios", "batch"))


_STATE_ARRAYS = _array_fields(State)
_BATCH_ARRAYS = tuple(item.name for item in fields(ScenarioBatch))


def take(state: State, rows: NDArray[np.intp]) -> State:
    """The sub-batch of ``rows`` (copies)."""
    batch = ScenarioBatch(**{name: getattr(state.batch, name)[rows] for name in _BATCH_ARRAYS})
    return State(
        scenarios=tuple(state.scenarios[row] for row in rows),
        batch=batch,
        **{name: getattr(state, name)[rows] for name in _STATE_ARRAYS},
    )


def put(state: State, rows: NDArray[np.intp], part: State) -> State:
    """A new state: ``state`` with ``rows`` replaced by the rows of ``part``."""

    def merged(old: np.ndarray, new: np.ndarray) -> np.ndarray:
        out = old.copy()
        out[rows] = new
        return out

    scenarios = list(state.scenarios)
    for row, scenario in zip(rows, part.scenarios, strict=True):
        scenarios[row] = scenario
    batch = ScenarioBatch(
        **{name: merged(getattr(state.batch, name), getattr(part.batch, name)) for name in _BATCH_ARRAYS}
    )
    return State(
        scenarios=tuple(scenarios),
        batch=batch,
        **{name: merged(getattr(state, name), getattr(part, name)) for name in _STATE_ARRAYS},
    )


@dataclass(frozen=True)
class PoseClearances:
    """Clearances of N arms at their poses to their M obstacle slots."""

    link2: Array
    away_x: Array
    away_y: Array
    smallest: Array


def pose_clearances(
    params: EnvParams, batch: ScenarioBatch, theta1: Array, x: Array, y: Array
) -> PoseClearances:
    """Both links' clearances to every obstacle slot; link 1 too, since a user may lift Assumption 1."""
    elbow_x, elbow_y = elbow_position(theta1, params.l1)
    # Both links in one broadcast: axis 1 is (link 1, link 2), each from its far end to the elbow.
    zeros = np.zeros_like(x)
    far_x = np.stack((zeros, x), axis=1)[:, :, None]
    far_y = np.stack((zeros, y), axis=1)[:, :, None]
    clearance, dx, dy = segment_circle_gap(
        far_x,
        far_y,
        elbow_x[:, None, None],
        elbow_y[:, None, None],
        batch.obstacle_x[:, None, :],
        batch.obstacle_y[:, None, :],
        batch.obstacle_radius[:, None, :],
    )
    return PoseClearances(clearance[:, 1], dx[:, 1], dy[:, 1], clearance.min(axis=(1, 2)))


def initial(params: EnvParams, specs: Sequence[Any], rng: np.random.Generator) -> State:
    """A state of ``len(specs)`` arms at their scenarios' starts, with the paper's θ1(0), θ2(0).

    Each spec is ``"random"``, a preset name or a :class:`Scenario`; all are
    validated before anything is drawn, and a bad one raises ``ValueError``
    naming its index. Random scenarios are drawn together from ``rng``.
    """
    resolved = []
    for index, spec in enumerate(specs):
        where = "scenario" if len(specs) == 1 else f"scenario[{index}]"
        resolved.append(params.resolve(spec, where))
    scenarios = params.draw(resolved, rng)
    batch = ScenarioBatch.of(scenarios, params.max_obstacles)
    x, y = batch.start[:, 0].copy(), batch.start[:, 1].copy()
    theta1, theta2 = inverse_kinematics(x, y, params.l1, params.l2)
    clearances = pose_clearances(params, batch, theta1, x, y)
    n = len(scenarios)
    return State(
        scenarios=tuple(scenarios),
        batch=batch,
        theta1=theta1,
        theta2=theta2,
        x=x,
        y=y,
        distance=batch.start_distance.copy(),
        link2_clearance=clearances.link2,
        away_x=clearances.away_x,
        away_y=clearances.away_y,
        clearance=clearances.smallest,
        outcome=np.zeros(n, dtype=np.int8),
        elapsed=np.zeros(n),
        steps=np.zeros(n, dtype=np.int64),
        path_length=np.zeros(n),
        min_clearance=clearances.smallest.copy(),
        cost=np.zeros(n),
        action_norm=np.zeros(n),
        episode_return=np.zeros(n),
    )


# -- the step ------------------------------------------------------------------------

# Codes of outcomes; index into TERMINATION_REASONS.
TERMINATION_REASONS: tuple[str | None, ...] = (None, "success", "collision", "singularity")
SUCCESS, COLLISION, SINGULARITY = 1, 2, 3


def clip_actions(actions: Any, num_envs: int, name: str = "actions") -> Array:
    """Normalised actions as ``(N, 2)`` float64 with norms clipped to 1.

    Raises ``ValueError`` on a wrong shape or a non-finite entry, naming the rows.
    """
    array = np.asarray(actions, dtype=np.float64)
    if array.shape != (num_envs, 2):
        raise ValueError(f"{name} must have shape ({num_envs}, 2), got {array.shape}")
    finite = np.isfinite(array).all(axis=1)
    if not finite.all():
        bad = np.flatnonzero(~finite)
        shown = ", ".join(f"{name}[{row}] = {array[row].tolist()}" for row in bad[:5])
        more = f" and {len(bad) - 5} more rows" if len(bad) > 5 else ""
        raise ValueError(f"{name} must be finite: {shown}{more}")
    size = np.hypot(array[:, 0], array[:, 1])  # hypot does not overflow for huge finite actions
    return array / np.maximum(size, 1.0)[:, None]


@dataclass(frozen=True)
class Transition:
    """What one step did, per env."""

    action: Array
    """(N, 2) normalised actions after clipping."""
    previous_distance: Array
    step_time: Array
    """Seconds moved before the step ended (less than ``dt`` at an event)."""
    reached: NDArray[np.bool_]
    collided: NDArray[np.bool_]
    singular: NDArray[np.bool_]


def _where_possible(mask: NDArray[np.bool_], solve: Any, *args: Any) -> Array:
    """``solve(*args)`` where ``mask`` holds and ``inf`` elsewhere, skipping the work if nowhere."""
    if not mask.any():
        return np.full(mask.shape, np.inf)
    return np.where(mask, solve(*args), np.inf)


def transition(params: EnvParams, state: State, action: Array) -> tuple[State, Transition]:
    """Advance N arms by one control step of ``dt`` holding the clipped normalised ``action`` ``(N, 2)``.

    The end-effector moves on ``P + u t`` (the exact flow of system (1)); the
    step stops early at the first of: entering the target disk, reaching the
    singularity margin (both solved exactly on the segment), or the first
    contact of either link with an obstacle (exact continuous collision
    detection, :mod:`arm_nav_env.collision`). The episode metrics advance too,
    except the return, which :func:`reward` adds.
    """
    batch = state.batch
    velocity = action * params.v_max
    u1, u2 = velocity[:, 0], velocity[:, 1]
    dt = params.dt
    r_low, r_high = params.safe_radii
    reach = norm(u1, u2) * dt  # length of the end-effector's segment
    # The exact event times are solved only where the segment can get there.
    near_goal = state.distance - reach <= batch.target_radius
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

    def clearance_at(rows: NDArray[np.intp], theta1: Array, x: Array, y: Array) -> Array:
        elbow_x, elbow_y = elbow_position(theta1, params.l1)
        ox, oy, r = batch.obstacle_x[rows], batch.obstacle_y[rows], batch.obstacle_radius[rows]
        link1, link2 = link_clearances(elbow_x[:, None], elbow_y[:, None], x[:, None], y[:, None], ox, oy, r)
        return np.minimum(link1.min(axis=1), link2.min(axis=1))

    t_contact = first_contact_time(
        state.theta1, state.x, state.y, u1, u2, t_end, state.clearance, clearance_at, params.l1, params.l2
    )
    t_stop = np.minimum(t_contact, t_end)
    theta1, theta2, x, y = exact_flow(state.theta1, state.x, state.y, u1, u2, t_stop, params.l1, params.l2)
    clearances = pose_clearances(params, batch, theta1, x, y)
    collided = clearances.smallest <= CONTACT_TOLERANCE
    reached = (t_goal <= t_stop) & ~collided
    singular = (t_singular <= t_stop) & ~collided & ~reached
    outcome = np.zeros(state.num_envs, dtype=np.int8)
    outcome[singular] = SINGULARITY
    outcome[collided] = COLLISION
    outcome[reached] = SUCCESS
    distance = norm(batch.target[:, 0] - x, batch.target[:, 1] - y)
    cost = (clearances.smallest < params.safety_margin).astype(np.float64)
    next_state = dataclasses.replace(
        state,
        theta1=theta1,
        theta2=theta2,
        x=x,
        y=y,
        distance=distance,
        link2_clearance=clearances.link2,
        away_x=clearances.away_x,
        away_y=clearances.away_y,
        clearance=clearances.smallest,
        outcome=outcome,
        elapsed=state.elapsed + t_stop,
        steps=state.steps + 1,
        path_length=state.path_length + reach * (t_stop / dt),
        min_clearance=np.minimum(state.min_clearance, clearances.smallest),
        cost=state.cost + cost,
        action_norm=state.action_norm + np.hypot(action[:, 0], action[:, 1]),
    )
    return next_state, Transition(action, state.distance, t_stop, reached, collided, singular)


def reward(params: EnvParams, state: State, step: Transition) -> tuple[Array, dict[str, Array]]:
    """``(reward, terms)`` of a step that led to ``state``: the weighted terms, each ``(N,)``, and their sum."""
    weights = params.reward_weights
    proximity = np.maximum(0.0, 1.0 - state.clearance / max(params.safety_margin, 1e-12))
    terms = {
        "reward_progress": weights.progress * (step.previous_distance - state.distance),
        "reward_success": weights.success * step.reached,
        "reward_collision": -weights.collision * step.collided,
        "reward_singularity": -weights.singularity * step.singular,
        "reward_time": np.full(state.num_envs, -weights.time),
        "reward_control": -weights.control * np.einsum("ij,ij->i", step.action, step.action),
        "reward_proximity": -weights.proximity * np.minimum(proximity, 1.0),
    }
    total = np.zeros(state.num_envs)
    for value in terms.values():
        total = total + value
    return total, terms


def add_return(state: State, rewards: Array) -> State:
    """The state with the step's rewards added to the episode return."""
    return dataclasses.replace(state, episode_return=state.episode_return + rewards)


def terminal(params: EnvParams, state: State) -> NDArray[np.bool_]:
    """Whether each episode has ended in success, collision or singularity."""
    return state.outcome != 0


def truncated(params: EnvParams, state: State) -> NDArray[np.bool_]:
    """Whether each episode has reached ``max_episode_steps``."""
    if params.max_episode_steps is None:
        return np.zeros(state.num_envs, dtype=bool)
    return state.steps >= params.max_episode_steps


def info(params: EnvParams, state: State) -> dict[str, np.ndarray]:
    """The per-env measurements reported in ``info``, each a fresh ``(N,)`` array.

    The ``episode_*`` entries are the episode's metrics so far (the one
    accumulator every episode runner reads).
    """
    reasons = np.array(TERMINATION_REASONS, dtype=object)
    steps = np.maximum(state.steps, 1)
    return {
        "is_success": state.outcome == SUCCESS,
        "termination_reason": reasons[state.outcome],
        "distance": state.distance.copy(),
        "clearance": state.clearance.copy(),
        "singularity_distance": singularity_distance(state.theta2, params.l2),
        "lyapunov": 0.5 * state.distance * state.distance,
        "cost": (state.clearance < params.safety_margin).astype(np.float64),
        "time": state.elapsed.copy(),
        "episode_steps": state.steps.copy(),
        "episode_path_length": state.path_length.copy(),
        "episode_min_clearance": state.min_clearance.copy(),
        "episode_cost": state.cost.copy(),
        "episode_mean_action_norm": np.where(state.steps > 0, state.action_norm / steps, 0.0),
        "episode_return": state.episode_return.copy(),
    }


def observation(params: EnvParams, state: State) -> NDArray[np.float32]:
    """The observations ``(N, observation_size)`` float32 of ``state`` (layout in :mod:`arm_nav_env.observation`)."""
    batch = state.batch
    n, m = batch.obstacle_x.shape
    obs = np.empty((n, observation_size(m)), dtype=np.float32)
    to_target_x = batch.target[:, 0] - state.x
    to_target_y = batch.target[:, 1] - state.y
    elbow_x, elbow_y = elbow_position(state.theta1, params.l1)
    inverse = 1.0 / np.maximum(state.distance, 1e-9)
    arm = (
        np.cos(state.theta1),
        np.sin(state.theta1),
        np.cos(state.theta2),
        np.sin(state.theta2),
        state.x,
        state.y,
        to_target_x,
        to_target_y,
        state.distance,
        to_target_x * inverse,
        to_target_y * inverse,
        singularity_distance(state.theta2, params.l2),
        elbow_x,
        elbow_y,
        batch.target[:, 0],
        batch.target[:, 1],
        batch.start[:, 0],
        batch.start[:, 1],
        batch.target_radius,
    )
    for column, values in enumerate(arm):
        obs[:, column] = values
    slots = obs[:, HEAD_SIZE:].reshape(n, m, len(SLOT_FIELDS))
    present = batch.present
    slots[..., 0] = np.where(present, batch.obstacle_x, 0.0)
    slots[..., 1] = np.where(present, batch.obstacle_y, 0.0)
    slots[..., 2] = np.where(present, batch.obstacle_radius, 0.0)
    slots[..., 3] = present
    slots[..., 4] = np.minimum(state.link2_clearance, CLEARANCE_BOUND * params.reach)
    slots[..., 5] = np.where(present, state.away_x, 0.0)
    slots[..., 6] = np.where(present, state.away_y, 0.0)
    return obs
