"""The one declaration of every packed layout: the kernels' numbers, state and scenario columns,
observation entries, reward terms and info entries.

Each layout is a :class:`Layout`: an ordered tuple of named, documented
entries. Everything else derives from it: the indices the compiled kernels
read (``ARM.x``, ``CONSTANT.weight_time``: a NamedTuple of ints that numba
freezes into constants), the observation space's bounds, the unpacking
helpers, the goal env's goal-dependent entries, and the tables of the env's
docstring and the docs. No offset is written by hand anywhere else.

Numba caches a kernel by its own file only: after changing a declaration
here, remove the kernels' cache (``__pycache__/*.nbi``, or the folder
``NUMBA_CACHE_DIR`` names) or touch ``kernels.py``.
"""

from __future__ import annotations

import re
from collections import namedtuple
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

from arm_nav_env.geometry import singularity_free_radii, singularity_sine_floor


@dataclass(frozen=True)
class Column:
    """One entry of a packed array: its name, meaning and unit."""

    name: str
    description: str
    unit: str = "-"


@dataclass(frozen=True)
class ObservationField(Column):
    """One observation entry, with bounds written in terms of ``L = l1 + l2``, ``l1`` and ``l2``."""

    low: str = "0"
    """Lower bound as written in the docs: a number or ``[-][k]L``, ``[-]l1``, ``[-]l2``."""
    high: str = "0"
    goal_dependent: bool = False
    """Whether the entry changes with the goal (the goal env leaves it out of ``observation``)."""

    def bounds(self, l1: float, l2: float) -> tuple[float, float]:
        """Numeric ``(low, high)`` for links ``l1``, ``l2``."""
        return _bound(self.low, l1, l2), _bound(self.high, l1, l2)


@dataclass(frozen=True)
class Constant(Column):
    """One number the kernels read, with how it is computed from the env's parameters."""

    value: Callable[[Any], float] = float
    """Its value for an ``EnvParams`` (or the filter's parameters)."""


@dataclass(frozen=True)
class RewardTerm(Column):
    """One reward term: its weight's default and the factor the weight multiplies."""

    default: float = 0.0
    factor: str = ""
    """The signed factor as written in the reward's formula, e.g. ``−[collided]``."""


EntryT = TypeVar("EntryT", bound=Column)


class Layout(Generic[EntryT]):
    """Named entries of a packed array, in order; ``index`` gives their positions by name."""

    def __init__(self, title: str, entries: tuple[EntryT, ...]) -> None:
        names = [entry.name for entry in entries]
        if len(set(names)) != len(names) or not all(name.isidentifier() for name in names):
            raise ValueError(f"{title}: entry names must be distinct identifiers, got {names}")
        self.title = title
        self.entries = entries
        self.names: tuple[str, ...] = tuple(names)
        self.size = len(entries)
        # A NamedTuple of ints: numba freezes a global one into constants, so ``arm[i, ARM.x]`` costs
        # what ``arm[i, 2]`` does.
        self.index: Any = namedtuple(_type_name(title), names)(*range(len(names)))

    def __iter__(self) -> Iterator[EntryT]:
        return iter(self.entries)

    def __len__(self) -> int:
        return self.size

    def __repr__(self) -> str:
        return f"Layout({self.title!r}, {list(self.names)})"


def _type_name(title: str) -> str:
    return "".join(word.capitalize() for word in re.split(r"\W+", title) if word) + "Index"


def _bound(text: str, l1: float, l2: float) -> float:
    match = re.fullmatch(r"(-?)(\d*)(L|l1|l2)?", text)
    if match is None:
        raise ValueError(f"bad bound {text!r}")
    sign, number, symbol = match.groups()
    if symbol is None:
        return float(text)
    scale = {"L": l1 + l2, "l1": l1, "l2": l2}[symbol] * (float(number) if number else 1.0)
    return -scale if sign else scale


# -- observation ----------------------------------------------------------------------

OBSTACLE_CENTRE_BOUND = 2.0
"""Obstacle centres lie within ``±2L`` (scenario validation keeps them there)."""
CLEARANCE_BOUND = 4.0
"""Clearances are clipped to ``4L``; an empty slot reports that."""

Field = ObservationField
OBSERVATION_HEAD = Layout(
    "observation head",
    (
        Field("cos_theta1", "cos θ1", low="-1", high="1"),
        Field("sin_theta1", "sin θ1", low="-1", high="1"),
        Field("cos_theta2", "cos θ2", low="-1", high="1"),
        Field("sin_theta2", "sin θ2", low="-1", high="1"),
        Field("end_effector_x", "end-effector x", "m", "-L", "L"),
        Field("end_effector_y", "end-effector y", "m", "-L", "L"),
        Field("to_target_x", "target x − end-effector x", "m", "-2L", "2L", goal_dependent=True),
        Field("to_target_y", "target y − end-effector y", "m", "-2L", "2L", goal_dependent=True),
        Field("distance", "distance to the target centre", "m", "0", "2L", goal_dependent=True),
        Field("target_direction_x", "unit direction to the target, x", "-", "-1", "1", goal_dependent=True),
        Field("target_direction_y", "unit direction to the target, y", "-", "-1", "1", goal_dependent=True),
        Field("singularity_distance", "R0 = l2 sin θ2, distance to the singular line", "m", "0", "l2"),
        Field("elbow_x", "elbow x", "m", "-l1", "l1"),
        Field("elbow_y", "elbow y", "m", "-l1", "l1"),
        Field("target_x", "target x (p1)", "m", "-L", "L", goal_dependent=True),
        Field("target_y", "target y (p2)", "m", "-L", "L", goal_dependent=True),
        Field("start_x", "start x, x(0)", "m", "-L", "L"),
        Field("start_y", "start y, y(0)", "m", "-L", "L"),
        Field("target_radius", "target radius r_T", "m", "0", "L"),
    ),
)
"""The entries before the obstacle slots: the arm's (changing every step), then the episode's task."""
OBSERVATION_SLOT = Layout(
    "observation slot",
    (
        Field("x", "obstacle k centre x", "m", "-2L", "2L"),
        Field("y", "obstacle k centre y", "m", "-2L", "2L"),
        Field("radius", "obstacle k radius", "m", "0", "L"),
        Field("present", "obstacle k present (1) or empty slot (0)", "-", "0", "1"),
        Field("clearance", "link-2 clearance R_k to obstacle k", "m", "-L", "4L"),
        Field("away_x", "x of X*_k − o_k, centre to link 2's nearest", "m", "-4L", "4L"),
        Field("away_y", "y of X*_k − o_k", "m", "-4L", "4L"),
    ),
)
"""The entries of obstacle slot k, repeated ``max_obstacles`` times after the head."""
TASK_START = OBSERVATION_HEAD.names.index("target_x")
"""Where the task's entries (fixed for an episode) start in the head."""
del Field


def observation_size(max_obstacles: int) -> int:
    """Length of the observation vector for ``max_obstacles`` slots."""
    return OBSERVATION_HEAD.size + OBSERVATION_SLOT.size * max_obstacles


def observation_bounds(
    l1: float, l2: float, max_obstacles: int
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Finite ``(low, high)`` bounds of every observation entry, float32, from the declaration."""
    entries = (*OBSERVATION_HEAD, *tuple(OBSERVATION_SLOT) * max_obstacles)
    low, high = zip(*(entry.bounds(l1, l2) for entry in entries), strict=True)
    return np.asarray(low, dtype=np.float32), np.asarray(high, dtype=np.float32)


# -- scenario table and state ------------------------------------------------------------

TASK = Layout(
    "task",
    (
        Column("start_x", "start x", "m"),
        Column("start_y", "start y", "m"),
        Column("target_x", "target centre x", "m"),
        Column("target_y", "target centre y", "m"),
        Column("target_radius", "target radius", "m"),
        Column("start_distance", "distance from the start to the target centre", "m"),
        Column("obstacle_count", "obstacles in the scenario (the first slots)"),
    ),
)
"""The columns of a scenario table's row before its obstacle slots."""
OBSTACLE = Layout(
    "obstacle", (Column("x", "centre x", "m"), Column("y", "centre y", "m"), Column("radius", "radius", "m"))
)
"""The columns of each obstacle slot of a scenario table's row (zeros for an empty slot)."""
ARM = Layout(
    "arm",
    (
        Column("theta1", "θ1", "rad"),
        Column("theta2", "θ2", "rad"),
        Column("x", "end-effector x", "m"),
        Column("y", "end-effector y", "m"),
        Column("distance", "distance to the target centre", "m"),
        Column("clearance", "smallest clearance over both links and all obstacles", "m"),
        Column("outcome", "0 while running, else the index in TERMINATION_REASONS"),
        Column("steps", "steps taken this episode"),
        Column("elapsed", "seconds since the episode started", "s"),
        Column("path_length", "the episode's end-effector path length", "m"),
        Column("min_clearance", "the episode's smallest clearance", "m"),
        Column("cost", "the episode's summed info['cost']"),
        Column("action_norm", "the episode's summed action norm"),
        Column("episode_return", "the episode's return"),
    ),
)
"""The columns of a state's row before its slots: the pose, what is measured there, the outcome and the
episode's metrics."""
ARM_SLOT = Layout(
    "arm slot",
    (
        Column("link2_clearance", "link 2's clearance R_l (+inf for an empty slot)", "m"),
        Column("away_x", "x of X*_l − o_l, from the centre to link 2's closest point (0 if empty)", "m"),
        Column("away_y", "y of X*_l − o_l", "m"),
    ),
)
"""The columns of each obstacle slot of a state's row."""

TERMINATION_REASONS: tuple[str | None, ...] = (None, "success", "collision", "singularity")
"""Outcome codes' names: ``ARM.outcome`` holds the index."""
SUCCESS, COLLISION, SINGULARITY = (TERMINATION_REASONS.index(name) for name in TERMINATION_REASONS[1:])

# -- rewards, the kernels' numbers and info ------------------------------------------------------

REWARD = Layout(
    "reward terms",
    (
        RewardTerm(
            "progress", "per metre of distance to the target gained in the step", "m", 1.0, "Δdistance"
        ),
        RewardTerm("success", "on entering the target disk", "-", 10.0, "[reached]"),
        RewardTerm("collision", "on the first contact of either link", "-", 50.0, "−[collided]"),
        RewardTerm("singularity", "on reaching the singularity margin", "-", 50.0, "−[singular]"),
        RewardTerm("time", "per step", "-", 0.01, "−1"),
        RewardTerm("control", "per unit of squared normalised action", "-", 0.001, "−|a|²"),
        RewardTerm(
            "proximity",
            "per step, scaled by how deep the arm is inside the safety margin",
            "-",
            1.0,
            "−max(0, 1 − clearance/safety_margin)",
        ),
    ),
)
"""The reward's terms: ``reward = Σ weight · factor``; each weighted term is reported in ``info``."""
REWARD_ROWS = Layout(
    "rewards", (Column("reward", "the step's reward, the sum of the terms"), *REWARD.entries)
)
"""The rows of a transition's ``rewards``: the reward, then each weighted term."""


def _safe_radius(which: int) -> Callable[[Any], float]:
    return lambda p: singularity_free_radii(p.l1, p.l2, p.singularity_margin)[which]


def _weight(name: str) -> Callable[[Any], float]:
    return lambda params: getattr(params.reward_weights, name)


_ARM_CONSTANTS = (
    Constant("l1", "length of link 1", "m", lambda p: p.l1),
    Constant("l2", "length of link 2", "m", lambda p: p.l2),
    Constant("dt", "control step", "s", lambda p: p.dt),
    Constant("v_max", "largest end-effector speed", "m/s", lambda p: p.v_max),
    Constant("r_low", "inner radius of the singularity-free annulus", "m", _safe_radius(0)),
    Constant("r_high", "outer radius of the singularity-free annulus", "m", _safe_radius(1)),
    Constant(
        "sin_floor",
        "|sin θ2| at the singularity margin",
        "-",
        lambda p: singularity_sine_floor(p.l2, p.singularity_margin),
    ),
)
"""The arm's and the step's numbers, which the env's and the filter's kernels both read."""
CONSTANT = Layout(
    "constant",
    (
        *_ARM_CONSTANTS,
        Constant("safety_margin", "clearance within which info['cost'] is 1", "m", lambda p: p.safety_margin),
        Constant(
            "clearance_cap",
            "largest clearance an observation reports",
            "m",
            lambda p: CLEARANCE_BOUND * p.reach,
        ),
        *(
            Constant(f"weight_{term.name}", f"weight of the {term.name} term", "-", _weight(term.name))
            for term in REWARD
        ),
    ),
)
"""The numbers the step kernels read, in one float64 array (``EnvParams.constants``)."""
FILTER_CONSTANT = Layout(
    "filter constant",
    (
        *_ARM_CONSTANTS,
        Constant("gamma", "the barrier's rate γ", "-", lambda p: p.gamma),
        Constant("margin", "clearance the filter keeps to every obstacle", "m", lambda p: p.margin),
        Constant(
            "singular_level", "R0 the filter keeps", "m", lambda p: p.singularity_margin + p.singularity_spare
        ),
    ),
)
"""The numbers the safety filter's kernels read (``FilterParams.constants``)."""

INFO = Layout(
    "info",
    (
        Column("distance", "distance from the end-effector to the target centre", "m"),
        Column("clearance", "smallest clearance over both links and all obstacles", "m"),
        Column("singularity_distance", "R0 = l2 |sin θ2|", "m"),
        Column("lyapunov", "½ distance², the paper's attractive function", "m²"),
        Column("cost", "1 within the safety margin of an obstacle, else 0"),
        Column("time", "seconds since the episode started", "s"),
        Column("episode_path_length", "the episode's end-effector path length so far", "m"),
        Column("episode_min_clearance", "the episode's smallest clearance so far", "m"),
        Column("episode_cost", "the episode's summed cost so far"),
        Column("episode_mean_action_norm", "the episode's mean action norm so far"),
        Column("episode_return", "the episode's return so far"),
    ),
)
"""The float entries of ``info``, in the order the info kernel writes them."""
