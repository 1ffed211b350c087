"""The core's values: N scenarios as one table, N arms as one state array (columns in
:mod:`arm_nav_env.core.layout`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from arm_nav_env.core.layout import ARM, ARM_SLOT, OBSTACLE, TASK, TERMINATION_REASONS
from arm_nav_env.scenario import Scenario

Array = NDArray[np.float64]
_T = TASK.index
_ARM_INDEX = {name: index for index, name in enumerate(ARM.names)}


@dataclass(frozen=True)
class ScenarioBatch:
    """N scenarios as arrays, one row per env."""

    table: Array
    """(N, TASK.size + 3M): per row the :data:`~.layout.TASK` columns, then the :data:`~.layout.OBSTACLE`
    columns of each obstacle slot."""

    @classmethod
    def of(cls, scenarios: Sequence[Scenario], max_obstacles: int) -> ScenarioBatch:
        """Stack scenarios into arrays."""
        width = TASK.size + OBSTACLE.size * max_obstacles
        rows = []  # a list per row, converted once at the end: indexing the array per row cost more
        for scenario in scenarios:
            row = [0.0] * width
            (start_x, start_y), (target_x, target_y) = scenario.start, scenario.target
            row[_T.start_x], row[_T.start_y] = start_x, start_y
            row[_T.target_x], row[_T.target_y] = target_x, target_y
            gap_x, gap_y = target_x - start_x, target_y - start_y
            row[_T.start_distance] = math.sqrt(gap_x * gap_x + gap_y * gap_y)  # norm_scalar's arithmetic
            row[_T.target_radius] = scenario.target_radius
            row[_T.obstacle_count] = len(scenario.obstacles)
            column = TASK.size
            for obstacle in scenario.obstacles:
                row[column : column + OBSTACLE.size] = obstacle
                column += OBSTACLE.size
            rows.append(row)
        return cls(np.array(rows, dtype=np.float64).reshape(len(scenarios), width))

    @property
    def task(self) -> Array:
        """(N, TASK.size) the :data:`~.layout.TASK` columns."""
        return self.table[:, : TASK.size]

    @property
    def obstacles(self) -> Array:
        """(N, M, 3) ``(x, y, radius)`` of each slot; a scenario's obstacles fill its first slots, the rest are 0."""
        return self.table[:, TASK.size :].reshape(len(self.table), -1, OBSTACLE.size)

    @property
    def start(self) -> Array:
        """(N, 2) start positions."""
        return self.table[:, [_T.start_x, _T.start_y]]

    @property
    def target(self) -> Array:
        """(N, 2) target centres."""
        return self.table[:, [_T.target_x, _T.target_y]]

    @property
    def target_radius(self) -> Array:
        """(N,) target radii."""
        return self.table[:, _T.target_radius]

    @property
    def present(self) -> NDArray[np.bool_]:
        """(N, M) whether each slot holds an obstacle."""
        return np.arange(self.obstacles.shape[1]) < self.table[:, _T.obstacle_count, None]


@dataclass(frozen=True)
class State:
    """N arms, their scenarios, what is measured at their poses, and their episodes' metrics.

    A value: functions of the core return new states and never write into one.
    Per-arm numbers are the :data:`~.layout.ARM` columns of ``arm``, readable
    by name as read-only views (``state.x``, ``state.clearance``, ...);
    ``outcome`` and ``steps`` read as integer arrays.
    """

    scenarios: Sequence[Scenario]
    """Each row's scenario: a tuple, or a list that :func:`replace_rows` writes into ``in_place``."""
    batch: ScenarioBatch
    arm: Array
    """(N, ARM.size + 3M): the :data:`~.layout.ARM` columns, then :attr:`slots`."""

    @property
    def slots(self) -> Array:
        """(N, M, 3) per slot the :data:`~.layout.ARM_SLOT` columns: link 2's clearance ``R_l`` (+inf for
        empty slots) and ``X*_l − o_l``, from the centre to link 2's closest point (zero for empty slots)."""
        return self.arm[:, ARM.size :].reshape(len(self.arm), -1, ARM_SLOT.size)

    @property
    def num_envs(self) -> int:
        """N."""
        return len(self.arm)

    @property
    def outcome(self) -> NDArray[np.int8]:
        """(N,) outcome codes, indices into :data:`~.layout.TERMINATION_REASONS`."""
        return self.arm[:, ARM.index.outcome].astype(np.int8)

    @property
    def steps(self) -> NDArray[np.int64]:
        """(N,) steps taken this episode."""
        return self.arm[:, ARM.index.steps].astype(np.int64)

    def termination_reason(self, row: int) -> str | None:
        """How row ``row``'s episode ended, or ``None`` while it runs."""
        return TERMINATION_REASONS[int(self.arm[row, ARM.index.outcome])]

    def __getattr__(self, name: str) -> Array:
        # Named read-only views of the arm columns; only called for names that are not attributes.
        if name in _ARM_INDEX:
            view = self.arm[:, _ARM_INDEX[name]]
            view.flags.writeable = False
            return view
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")


def select_rows(state: State, rows: slice | NDArray[np.intp]) -> State:
    """A new state of ``rows`` of ``state``."""
    scenarios = state.scenarios[rows] if isinstance(rows, slice) else tuple(state.scenarios[i] for i in rows)
    return State(scenarios, ScenarioBatch(state.batch.table[rows].copy()), state.arm[rows].copy())


def replace_rows(state: State, rows: NDArray[np.intp], part: State, *, in_place: bool = False) -> State:
    """A new state: ``state`` with ``rows`` replaced by the rows of ``part``.

    With ``in_place`` the caller holds the only reference to ``state`` and to
    every earlier state sharing its scenario batch (as a vector env does), so
    their arrays and their list of scenarios are written into instead of copied
    (rebuilding a tuple of every row's scenario took a vector env of 4,096 about
    60 µs a step).
    """

    def merged(old: np.ndarray, new: np.ndarray) -> np.ndarray:
        out = old if in_place else old.copy()
        out[rows] = new
        return out

    written = state.scenarios if in_place and isinstance(state.scenarios, list) else list(state.scenarios)
    for row, scenario in zip(np.asarray(rows).tolist(), part.scenarios, strict=True):
        written[row] = scenario
    batch = ScenarioBatch(merged(state.batch.table, part.batch.table))
    return State(written if in_place else tuple(written), batch, merged(state.arm, part.arm))
