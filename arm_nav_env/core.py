"""The functional core: parameters, state, and the pure batched steps every env shell calls.

Shaped like Gymnasium's ``FuncEnv``: :func:`initial` builds a :class:`State`
for N scenarios, :func:`transition` advances it by one control step, and
:func:`observation`, :func:`reward`, :func:`terminal` and :func:`info` read
it. Every function returns new arrays and never writes into its arguments
(only :func:`put` with ``owned=True``, for a caller that holds the only
reference): a :class:`State` is a value. :class:`TwoLinkArmObstaclesEnv` is a batch of one
over these functions and :class:`TwoLinkArmObstaclesVectorEnv` a batch of N,
so the two agree by construction. Episode metrics (path length, smallest
clearance, cost, return) accumulate in the state, so everything that runs
episodes reads them from ``info`` instead of keeping its own tally.

Each function is a thin Python layer over compiled kernels (numba): one
scalar function per row (``_transition_row``, ``_observation_row``, ...) and
a loop over the rows, serial for small batches and ``prange`` (threads) for
:data:`PARALLEL_MIN_ROWS` rows or more; :func:`step` fuses the transition,
observation and info into one pass for the vector env. A state is one
``(N, 14 + 3M)`` array (:data:`ARM_COLUMNS`, then per-slot link-2 clearances)
and a scenario batch one ``(N, 7 + 3M)`` table, ``M = max_obstacles``, so a
kernel call takes few arrays. Lengths in m, times in s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from functools import cached_property
from typing import Any

import numba
import numpy as np
from numba import njit, prange
from numpy.typing import ArrayLike, NDArray

from arm_nav_env.collision import CONTACT_TOLERANCE, first_contact_time_scalar
from arm_nav_env.geometry import (
    annulus_exit_time_scalar,
    disk_entry_time_scalar,
    link_gaps_scalar,
    norm,
    norm_scalar,
    singularity_distance_of_sine_scalar,
    singularity_free_radii,
)
from arm_nav_env.kinematics import (
    elbow_of_cosine_sine_scalar,
    exact_flow_pose_scalar,
    inverse_kinematics,
    pose_scalar,
)
from arm_nav_env.observation import (
    CLEARANCE_BOUND,
    HEAD_SIZE,
    OBSTACLE_CENTRE_BOUND,
    SLOT_FIELDS,
    observation_bounds,
    observation_size,
)
from arm_nav_env.scenario import (
    FAMILIES,
    PRESETS,
    RandomScenarioConfig,
    Scenario,
    ScenarioMixture,
    random_scenarios,
    validate_scenario,
)

Array = NDArray[np.float64]
ScenarioSpec = str | Scenario | ScenarioMixture | Mapping[str, float]

MAX_LINK_LENGTH = 1e4
"""Longest link, m: beyond it float32 observations lose the millimetres a step of the arm moves by."""
MAX_OBSTACLE_SLOTS = 256
"""Most obstacle slots an env may have (the observation grows by 7 entries a slot)."""
MAX_EPISODE_STEPS = 1000
"""Default episode limit: 100 s at ``dt = 0.1`` s, room for the paper's exponential approach (E8)."""

# -- validation of user input ----------------------------------------------------


def real_number(name: str, value: Any, *, minimum: float | None = None, above: float | None = None) -> float:
    """``value`` as a finite float, or a ``ValueError`` naming ``name`` and the rule."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
    try:
        number = float(value)
    except OverflowError:  # an int too large for a float
        number = math.inf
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


def params_of(env: Any) -> EnvParams:
    """The :class:`EnvParams` of a ``TwoLinkArmObstacles`` env (single or vector, wrapped or not), or a
    ``ValueError`` naming what was given instead (the policies' ``from_env``)."""
    params = getattr(getattr(env, "unwrapped", env), "params", None)
    if not isinstance(params, EnvParams):
        raise ValueError(
            "from_env needs a TwoLinkArmObstacles env (single or vector, wrapped or not), got "
            f"{type(getattr(env, 'unwrapped', env)).__name__}"
        )
    return params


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
    """``"random"``, a scenario family's name (``clutter``, ``near-start``, ``tiny``, ``unassumed``), a
    mixture of families (``{name: weight}``, see ``ScenarioMixture``), a preset name (``paper-sim1``,
    ``paper-ex1``, ``paper-ex2``) or a ``Scenario``."""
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
        for name in ("l1", "l2"):
            if getattr(self, name) > MAX_LINK_LENGTH:
                raise ValueError(f"{name} must be <= {MAX_LINK_LENGTH:g} m, got {getattr(self, name)!r}")
        put(self, "singularity_margin", real_number("singularity_margin", self.singularity_margin, above=0.0))
        put(self, "safety_margin", real_number("safety_margin", self.safety_margin, minimum=0.0))
        singularity_free_radii(self.l1, self.l2, self.singularity_margin)  # margin < l2
        put(self, "max_obstacles", whole_number("max_obstacles", self.max_obstacles, minimum=1))
        if self.max_obstacles > MAX_OBSTACLE_SLOTS:
            raise ValueError(f"max_obstacles must be <= {MAX_OBSTACLE_SLOTS}, got {self.max_obstacles}")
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
    def constants(self) -> Array:
        """The numbers the compiled step kernels read, in one float64 array (see ``core.L1`` ...)."""
        r_low, r_high = self.safe_radii
        w = self.reward_weights
        return np.array(
            [
                self.l1, self.l2, self.dt, self.v_max, r_low, r_high,
                self.singularity_margin / self.l2, self.safety_margin, CLEARANCE_BOUND * self.reach,
                w.progress, w.success, w.collision, w.singularity, w.time, w.control, w.proximity,
            ]
        )  # fmt: skip

    @cached_property
    def random_config(self) -> RandomScenarioConfig:
        """Rules of random scenarios, scaled to the arm (Table I's 12 m reach is scale 1)."""
        return RandomScenarioConfig.for_arm(
            self.l1, self.l2, min_obstacles=self.min_random_obstacles, max_obstacles=self.max_random_obstacles
        )

    @cached_property
    def observation_size(self) -> int:
        """Length of the observation vector."""
        return observation_size(self.max_obstacles)

    def observation_bounds(self) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """``(low, high)`` of the observation space."""
        return observation_bounds(self.l1, self.l2, self.max_obstacles)

    def resolve(self, spec: Any, where: str = "scenario") -> ScenarioSpec:
        """A preset name resolved, a mixture built and a :class:`Scenario` validated against the arm;
        ``"random"`` and family names pass (a family that lifts Assumption 1 needs
        ``enforce_assumption_1=False``)."""
        if isinstance(spec, Mapping | list | tuple):
            spec = ScenarioMixture.of(spec, where)
        if isinstance(spec, ScenarioMixture) or (isinstance(spec, str) and spec in FAMILIES):
            lifted = not (
                spec.assumption_1 if isinstance(spec, ScenarioMixture) else FAMILIES[spec].assumption_1
            )
            if lifted and self.enforce_assumption_1:
                raise ValueError(
                    f"{where}={spec!r} draws obstacles that break Assumption 1; "
                    "pass enforce_assumption_1=False to allow them"
                )
            for name in spec.names if isinstance(spec, ScenarioMixture) else (spec,):
                config = self.random_config if name == "random" else FAMILIES[name].config(self.l1, self.l2)
                config.start_radii(self.l1, self.l2, self.singularity_margin)
                if config.most_obstacles > self.max_obstacles:
                    raise ValueError(
                        f"{where}: family {name!r} draws up to {config.most_obstacles} obstacles, more than "
                        f"max_obstacles={self.max_obstacles} observation slots"
                    )
            return spec
        if isinstance(spec, str):
            if spec not in PRESETS:
                raise ValueError(
                    f"{where} must be 'random', a family name {sorted(FAMILIES)}, a mixture "
                    f"{{family: weight}}, a preset name {sorted(PRESETS)} or a Scenario, got {spec!r}"
                )
            spec = PRESETS[spec]
        if not isinstance(spec, Scenario):
            raise ValueError(
                f"{where} must be 'random', a family name, a mixture, a preset name or a Scenario, "
                f"got {type(spec).__name__}"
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
        """Concrete scenarios for resolved ``specs``; the random ones are drawn together from ``rng``,
        family by family (a mixture's rows first draw their family)."""
        scenarios: list[Any] = list(specs)
        names: dict[int, str] = {}
        mixtures: dict[ScenarioMixture, list[int]] = {}
        for row, spec in enumerate(specs):
            if isinstance(spec, ScenarioMixture):
                mixtures.setdefault(spec, []).append(row)
            elif not isinstance(spec, Scenario):
                names[row] = str(spec)
        for mixture, rows in mixtures.items():
            names.update(zip(rows, mixture.choose(rng, len(rows)), strict=True))
        families: dict[str, list[int]] = {}
        for row in sorted(names):
            families.setdefault(names[row], []).append(row)
        for name, rows in families.items():
            config = self.random_config if name == "random" else FAMILIES[name].config(self.l1, self.l2)
            drawn = random_scenarios(
                rng,
                len(rows),
                l1=self.l1,
                l2=self.l2,
                singularity_margin=self.singularity_margin,
                config=config,
            )
            for row, scenario in zip(rows, drawn, strict=True):
                scenarios[row] = scenario
        return scenarios


# -- state -------------------------------------------------------------------------

# Columns of ScenarioBatch.task.
TASK_COLUMNS = (
    "start_x",
    "start_y",
    "target_x",
    "target_y",
    "target_radius",
    "start_distance",
    "obstacle_count",
)
START_X, START_Y, TARGET_X, TARGET_Y, TARGET_RADIUS, START_DISTANCE, OBSTACLE_COUNT = range(len(TASK_COLUMNS))
# Columns of State.arm: the pose, what is measured there, the outcome and the episode's metrics.
ARM_COLUMNS = (
    "theta1",
    "theta2",
    "x",
    "y",
    "distance",
    "clearance",
    "outcome",
    "steps",
    "elapsed",
    "path_length",
    "min_clearance",
    "cost",
    "action_norm",
    "episode_return",
)
(
    THETA1,
    THETA2,
    X,
    Y,
    DISTANCE,
    CLEARANCE,
    OUTCOME,
    STEPS,
    ELAPSED,
    PATH_LENGTH,
    MIN_CLEARANCE,
    COST,
    ACTION_NORM,
    EPISODE_RETURN,
) = range(len(ARM_COLUMNS))
# Columns of State.slots, per obstacle slot.
LINK2_CLEARANCE, AWAY_X, AWAY_Y = range(3)
_ARM_SIZE = HEAD_SIZE - 5  # observation entries before the task fields (target, start, target radius)
_SLOTS = len(ARM_COLUMNS)  # where the slots start in a state's row
_OBSTACLES = len(TASK_COLUMNS)  # where the obstacles start in a table's row
_EARNED = 8  # the reward and its 7 terms

# Codes of outcomes; index into TERMINATION_REASONS.
TERMINATION_REASONS: tuple[str | None, ...] = (None, "success", "collision", "singularity")
SUCCESS, COLLISION, SINGULARITY = 1, 2, 3


@dataclass(frozen=True)
class ScenarioBatch:
    """N scenarios as arrays, one row per env."""

    table: Array
    """(N, 7 + 3M) per row the :data:`TASK_COLUMNS`, then ``(x, y, radius)`` of each obstacle slot."""

    @classmethod
    def of(cls, scenarios: Sequence[Scenario], max_obstacles: int) -> ScenarioBatch:
        """Stack scenarios into arrays."""
        n = len(scenarios)
        table = np.zeros((n, len(TASK_COLUMNS) + 3 * max_obstacles))
        task, obstacles = (
            table[:, : len(TASK_COLUMNS)],
            table[:, len(TASK_COLUMNS) :].reshape(n, max_obstacles, 3),
        )
        for row, scenario in enumerate(scenarios):
            count = len(scenario.obstacles)
            if count:
                obstacles[row, :count] = scenario.obstacles
            task[row, :5] = (*scenario.start, *scenario.target, scenario.target_radius)
            task[row, OBSTACLE_COUNT] = count
        task[:, START_DISTANCE] = norm(
            task[:, TARGET_X] - task[:, START_X], task[:, TARGET_Y] - task[:, START_Y]
        )
        return cls(table)

    @property
    def task(self) -> Array:
        """(N, 7) the :data:`TASK_COLUMNS` (start, target, target radius, start distance, obstacle count)."""
        return self.table[:, : len(TASK_COLUMNS)]

    @property
    def obstacles(self) -> Array:
        """(N, M, 3) ``(x, y, radius)`` of each slot; a scenario's obstacles fill its first slots, the rest are 0."""
        return self.table[:, len(TASK_COLUMNS) :].reshape(len(self.table), -1, 3)

    @property
    def start(self) -> Array:
        """(N, 2) start positions."""
        return self.task[:, START_X : START_Y + 1]

    @property
    def target(self) -> Array:
        """(N, 2) target centres."""
        return self.task[:, TARGET_X : TARGET_Y + 1]

    @property
    def target_radius(self) -> Array:
        """(N,) target radii."""
        return self.task[:, TARGET_RADIUS]

    @property
    def present(self) -> NDArray[np.bool_]:
        """(N, M) whether each slot holds an obstacle."""
        return np.arange(self.obstacles.shape[1]) < self.table[:, OBSTACLE_COUNT, None]


@dataclass(frozen=True)
class State:
    """N arms, their scenarios, what is measured at their poses, and their episodes' metrics.

    A value: functions of the core return new states and never write into one.
    Per-arm numbers are the columns of ``arm`` (:data:`ARM_COLUMNS`), readable
    by name as read-only views (``state.x``, ``state.clearance``, ...);
    ``outcome`` and ``steps`` read as integer arrays.
    """

    scenarios: tuple[Scenario, ...]
    batch: ScenarioBatch
    arm: Array
    """(N, 14 + 3M): the :data:`ARM_COLUMNS` (θ1, θ2, x, y; distance to the target centre; smallest
    clearance over both links and all obstacles; outcome code, 0 while running, else the index in
    :data:`TERMINATION_REASONS`; steps; seconds since the episode started; the episode's path length,
    smallest clearance, summed ``info["cost"]``, summed action norm and return), then :attr:`slots`."""

    @property
    def slots(self) -> Array:
        """(N, M, 3) per slot: link 2's clearance ``R_l`` (+inf for empty slots) and ``X*_l − o_l``, from
        the centre to link 2's closest point (zero for empty slots)."""
        return self.arm[:, len(ARM_COLUMNS) :].reshape(len(self.arm), -1, 3)

    @property
    def num_envs(self) -> int:
        """N."""
        return len(self.arm)

    @property
    def outcome(self) -> NDArray[np.int8]:
        """(N,) outcome codes, indices into :data:`TERMINATION_REASONS`."""
        return self.arm[:, OUTCOME].astype(np.int8)

    @property
    def steps(self) -> NDArray[np.int64]:
        """(N,) steps taken this episode."""
        return self.arm[:, STEPS].astype(np.int64)

    def __getattr__(self, name: str) -> Array:
        # Named read-only views of the arm columns; only called for names that are not attributes.
        if name in _ARM_INDEX:
            view = self.arm[:, _ARM_INDEX[name]]
            view.flags.writeable = False
            return view
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")


_ARM_INDEX = {name: index for index, name in enumerate(ARM_COLUMNS)}


def take(state: State, rows: slice | NDArray[np.intp]) -> State:
    """A new state of ``rows`` of ``state``."""
    scenarios = state.scenarios[rows] if isinstance(rows, slice) else tuple(state.scenarios[i] for i in rows)
    return State(scenarios, ScenarioBatch(state.batch.table[rows].copy()), state.arm[rows].copy())


def put(state: State, rows: NDArray[np.intp], part: State, *, owned: bool = False) -> State:
    """A new state: ``state`` with ``rows`` replaced by the rows of ``part``.

    With ``owned`` the caller holds the only reference to ``state`` and to
    every earlier state sharing its scenario batch (as a vector env does), so
    their arrays are written into instead of copied.
    """

    def merged(old: np.ndarray, new: np.ndarray, copy: bool = True) -> np.ndarray:
        out = old.copy() if copy else old
        out[rows] = new
        return out

    scenarios = list(state.scenarios)
    for row, scenario in zip(rows, part.scenarios, strict=True):
        scenarios[row] = scenario
    old, new = state.batch, part.batch
    batch = ScenarioBatch(merged(old.table, new.table, copy=not owned))
    return State(tuple(scenarios), batch, merged(state.arm, part.arm, copy=not owned))


# -- compiled kernels ------------------------------------------------------------------
# One scalar function per row, called by a serial loop (a batch of one never
# starts threads) or a parallel one (numba's threading layer) over the rows.

# Entries of EnvParams.constants.
L1, L2, DT, V_MAX, R_LOW, R_HIGH, SIN_FLOOR, SAFETY_MARGIN, CLEARANCE_CAP = range(9)
WEIGHTS = 9  # the reward weights follow, in the order of REWARD_TERMS
PARALLEL_MIN_ROWS = 256
"""Batches smaller than this run on the calling thread."""


@njit(cache=True, inline="always")
def _measure_pose_row(
    elbow_x: float, elbow_y: float, x: float, y: float, table: Array, i: int, l1: float, l2: float, out: Array,
    row: int,
) -> float:  # fmt: skip
    """Write link 2's clearance and ``X* − o`` per slot of ``table[i]``'s obstacles into ``out[row]``'s
    slots; the smallest clearance of both links. (Kernels index 2-D arrays: row slices cost more.)"""
    count = int(table[i, OBSTACLE_COUNT])
    smallest = math.inf
    for k in range((out.shape[1] - _SLOTS) // 3):
        slot, obstacle = _SLOTS + 3 * k, _OBSTACLES + 3 * k
        if k < count:
            link1, link2, away_x, away_y = link_gaps_scalar(
                elbow_x,
                elbow_y,
                x,
                y,
                table[i, obstacle],
                table[i, obstacle + 1],
                table[i, obstacle + 2],
                l1,
                l2,
            )
            out[row, slot + LINK2_CLEARANCE] = link2
            out[row, slot + AWAY_X], out[row, slot + AWAY_Y] = away_x, away_y
            smallest = min(smallest, link1, link2)
        else:
            out[row, slot + LINK2_CLEARANCE], out[row, slot + AWAY_X], out[row, slot + AWAY_Y] = (
                math.inf,
                0.0,
                0.0,
            )
    return smallest


@njit(cache=True, inline="always")
def _reward_row(
    constants: Array,
    action_norm_squared: float,
    previous_distance: float,
    distance: float,
    clearance: float,
    reached: bool,
    collided: bool,
    singular: bool,
    earned: Array,
    i: int,
) -> float:
    """Write the reward into ``earned[0, i]`` and its weighted terms (order of :data:`REWARD_TERMS`)
    below it; the reward."""
    # The clearance never falls below zero (the step stops at the first contact), so this is at most 1.
    proximity = max(0.0, 1.0 - clearance / max(constants[SAFETY_MARGIN], 1e-12))
    terms = (
        constants[WEIGHTS] * (previous_distance - distance),
        constants[WEIGHTS + 1] * reached,
        -constants[WEIGHTS + 2] * collided,
        -constants[WEIGHTS + 3] * singular,
        -constants[WEIGHTS + 4],
        -constants[WEIGHTS + 5] * action_norm_squared,
        -constants[WEIGHTS + 6] * min(proximity, 1.0),
    )
    total = 0.0
    for j in range(7):
        earned[1 + j, i] = terms[j]
        total += terms[j]
    earned[0, i] = total
    return total


@njit(cache=True)
def _transition_row(
    constants: Array, table: Array, arm: Array, actions: Array, out: Array, earned: Array, i: int
) -> tuple[bool, float, float, float, float]:
    """Row ``i`` of :func:`transition`: clip the action, step, measure, earn.

    ``out[i]`` receives the next state's row, ``earned[:, i]`` the reward and its terms.
    Returns whether the action was finite (nothing is written if not) and
    ``cos θ1, sin θ1, cos θ2, sin θ2`` of the new pose, for the observation.
    """
    l1, l2, dt, v_max = constants[L1], constants[L2], constants[DT], constants[V_MAX]
    a1, a2 = actions[i, 0], actions[i, 1]
    if not (math.isfinite(a1) and math.isfinite(a2)):
        return False, 0.0, 0.0, 0.0, 0.0
    size = math.hypot(a1, a2)  # hypot does not overflow for huge finite actions
    scale = v_max / size if size > 1.0 else v_max
    u1, u2 = a1 * scale, a2 * scale
    theta1, x, y = arm[i, THETA1], arm[i, X], arm[i, Y]
    target_x, target_y, target_radius = table[i, TARGET_X], table[i, TARGET_Y], table[i, TARGET_RADIUS]
    speed = norm_scalar(u1, u2)
    reach = speed * dt  # length of the end-effector's segment
    # The exact event times are solved only where the segment can get there.
    t_goal = math.inf
    if arm[i, DISTANCE] - reach <= target_radius:
        t_goal = disk_entry_time_scalar(x, y, u1, u2, target_x, target_y, target_radius, dt)
    radius = norm_scalar(x, y)
    t_singular = math.inf
    if radius - reach <= constants[R_LOW] or radius + reach >= constants[R_HIGH]:
        t_singular = annulus_exit_time_scalar(x, y, u1, u2, constants[R_LOW], constants[R_HIGH], dt)
    t_end = min(t_goal, t_singular, dt)
    t_contact = first_contact_time_scalar(
        theta1, x, y, u1, u2, t_end, arm[i, CLEARANCE], table, i, _OBSTACLES, int(table[i, OBSTACLE_COUNT]),
        l1, l2, constants[SIN_FLOOR],
    )  # fmt: skip
    t_stop = min(t_contact, t_end)
    theta1, theta2, x, y, cos1, sin1, cos2, sin2 = exact_flow_pose_scalar(
        theta1, x, y, u1, u2, t_stop, l1, l2
    )
    elbow_x, elbow_y = elbow_of_cosine_sine_scalar(cos1, sin1, l1)
    clearance = _measure_pose_row(elbow_x, elbow_y, x, y, table, i, l1, l2, out, i)
    collided = t_contact < math.inf or clearance <= CONTACT_TOLERANCE
    reached = not collided and t_goal <= t_stop
    singular = not collided and not reached and t_singular <= t_stop
    distance = norm_scalar(target_x - x, target_y - y)
    action_norm = speed / v_max
    reward = _reward_row(
        constants, action_norm * action_norm, arm[i, DISTANCE], distance, clearance, reached, collided, singular,
        earned, i,
    )  # fmt: skip
    out[i, THETA1], out[i, THETA2], out[i, X], out[i, Y] = theta1, theta2, x, y
    out[i, DISTANCE], out[i, CLEARANCE] = distance, clearance
    out[i, OUTCOME] = SUCCESS if reached else COLLISION if collided else SINGULARITY if singular else 0
    out[i, STEPS] = arm[i, STEPS] + 1.0
    out[i, ELAPSED] = arm[i, ELAPSED] + t_stop
    out[i, PATH_LENGTH] = arm[i, PATH_LENGTH] + speed * t_stop
    out[i, MIN_CLEARANCE] = min(arm[i, MIN_CLEARANCE], clearance)
    out[i, COST] = arm[i, COST] + (clearance < constants[SAFETY_MARGIN])
    out[i, ACTION_NORM] = arm[i, ACTION_NORM] + action_norm
    out[i, EPISODE_RETURN] = arm[i, EPISODE_RETURN] + reward
    return True, cos1, sin1, cos2, sin2


@njit(cache=True)
def _transition_serial(constants, table, arm, actions):  # type: ignore[no-untyped-def]
    out, earned = np.empty_like(arm), np.empty((_EARNED, len(arm)))
    finite = True
    for i in range(len(arm)):
        finite &= _transition_row(constants, table, arm, actions, out, earned, i)[0]
    return finite, out, earned


@njit(cache=True, parallel=True)
def _transition_parallel(constants, table, arm, actions):  # type: ignore[no-untyped-def]
    out, earned = np.empty_like(arm), np.empty((_EARNED, len(arm)))
    finite = np.empty(len(arm), dtype=np.bool_)
    for i in prange(len(arm)):
        finite[i] = _transition_row(constants, table, arm, actions, out, earned, i)[0]
    return finite.all(), out, earned


@njit(cache=True)
def _step_serial(constants, table, arm, actions, size):  # type: ignore[no-untyped-def]
    out, earned = np.empty_like(arm), np.empty((_EARNED, len(arm)))
    obs = np.empty((len(arm), size), dtype=np.float32)
    measured = np.empty((len(INFO_MEASUREMENTS), len(arm)))
    finite = True
    for i in range(len(arm)):
        ok, cos1, sin1, cos2, sin2 = _transition_row(constants, table, arm, actions, out, earned, i)
        finite &= ok
        _observation_fill(constants, table, out, i, obs, i, cos1, sin1, cos2, sin2)
        _info_into(constants, out, measured, i, sin2)
    return finite, out, earned, obs, measured


@njit(cache=True, parallel=True)
def _step_parallel(constants, table, arm, actions, size):  # type: ignore[no-untyped-def]
    out, earned = np.empty_like(arm), np.empty((_EARNED, len(arm)))
    obs = np.empty((len(arm), size), dtype=np.float32)
    measured = np.empty((len(INFO_MEASUREMENTS), len(arm)))
    finite = np.empty(len(arm), dtype=np.bool_)
    for i in prange(len(arm)):
        ok, cos1, sin1, cos2, sin2 = _transition_row(constants, table, arm, actions, out, earned, i)
        finite[i] = ok
        _observation_fill(constants, table, out, i, obs, i, cos1, sin1, cos2, sin2)
        _info_into(constants, out, measured, i, sin2)
    return finite.all(), out, earned, obs, measured


@njit(cache=True)
def _pose_rows(constants: Array, table: Array, arm: Array) -> None:
    """Measure ``CLEARANCE`` and the slots in each row of ``arm`` at its pose."""
    for i in range(len(arm)):
        _, _, cos1, sin1, _, _ = pose_scalar(arm[i, X], arm[i, Y], constants[L1], constants[L2], math.nan)
        elbow_x, elbow_y = elbow_of_cosine_sine_scalar(cos1, sin1, constants[L1])
        arm[i, CLEARANCE] = _measure_pose_row(
            elbow_x, elbow_y, arm[i, X], arm[i, Y], table, i, constants[L1], constants[L2], arm, i
        )


@njit(cache=True)
def _observation_row(constants: Array, table: Array, arm: Array, i: int, obs: Array, row: int) -> None:
    """Fill ``obs[row]`` from the batch's ``table[i]`` and the state's ``arm[i]``."""
    _, _, cos1, sin1, cos2, sin2 = pose_scalar(arm[i, X], arm[i, Y], constants[L1], constants[L2], math.nan)
    _observation_fill(constants, table, arm, i, obs, row, cos1, sin1, cos2, sin2)


@njit(cache=True, inline="always")
def _observation_fill(
    constants: Array, table: Array, arm: Array, i: int, obs: Array, row: int, cos1: float, sin1: float,
    cos2: float, sin2: float,
) -> None:  # fmt: skip
    """:func:`_observation_row` given ``cos θ1, sin θ1, cos θ2, sin θ2`` of ``arm[i]``'s pose."""
    x, y, distance = arm[i, X], arm[i, Y], arm[i, DISTANCE]
    to_target_x, to_target_y = table[i, TARGET_X] - x, table[i, TARGET_Y] - y
    inverse = 1.0 / max(distance, 1e-9)
    obs[row, 0], obs[row, 1], obs[row, 2], obs[row, 3] = cos1, sin1, cos2, sin2
    obs[row, 4], obs[row, 5], obs[row, 6], obs[row, 7] = x, y, to_target_x, to_target_y
    obs[row, 8], obs[row, 9], obs[row, 10] = distance, to_target_x * inverse, to_target_y * inverse
    obs[row, 11] = singularity_distance_of_sine_scalar(sin2, constants[L2])
    obs[row, 12], obs[row, 13] = elbow_of_cosine_sine_scalar(cos1, sin1, constants[L1])
    obs[row, _ARM_SIZE], obs[row, _ARM_SIZE + 1] = table[i, TARGET_X], table[i, TARGET_Y]
    obs[row, _ARM_SIZE + 2], obs[row, _ARM_SIZE + 3] = table[i, START_X], table[i, START_Y]
    obs[row, _ARM_SIZE + 4] = table[i, TARGET_RADIUS]
    width, count = len(SLOT_FIELDS), int(table[i, OBSTACLE_COUNT])
    for k in range((arm.shape[1] - _SLOTS) // 3):
        base, slot, obstacle = HEAD_SIZE + width * k, _SLOTS + 3 * k, _OBSTACLES + 3 * k
        obs[row, base + 4] = min(arm[i, slot + LINK2_CLEARANCE], constants[CLEARANCE_CAP])
        if k < count:  # an empty slot is zeros with the clearance at its cap
            obs[row, base], obs[row, base + 1] = table[i, obstacle], table[i, obstacle + 1]
            obs[row, base + 2], obs[row, base + 3] = table[i, obstacle + 2], 1.0
            obs[row, base + 5], obs[row, base + 6] = arm[i, slot + AWAY_X], arm[i, slot + AWAY_Y]
        else:
            obs[row, base] = obs[row, base + 1] = obs[row, base + 2] = obs[row, base + 3] = 0.0
            obs[row, base + 5] = obs[row, base + 6] = 0.0


@njit(cache=True)
def _observation_serial(constants, table, arm, size):  # type: ignore[no-untyped-def]
    obs = np.empty((len(arm), size), dtype=np.float32)
    for i in range(len(arm)):
        _observation_row(constants, table, arm, i, obs, i)
    return obs


@njit(cache=True, parallel=True)
def _observation_parallel(constants, table, arm, size):  # type: ignore[no-untyped-def]
    obs = np.empty((len(arm), size), dtype=np.float32)
    for i in prange(len(arm)):
        _observation_row(constants, table, arm, i, obs, i)
    return obs


INFO_MEASUREMENTS = (
    "distance",
    "clearance",
    "singularity_distance",
    "lyapunov",
    "cost",
    "time",
    "episode_path_length",
    "episode_min_clearance",
    "episode_cost",
    "episode_mean_action_norm",
    "episode_return",
)
"""The float entries of ``info``, in the order :func:`_info_row` gives them."""


@njit(cache=True)
def _sin_theta2(constants: Array, arm: Array, i: int) -> float:
    """``sin θ2`` of ``arm[i]``'s pose as every kernel computes it (:func:`pose_scalar`)."""
    return pose_scalar(arm[i, X], arm[i, Y], constants[L1], constants[L2], math.nan)[5]


@njit(cache=True, inline="always")
def _info_row(constants: Array, arm: Array, i: int, sin2: float) -> tuple[float, ...]:
    """The :data:`INFO_MEASUREMENTS` of ``arm[i]``, whose ``sin θ2`` is ``sin2``."""
    distance, clearance = arm[i, DISTANCE], arm[i, CLEARANCE]
    return (
        distance,
        clearance,
        singularity_distance_of_sine_scalar(sin2, constants[L2]),
        0.5 * distance * distance,
        1.0 if clearance < constants[SAFETY_MARGIN] else 0.0,
        arm[i, ELAPSED],
        arm[i, PATH_LENGTH],
        arm[i, MIN_CLEARANCE],
        arm[i, COST],
        arm[i, ACTION_NORM] / max(arm[i, STEPS], 1.0),
        arm[i, EPISODE_RETURN],
    )


@njit(cache=True, inline="always")
def _info_into(constants: Array, arm: Array, out: Array, i: int, sin2: float) -> None:
    values = _info_row(constants, arm, i, sin2)
    for j in range(len(INFO_MEASUREMENTS)):
        out[j, i] = values[j]


@njit(cache=True)
def _info_rows(constants: Array, arm: Array) -> Array:
    """(len(INFO_MEASUREMENTS), N) float entries of ``info``."""
    out = np.empty((len(INFO_MEASUREMENTS), len(arm)))
    for i in range(len(arm)):
        _info_into(constants, arm, out, i, _sin_theta2(constants, arm, i))
    return out


@njit(cache=True, parallel=True)
def _info_rows_parallel(constants: Array, arm: Array) -> Array:
    out = np.empty((len(INFO_MEASUREMENTS), len(arm)))
    for i in prange(len(arm)):
        _info_into(constants, arm, out, i, _sin_theta2(constants, arm, i))
    return out


@njit(cache=True)
def _reward_rows(
    constants, action_norm_squared, previous_distance, distance, clearance, reached, collided, singular
):  # type: ignore[no-untyped-def]
    earned = np.empty((_EARNED, len(distance)))
    for i in range(len(distance)):
        _reward_row(
            constants, action_norm_squared[i], previous_distance[i], distance[i], clearance[i],
            reached[i], collided[i], singular[i], earned, i,
        )  # fmt: skip
    return earned


def _use_threads(rows: int) -> bool:
    return rows >= PARALLEL_MIN_ROWS and numba.get_num_threads() > 1


# -- the functional core ----------------------------------------------------------------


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
    return initial_at(params, params.draw(resolved, rng))


def initial_at(params: EnvParams, scenarios: Sequence[Scenario]) -> State:
    """A state of arms at the starts of ``scenarios``, which :meth:`EnvParams.resolve` has validated."""
    batch = ScenarioBatch.of(scenarios, params.max_obstacles)
    arm = np.zeros((len(scenarios), _SLOTS + 3 * params.max_obstacles))
    arm[:, X], arm[:, Y] = batch.table[:, START_X], batch.table[:, START_Y]
    arm[:, THETA1], arm[:, THETA2] = inverse_kinematics(arm[:, X], arm[:, Y], params.l1, params.l2)
    arm[:, DISTANCE] = batch.table[:, START_DISTANCE]
    _pose_rows(params.constants, batch.table, arm)
    arm[:, MIN_CLEARANCE] = arm[:, CLEARANCE]
    return State(tuple(scenarios), batch, arm)


def moved_to(params: EnvParams, state: State, x: ArrayLike, y: ArrayLike) -> State:
    """``state`` with the end-effectors placed at ``(x, y)`` (each ``(N,)``), measured there; metrics kept.

    The joint angles are the inverse kinematics on the arm's branch, θ1
    unwrapped from its current value; the caller keeps the points reachable.
    """
    arm = state.arm.copy()
    arm[:, X], arm[:, Y] = np.broadcast_to(x, len(arm)), np.broadcast_to(y, len(arm))
    arm[:, THETA1], arm[:, THETA2] = inverse_kinematics(
        arm[:, X], arm[:, Y], params.l1, params.l2, state.arm[:, THETA1]
    )
    table = state.batch.table
    arm[:, DISTANCE] = norm(table[:, TARGET_X] - arm[:, X], table[:, TARGET_Y] - arm[:, Y])
    _pose_rows(params.constants, table, arm)
    return State(state.scenarios, state.batch, arm)


RESET_OPTIONS = ("scenario",)
"""The keys ``reset(options=...)`` takes, in every shell."""


def reset_options(options: Any) -> dict[str, Any]:
    """``options`` of a ``reset`` as a dict (``None``: empty), or a ``ValueError`` if it is not a dict or has a
    key other than :data:`RESET_OPTIONS`."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ValueError(
            f"reset options must be a dict such as {{'scenario': ...}} or None, got {type(options).__name__}"
        )
    unknown = sorted(set(options) - set(RESET_OPTIONS), key=str)
    if unknown:
        raise ValueError(
            f"reset options has unknown keys {unknown}; only {', '.join(map(repr, RESET_OPTIONS))} is accepted"
        )
    return dict(options)


def real_array(value: Any, name: str) -> Array:
    """``value`` as a float64 array, or a ``ValueError`` naming ``name`` unless it holds real numbers only
    (complex numbers, strings, dicts, ragged or object arrays are refused, not cast or half-read)."""
    try:
        array = np.asarray(value)
    except (ValueError, TypeError):  # ragged nesting
        array = None
    if array is None or array.dtype.kind not in "iuf" or isinstance(value, dict):
        kind = type(value).__name__ if array is None else f"{type(value).__name__} of {array.dtype}"
        raise ValueError(f"{name} must be real numbers, got {kind}")
    return np.ascontiguousarray(array, dtype=np.float64)


def _checked_actions(action: ArrayLike, num_envs: int, name: str) -> Array:
    """``action`` as a float64 ``(num_envs, 2)`` array, or a ``ValueError`` naming ``name``."""
    actions = real_array(action, name)
    if actions.shape != (num_envs, 2):
        raise ValueError(f"{name} must have shape ({num_envs}, 2), got {actions.shape}")
    return actions


def _refuse_non_finite(actions: Array, name: str) -> None:
    """Raise ``ValueError`` naming the rows of ``actions`` with a non-finite entry (at most five shown)."""
    bad = np.flatnonzero(~np.isfinite(actions).all(axis=1))
    shown = ", ".join(f"{name}[{row}] = {actions[row].tolist()}" for row in bad[:5])
    more = f" and {len(bad) - 5} more rows" if len(bad) > 5 else ""
    raise ValueError(f"{name} must be finite: {shown}{more}")


@dataclass(frozen=True)
class Transition:
    """What one step earned, per env (what it did is in the new state)."""

    earned: Array
    """(8, N) the reward, then the weighted reward terms in the order of :data:`REWARD_TERMS`; each step
    makes a new one."""

    @property
    def reward(self) -> Array:
        """(N,) the sum of the terms (:func:`reward`)."""
        return self.earned[0]

    @property
    def terms(self) -> dict[str, Array]:
        """The reward terms by name, each ``(N,)``: rows of :attr:`earned`, which no state holds."""
        return {name: self.earned[j + 1] for j, name in enumerate(REWARD_TERMS)}


def transition(
    params: EnvParams, state: State, action: ArrayLike, name: str = "actions"
) -> tuple[State, Transition]:
    """Advance N arms by one control step of ``dt`` holding the normalised ``action`` ``(N, 2)``.

    Actions of norm above 1 are scaled to norm 1; a non-finite one raises
    ``ValueError`` naming its row (``name[row]``), and nothing changes. The
    end-effector moves on ``P + u t`` (the exact flow of system (1)); the
    step stops early at the first of: entering the target disk, reaching the
    singularity margin (both solved exactly on the segment), or the first
    contact of either link with an obstacle (exact continuous collision
    detection, :mod:`arm_nav_env.collision`). The reward (:func:`reward`)
    and the episode metrics advance with it. One compiled kernel does all of
    it, row by row; batches of :data:`PARALLEL_MIN_ROWS` or more use numba's
    threads (``numba.set_num_threads`` or ``NUMBA_NUM_THREADS`` sets how many).
    """
    actions = _checked_actions(action, state.num_envs, name)
    kernel = _transition_parallel if _use_threads(state.num_envs) else _transition_serial
    finite, arm, earned = kernel(params.constants, state.batch.table, state.arm, actions)
    if not finite:
        _refuse_non_finite(actions, name)
    return State(state.scenarios, state.batch, arm), Transition(earned)


def step(
    params: EnvParams, state: State, action: ArrayLike, name: str = "actions"
) -> tuple[State, Transition, NDArray[np.float32], Array]:
    """:func:`transition`, then the new state's :func:`observation` and :func:`info_measurements`, in one pass.

    One kernel runs over the rows once (the vector env's step); the results
    equal those of the separate functions.
    """
    actions = _checked_actions(action, state.num_envs, name)
    kernel = _step_parallel if _use_threads(state.num_envs) else _step_serial
    finite, arm, earned, obs, measured = kernel(
        params.constants, state.batch.table, state.arm, actions, params.observation_size
    )
    if not finite:
        _refuse_non_finite(actions, name)
    return State(state.scenarios, state.batch, arm), Transition(earned), obs, measured


def reward(
    params: EnvParams,
    action_norm_squared: ArrayLike,
    previous_distance: ArrayLike,
    distance: ArrayLike,
    clearance: ArrayLike,
    reached: ArrayLike,
    collided: ArrayLike,
    singular: ArrayLike,
) -> tuple[Array, dict[str, Array]]:
    """``(reward, terms)`` of N steps from their outcomes: the weighted terms by name, each ``(N,)``, and their sum.

    ``clearance`` and ``distance`` are measured at the step's end;
    ``action_norm_squared`` is ``|a|²`` of the clipped normalised action.
    :func:`transition` computes the reward with the same compiled function.
    """
    numbers = (action_norm_squared, previous_distance, distance, clearance)
    arrays = np.broadcast_arrays(
        *(np.atleast_1d(np.asarray(v, dtype=np.float64)) for v in numbers),
        *(np.atleast_1d(np.asarray(v, dtype=np.bool_)) for v in (reached, collided, singular)),
    )
    earned = _reward_rows(params.constants, *(np.ascontiguousarray(v) for v in arrays))
    step = Transition(earned)
    return step.reward.copy(), step.terms


def terminal(params: EnvParams, state: State) -> NDArray[np.bool_]:
    """Whether each episode has ended in success, collision or singularity."""
    return state.arm[:, OUTCOME] != 0


def truncated(params: EnvParams, state: State) -> NDArray[np.bool_]:
    """Whether each episode has reached ``max_episode_steps``."""
    if params.max_episode_steps is None:
        return np.zeros(state.num_envs, dtype=bool)
    return state.arm[:, STEPS] >= params.max_episode_steps


def info_measurements(params: EnvParams, state: State) -> Array:
    """The float entries of :func:`info`, rows in the order of :data:`INFO_MEASUREMENTS`: ``(11, N)``."""
    kernel = _info_rows_parallel if _use_threads(state.num_envs) else _info_rows
    return kernel(params.constants, state.arm)


def info(params: EnvParams, state: State, measured: Array | None = None) -> dict[str, np.ndarray]:
    """The per-env measurements reported in ``info``, each a fresh ``(N,)`` array the caller may keep or change.

    The ``episode_*`` entries are the episode's metrics so far (the one
    accumulator every episode runner reads). ``measured``: the state's
    :func:`info_measurements` if already at hand (from :func:`step`).
    """
    outcome = state.outcome
    values: dict[str, np.ndarray] = {
        "is_success": outcome == SUCCESS,
        # A numeric code, not an object array of names that is all None while nothing has ended
        # (TorchRL and Gymnasium's vector wrappers turn info into arrays).
        "termination_code": outcome,
        "episode_steps": state.steps,
    }
    if measured is None:
        measured = info_measurements(params, state)
    values.update(zip(INFO_MEASUREMENTS, measured, strict=True))
    return values


def info_row(params: EnvParams, state: State, row: int = 0) -> dict[str, Any]:
    """Row ``row`` of :func:`info` as Python scalars (what a single env returns)."""
    return _info_scalars(
        state, row, _info_row(params.constants, state.arm, row, _sin_theta2(params.constants, state.arm, row))
    )


def _info_scalars(state: State, row: int, measured: tuple[float, ...]) -> dict[str, Any]:
    """The info of ``state``'s row ``row`` as Python scalars, given its :data:`INFO_MEASUREMENTS`."""
    outcome = int(state.arm[row, OUTCOME])
    values: dict[str, Any] = {"is_success": outcome == SUCCESS, "termination_code": outcome}
    if outcome:  # the name only where there is one: a vectorised info never holds an all-None array
        values["termination_reason"] = TERMINATION_REASONS[outcome]
    values["episode_steps"] = int(state.arm[row, STEPS])
    values.update(zip(INFO_MEASUREMENTS, measured, strict=True))
    return values


def observation(params: EnvParams, state: State) -> NDArray[np.float32]:
    """The observations ``(N, observation_size)`` float32 of ``state`` (layout in :mod:`arm_nav_env.observation`)."""
    kernel = _observation_parallel if _use_threads(state.num_envs) else _observation_serial
    return kernel(params.constants, state.batch.table, state.arm, params.observation_size)


@njit(cache=True)
def _observe_row(constants, table, arm, size, i):  # type: ignore[no-untyped-def]
    obs = np.empty((1, size), dtype=np.float32)
    _, _, cos1, sin1, cos2, sin2 = pose_scalar(arm[i, X], arm[i, Y], constants[L1], constants[L2], math.nan)
    _observation_fill(constants, table, arm, i, obs, 0, cos1, sin1, cos2, sin2)  # the pose's trig once
    return obs[0], _info_row(constants, arm, i, sin2)


def observe_row(params: EnvParams, state: State, row: int = 0) -> tuple[NDArray[np.float32], dict[str, Any]]:
    """Row ``row`` of :func:`observation` and of :func:`info` (as Python scalars), in one kernel call."""
    obs, measured = _observe_row(params.constants, state.batch.table, state.arm, params.observation_size, row)
    return obs, _info_scalars(state, row, measured)
