"""The planner's joint stage: prove a scenario unsolvable, or find the narrow path the plane grid missed.

:func:`decide` first tries the proof of :mod:`arm_nav_baselines.proof` (a quadtree
outer approximation of the free joint space). Where that fails, the channel
search of :mod:`arm_nav_baselines.channel` refines a quadtree along the cheapest
chain of cells. Where that finds nothing, it searches for a path on a uniform
joint grid, coarse to fine: each level halves the cells and looks only inside the
children of the coarser level's component of unblocked cells (which holds every
motion from the start, so this search can prove too).

A cell is **clear for the path** when every pose in it keeps ``margin`` (the
centre's clearance exceeds ``margin`` plus the cell's bound, :mod:`~arm_nav_baselines.proof`) inside the
end annulus. At each level an A* search over the component's clear cells, from
cells that a checked segment joins to the start, to a cell whose end-effector
lies in the target disk, gives a chain of end-effector points. Each segment
between them must then pass the exact sweep check
(:func:`arm_nav_env.collision.sweep_is_clear_scalar`), as every plane path does,
and is string-pulled with the same check. So a path found here is verified
exactly like the plane planner's; the cells only guide the search.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from numpy.typing import NDArray

from arm_nav_baselines.channel import SPLIT_WEIGHTS, find_channel
from arm_nav_baselines.proof import (
    BASE_CELLS,
    BLOCKED,
    NEIGHBOURS,
    cell_clearances,
    cell_state,
    children_of,
    joint_range,
    prove_unsolvable,
    usable_cell,
)
from arm_nav_env.collision import sweep_is_clear_scalar
from arm_nav_env.geometry import norm_scalar
from arm_nav_env.kinematics import pose_scalar
from arm_nav_env.scenario import Scenario

Array = NDArray[np.float64]
Keys = NDArray[np.int64]

LEVELS = 8
"""Levels of halving of the path search, the coarsest included: the floor is 8192 × 4096 cells."""
MAX_COMPONENT = 4_000_000
"""Cells of a component past which the search stops refining (undecided): memory and time stay bounded."""
PULL_WINDOW = 256
"""String pulling looks this many vertices ahead of each kept one."""
START_REACH = 2
"""The start joins clear cells within this many cells of its own (by checked segments)."""


SOLVABLE, UNSOLVABLE, UNDECIDED = "solvable", "unsolvable", "undecided"
VERDICTS = (SOLVABLE, UNSOLVABLE, UNDECIDED)
"""A plan's verdict: a verified path; proved that none exists; neither at the floor."""


@dataclass(frozen=True)
class Decision:
    """The outcome of :func:`decide` for one scenario."""

    verdict: str
    """One of :data:`VERDICTS`."""
    path: Array = field(repr=False)
    """End-effector vertices ``(K, 2)`` of a verified path into the target disk; ``(0, 2)`` without one."""
    cells: tuple[int, int]
    """Cells along θ1 and θ2 at the last level searched."""
    component: int
    """Cells of the start's component at that level of the path search (0 where the quadtree proved)."""
    bound: float
    """The link-2 displacement bound of a cell at that level, m: how close to contact a wall may be and
    still count."""


@njit(cache=True)
def _flood(
    candidates: Keys, n1: int, n2: int, low2: float, start_key: int, obstacles: Array, l1: float, l2: float,
    target_x: float, target_y: float, target_radius: float,
) -> tuple[Keys, bool]:  # fmt: skip
    """The start's component among ``candidates`` (sorted keys ``i · n2 + j``) and whether it may reach the
    target. A start that is not a candidate, or lies in a blocked cell, proves nothing: ``(empty, True)``."""
    width1, width2 = 2.0 * math.pi / n1, (math.pi - 2.0 * low2) / n2
    half1, half2 = 0.5 * width1, 0.5 * width2
    state = np.zeros(len(candidates), dtype=np.int8)  # 0 unseen, 1 in the component, 2 blocked
    at = np.searchsorted(candidates, start_key)
    if at == len(candidates) or candidates[at] != start_key:
        return np.empty(0, dtype=np.int64), True
    kind, reached = cell_state(
        (start_key // n2 + 0.5) * width1, low2 + (start_key % n2 + 0.5) * width2, half1, half2, obstacles,
        l1, l2, target_x, target_y, target_radius,
    )  # fmt: skip
    if kind == BLOCKED:
        return np.empty(0, dtype=np.int64), True
    state[at] = 1
    stack = [at]
    while stack:
        key = candidates[stack.pop()]
        i, j = key // n2, key % n2
        for n in range(8):
            a, b = (i + NEIGHBOURS[n, 0]) % n1, j + NEIGHBOURS[n, 1]
            if b < 0 or b >= n2:
                continue
            other = a * n2 + b
            at = np.searchsorted(candidates, other)
            if at == len(candidates) or candidates[at] != other or state[at] != 0:
                continue
            kind, reaches = cell_state(
                (a + 0.5) * width1, low2 + (b + 0.5) * width2, half1, half2, obstacles, l1, l2,
                target_x, target_y, target_radius,
            )  # fmt: skip
            if kind == BLOCKED:
                state[at] = 2
                continue
            state[at] = 1
            reached = reached or reaches
            stack.append(at)
    return candidates[state == 1], reached


@njit(cache=True)
def _segment_clear(
    ax: float, ay: float, bx: float, by: float, table: Array, margin: float, r_low: float, r_high: float,
    l1: float, l2: float,
) -> bool:  # fmt: skip
    return sweep_is_clear_scalar(
        ax, ay, bx - ax, by - ay, 1.0, table, 0, 0, table.shape[1] // 3, margin, r_low, r_high, l1, l2
    )


@njit(cache=True)
def _clear_chain(
    component: Keys, n1: int, n2: int, low2: float, start_x: float, start_y: float, start_key: int,
    target_x: float, target_y: float, target_radius: float, obstacles: Array, table: Array, margin: float,
    clear_low2: float, clear_high2: float, end_low: float, end_high: float, l1: float, l2: float,
) -> Array:  # fmt: skip
    """End-effector points from the start through clear cells of ``component`` into the target disk
    (A* on end-effector length); ``(0, 2)`` if none."""
    width1, width2 = 2.0 * math.pi / n1, (math.pi - 2.0 * low2) / n2
    half1, half2 = 0.5 * width1, 0.5 * width2
    size = len(component)
    state = np.zeros(size, dtype=np.int8)  # 0 unseen, 1 clear, 2 not clear
    points = np.empty((size, 2))
    cost, parent = np.full(size, np.inf), np.full(size, -1, dtype=np.int64)
    done = np.zeros(size, dtype=np.bool_)
    heap = [(0.0, np.int64(0))]
    heap.pop()
    i0, j0 = start_key // n2, start_key % n2
    for di in range(-START_REACH, START_REACH + 1):
        for dj in range(-START_REACH, START_REACH + 1):
            a, b = (i0 + di) % n1, j0 + dj
            if b < 0 or b >= n2:
                continue
            at = _index(component, a * n2 + b)
            if at < 0 or not _is_clear(at, a, b, state, points, low2, width1, width2, half1, half2, obstacles,
                                         margin, clear_low2, clear_high2, l1, l2):  # fmt: skip
                continue
            x, y = points[at, 0], points[at, 1]
            if _segment_clear(start_x, start_y, x, y, table, margin, end_low, end_high, l1, l2):
                cost[at] = norm_scalar(x - start_x, y - start_y)
                guess = max(norm_scalar(x - target_x, y - target_y) - target_radius, 0.0)
                heapq.heappush(heap, (cost[at] + guess, np.int64(at)))
    goal = -1
    while heap:
        _, at = heapq.heappop(heap)
        if done[at]:
            continue
        done[at] = True
        x, y = points[at, 0], points[at, 1]
        if norm_scalar(x - target_x, y - target_y) < target_radius:
            goal = at
            break
        key = component[at]
        i, j = key // n2, key % n2
        for n in range(8):
            a, b = (i + NEIGHBOURS[n, 0]) % n1, j + NEIGHBOURS[n, 1]
            if b < 0 or b >= n2:
                continue
            other = _index(component, a * n2 + b)
            if other < 0 or done[other]:
                continue
            if not _is_clear(other, a, b, state, points, low2, width1, width2, half1, half2, obstacles, margin,
                             clear_low2, clear_high2, l1, l2):  # fmt: skip
                continue
            through = cost[at] + norm_scalar(points[other, 0] - x, points[other, 1] - y)
            if through < cost[other]:
                cost[other], parent[other] = through, at
                guess = max(
                    norm_scalar(points[other, 0] - target_x, points[other, 1] - target_y) - target_radius, 0.0
                )
                heapq.heappush(heap, (through + guess, np.int64(other)))
    if goal < 0:
        return np.empty((0, 2))
    count, node = 0, goal
    while node >= 0:
        count, node = count + 1, parent[node]
    chain = np.empty((count + 1, 2))
    chain[0, 0], chain[0, 1] = start_x, start_y
    node = goal
    for k in range(count, 0, -1):
        chain[k, 0], chain[k, 1] = points[node, 0], points[node, 1]
        node = parent[node]
    return chain


@njit(cache=True)
def _index(keys: Keys, key: int) -> int:
    at = np.searchsorted(keys, key)
    return at if at < len(keys) and keys[at] == key else -1


@njit(cache=True)
def _is_clear(
    at: int, a: int, b: int, state: NDArray[np.int8], points: Array, low2: float, width1: float, width2: float,
    half1: float, half2: float, obstacles: Array, margin: float, clear_low2: float, clear_high2: float,
    l1: float, l2: float,
) -> bool:  # fmt: skip
    """Whether cell ``at`` (θ1 index ``a``, θ2 index ``b``) is clear, measured once; its end-effector goes to
    ``points[at]``."""
    if state[at] == 0:
        theta2 = low2 + (b + 0.5) * width2
        x, y, _, least, _ = cell_clearances((a + 0.5) * width1, theta2, half1, half2, obstacles, l1, l2)
        points[at, 0], points[at, 1] = x, y
        state[at] = 1 if usable_cell(theta2, half2, least, margin, clear_low2, clear_high2) else 2
    return state[at] == 1


@njit(cache=True)
def _pulled(
    chain: Array, target_x: float, target_y: float, table: Array, margin: float, end_low: float,
    end_high: float, l1: float, l2: float,
) -> Array:  # fmt: skip
    """``chain`` string-pulled with exactly checked segments, ending at the target's centre where one reaches
    it; ``(0, 2)`` if a segment of the chain itself fails the check."""
    last = len(chain) - 1
    kept = np.empty(len(chain) + 1, dtype=np.int64)
    kept[0], size, anchor = 0, 1, 0
    while anchor < last:
        reach_to = -1
        for later in range(min(last, anchor + PULL_WINDOW), anchor, -1):
            ax, ay, bx, by = chain[anchor, 0], chain[anchor, 1], chain[later, 0], chain[later, 1]
            if _segment_clear(ax, ay, bx, by, table, margin, end_low, end_high, l1, l2):
                reach_to = later
                break
        if reach_to < 0:
            return np.empty((0, 2))
        kept[size] = reach_to
        size += 1
        anchor = reach_to
    ends_at_target = _segment_clear(
        chain[last, 0], chain[last, 1], target_x, target_y, table, margin, end_low, end_high, l1, l2
    )
    path = np.empty((size + ends_at_target, 2))
    for k in range(size):
        path[k, 0], path[k, 1] = chain[kept[k], 0], chain[kept[k], 1]
    if ends_at_target:
        path[size, 0], path[size, 1] = target_x, target_y
    return path


def theta2_at_radius(radius: float, l1: float, l2: float) -> float:
    """θ2 on the paper's branch where ``|P| = radius`` (``|P|² = l1² + l2² − 2 l1 l2 cos θ2``)."""
    return math.acos(min(max((l1 * l1 + l2 * l2 - radius * radius) / (2.0 * l1 * l2), -1.0), 1.0))


def decide(
    scenario: Scenario, l1: float, l2: float, singularity_margin: float, margin: float,
    end_radii: tuple[float, float], *, levels: int = LEVELS,
) -> Decision:  # fmt: skip
    """Prove ``scenario`` unsolvable, or find a verified path keeping ``margin`` inside ``end_radii``, coarse to
    fine (see the module); undecided at the floor (``levels`` halvings of
    :data:`~arm_nav_baselines.proof.BASE_CELLS`) or past :data:`MAX_COMPONENT` cells."""
    proved, proof_levels = prove_unsolvable(scenario, l1, l2, singularity_margin)
    if proved:
        n1, n2 = BASE_CELLS[0] << (proof_levels - 1), BASE_CELLS[1] << (proof_levels - 1)
        return Decision(
            UNSOLVABLE, np.empty((0, 2)), (n1, n2), 0, _cell_bound(n1, n2, l1, l2, singularity_margin)
        )
    obstacles = np.array(scenario.obstacles, dtype=np.float64).reshape(-1, 3)
    table = obstacles.reshape(1, -1).copy()
    low2, _ = joint_range(l2, singularity_margin)
    clear_low2, clear_high2 = (theta2_at_radius(r, l1, l2) for r in end_radii)
    start_x, start_y = float(scenario.start[0]), float(scenario.start[1])
    theta1, theta2, *_ = pose_scalar(start_x, start_y, l1, l2, math.nan)
    theta1 %= 2.0 * math.pi
    target = (float(scenario.target[0]), float(scenario.target[1]), float(scenario.target_radius))
    # Refined only along the cheapest channel, the quadtree finds passages far narrower than uniform cells.
    for split_weight in SPLIT_WEIGHTS:
        chain, chain_level = find_channel(
            scenario, l1, l2, singularity_margin, margin, (clear_low2, clear_high2), split_weight=split_weight
        )
        if len(chain):
            path = _pulled(chain, target[0], target[1], table, margin, *end_radii, l1, l2)
            if len(path):
                n1, n2 = BASE_CELLS[0] << chain_level, BASE_CELLS[1] << chain_level
                return Decision(SOLVABLE, path, (n1, n2), 0, _cell_bound(n1, n2, l1, l2, singularity_margin))
    n1, n2 = BASE_CELLS
    candidates = np.arange(n1 * n2, dtype=np.int64)
    component = candidates[:0]
    verdict, path = UNDECIDED, np.empty((0, 2))
    for level in range(levels):
        if level:
            if 4 * len(component) > MAX_COMPONENT:
                break
            candidates, n1, n2 = children_of(component, n2), 2 * n1, 2 * n2
        i = min(int(theta1 / (2.0 * math.pi / n1)), n1 - 1)
        j = min(max(int((theta2 - low2) / ((math.pi - 2.0 * low2) / n2)), 0), n2 - 1)
        component, reached = _flood(candidates, n1, n2, low2, i * n2 + j, obstacles, l1, l2, *target)
        if not reached:
            verdict = UNSOLVABLE
            break
        if len(component) == 0:
            break
        chain = _clear_chain(
            component, n1, n2, low2, start_x, start_y, i * n2 + j, *target, obstacles, table, margin,
            clear_low2, clear_high2, *end_radii, l1, l2,
        )  # fmt: skip
        if len(chain):
            path = _pulled(chain, target[0], target[1], table, margin, *end_radii, l1, l2)
            if len(path):
                verdict = SOLVABLE
                break
    return Decision(verdict, path, (n1, n2), len(component), _cell_bound(n1, n2, l1, l2, singularity_margin))


def _cell_bound(n1: int, n2: int, l1: float, l2: float, singularity_margin: float) -> float:
    """How far (m) a link-2 point may move within a cell of a level of ``n1 × n2`` cells."""
    low2, _ = joint_range(l2, singularity_margin)
    return (l1 + l2) * math.pi / n1 + l2 * 0.5 * (math.pi - 2.0 * low2) / n2
