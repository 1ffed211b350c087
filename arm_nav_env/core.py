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
    link_gaps,
    norm,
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
    task_observation: NDArray[np.float32]
    """(N, observation_size) the per-episode part of the observation; the per-step entries are zero."""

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
        target_radius = np.array([s.target_radius for s in scenarios], dtype=np.float64)
        task = np.zeros((n, observation_size(max_obstacles)), dtype=np.float32)
        arm_size = HEAD_SIZE - 5  # the task fields close the head: target, start, target radius
        task[:, arm_size : arm_size + 2] = target
        task[:, arm_size + 2 : arm_size + 4] = start
        task[:, arm_size + 4] = target_radius
        slots = task[:, HEAD_SIZE:].reshape(n, max_obstacles, len(SLOT_FIELDS))
        slots[..., 0] = np.where(present, obstacle_x, 0.0)
        slots[..., 1] = np.where(present, obstacle_y, 0.0)
        slots[..., 2] = np.where(present, obstacle_radius, 0.0)
        slots[..., 3] = present
        return cls(
            start=start,
            target=target,
            target_radius=target_radius,
            obstacle_x=obstacle_x,
            obstacle_y=obstacle_y,
            obstacle_radius=obstacle_radius,
            present=present,
            start_distance=norm(target[:, 0] - start[:, 0], target[:, 1] - start[:, 1]),
            task_observation=task,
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
    params: EnvParams, ox: Array, oy: Array, r: Array, theta1: Array, x: Array, y: Array
) -> PoseClearances:
    """Both links' clearances to the ``(N, M)`` obstacle slots ``(ox, oy, r)``.

    Link 1 is checked too, since a user may lift Assumption 1.
    """
    elbow_x, elbow_y = elbow_position(theta1, params.l1)
    link1, link2, dx, dy = link_gaps(
        elbow_x[:, None], elbow_y[:, None], x[:, None], y[:, None], ox, oy, r, params.l1, params.l2
    )
    return PoseClearances(link2, dx, dy, np.minimum(link1.min(axis=1), link2.min(axis=1)))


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
    clearances = pose_clearances(
        params, batch.obstacle_x, batch.obstacle_y, batch.obstacle_radius, theta1, x, y
    )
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
    """What one step earned, per env (what it did is in the new state)."""

    reward: Array
    """The sum of ``terms`` (:func:`reward`)."""
    terms: dict[str, Array]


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
    detection, :mod:`arm_nav_env.collision`). The reward (:func:`reward`)
    and the episode metrics advance with it.
    """
    batch = state.batch
    velocity = action * params.v_max
    u1, u2 = velocity[:, 0], velocity[:, 1]
    dt = params.dt
    r_low, r_high = params.safe_radii
    speed = norm(u1, u2)
    reach = speed * dt  # length of the end-effector's segment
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
        ox, oy, r = batch.obstacle_x[rows], batch.obstacle_y[rows], batch.obstacle_radius[rows]
        return pose_clearances(params, ox, oy, r, theta1, x, y).smallest

    def pose_at(t: Array, rows: Any = slice(None)) -> tuple[list[Array], PoseClearances]:
        pose = exact_flow(state.theta1[rows], state.x[rows], state.y[rows], u1[rows], u2[rows], t, *lengths)
        ox, oy, r = batch.obstacle_x[rows], batch.obstacle_y[rows], batch.obstacle_radius[rows]
        return list(pose), pose_clearances(params, ox, oy, r, pose[0], pose[2], pose[3])

    lengths = (params.l1, params.l2)
    (theta1, theta2, x, y), clearances = pose_at(t_end)
    t_contact = first_contact_time(
        state.theta1,
        state.x,
        state.y,
        u1,
        u2,
        t_end,
        state.clearance,
        clearances.smallest,
        clearance_at,
        params.l1,
        params.l2,
        sin_floor=params.singularity_margin / params.l2,
    )
    t_stop = np.minimum(t_contact, t_end)
    stopped = np.flatnonzero(np.isfinite(t_contact))
    if len(stopped):  # these arms stop short, at their contact: measure the pose there
        pose, at_contact = pose_at(t_stop[stopped], stopped)
        for values, contact_values in zip((theta1, theta2, x, y), pose, strict=True):
            values[stopped] = contact_values
        for name in ("link2", "away_x", "away_y", "smallest"):
            getattr(clearances, name)[stopped] = getattr(at_contact, name)
    collided = clearances.smallest <= CONTACT_TOLERANCE
    reached = (t_goal <= t_stop) & ~collided
    singular = (t_singular <= t_stop) & ~collided & ~reached
    outcome = np.zeros(state.num_envs, dtype=np.int8)
    outcome[singular] = SINGULARITY
    outcome[collided] = COLLISION
    outcome[reached] = SUCCESS
    distance = norm(batch.target[:, 0] - x, batch.target[:, 1] - y)
    action_norm = speed / params.v_max
    rewards, terms = reward(
        params,
        action_norm * action_norm,
        state.distance,
        distance,
        clearances.smallest,
        reached,
        collided,
        singular,
    )
    next_state = State(
        scenarios=state.scenarios,
        batch=batch,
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
        path_length=state.path_length + speed * t_stop,
        min_clearance=np.minimum(state.min_clearance, clearances.smallest),
        cost=state.cost + (clearances.smallest < params.safety_margin),
        action_norm=state.action_norm + action_norm,
        episode_return=state.episode_return + rewards,
    )
    return next_state, Transition(rewards, terms)


def reward(
    params: EnvParams,
    action_norm_squared: Array,
    previous_distance: Array,
    distance: Array,
    clearance: Array,
    reached: NDArray[np.bool_],
    collided: NDArray[np.bool_],
    singular: NDArray[np.bool_],
) -> tuple[Array, dict[str, Array]]:
    """``(reward, terms)`` of a step from its outcome: the weighted terms, each ``(N,)``, and their sum.

    ``clearance`` and ``distance`` are measured at the step's end;
    ``action_norm_squared`` is ``|a|²`` of the clipped normalised action.
    """
    weights = params.reward_weights
    # The clearance never falls below zero (the step stops at the first contact), so this is at most 1.
    proximity = np.maximum(0.0, 1.0 - clearance / max(params.safety_margin, 1e-12))
    terms = {
        "reward_progress": weights.progress * (previous_distance - distance),
        "reward_success": weights.success * reached,
        "reward_collision": -weights.collision * collided,
        "reward_singularity": -weights.singularity * singular,
        "reward_time": np.full(len(distance), -weights.time),
        "reward_control": -weights.control * action_norm_squared,
        "reward_proximity": -weights.proximity * np.minimum(proximity, 1.0),
    }
    total = terms["reward_progress"].copy()
    for name in REWARD_TERMS[1:]:
        total += terms[name]
    return total, terms


def terminal(params: EnvParams, state: State) -> NDArray[np.bool_]:
    """Whether each episode has ended in success, collision or singularity."""
    return state.outcome != 0


def truncated(params: EnvParams, state: State) -> NDArray[np.bool_]:
    """Whether each episode has reached ``max_episode_steps``."""
    if params.max_episode_steps is None:
        return np.zeros(state.num_envs, dtype=bool)
    return state.steps >= params.max_episode_steps


_REASONS = np.array(TERMINATION_REASONS, dtype=object)


def info(params: EnvParams, state: State, fresh: bool = True) -> dict[str, np.ndarray]:
    """The per-env measurements reported in ``info``, each an ``(N,)`` array.

    The ``episode_*`` entries are the episode's metrics so far (the one
    accumulator every episode runner reads). With ``fresh`` every array is a
    new one that the caller may keep or change; without it some are the
    state's own (for a caller that only reads them at once).
    """

    def own(array: np.ndarray) -> np.ndarray:
        return array.copy() if fresh else array

    return {
        "is_success": state.outcome == SUCCESS,
        "termination_reason": _REASONS[state.outcome],
        "distance": own(state.distance),
        "clearance": own(state.clearance),
        "singularity_distance": singularity_distance(state.theta2, params.l2),
        "lyapunov": 0.5 * state.distance * state.distance,
        "cost": (state.clearance < params.safety_margin).astype(np.float64),
        "time": own(state.elapsed),
        "episode_steps": own(state.steps),
        "episode_path_length": own(state.path_length),
        "episode_min_clearance": own(state.min_clearance),
        "episode_cost": own(state.cost),
        "episode_mean_action_norm": state.action_norm / np.maximum(state.steps, 1),
        "episode_return": own(state.episode_return),
    }


def observation(params: EnvParams, state: State) -> NDArray[np.float32]:
    """The observations ``(N, observation_size)`` float32 of ``state`` (layout in :mod:`arm_nav_env.observation`)."""
    batch = state.batch
    n, m = batch.obstacle_x.shape
    obs = batch.task_observation.copy()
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
    )
    obs[:, : len(arm)] = np.array(arm).T
    slots = obs[:, HEAD_SIZE:].reshape(n, m, len(SLOT_FIELDS))
    slots[..., 4] = np.minimum(state.link2_clearance, CLEARANCE_BOUND * params.reach)
    present = batch.present
    slots[..., 5] = np.where(present, state.away_x, 0.0)
    slots[..., 6] = np.where(present, state.away_y, 0.0)
    return obs
