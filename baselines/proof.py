"""The unsolvability proof: an outer approximation of the free joint space, refined as a quadtree.

The arm's configuration is ``(θ1, θ2)`` with θ1 periodic and, on the paper's
branch, θ2 inside ``[asin(m / l2), π − asin(m / l2)]`` (``R0 = l2 sin θ2`` stays
above the singularity margin ``m`` until the episode ends). Every motion of an
episode is a continuous curve there. When θ1 moves by at most ``a`` and θ2 by at
most ``b``, no point of link 1 moves more than ``l1 a`` and no point of link 2
more than ``(l1 + l2) a + l2 b`` (a link-2 point is ``l1 e(θ1) − s e(θ1 + θ2)``,
``s ≤ l2``, and a unit vector turned by an angle moves at most that angle); a
link's clearance to a disk moves no more than its points do. So a cell is

- **blocked** when some link's clearance at its centre is below minus its bound:
  every pose in it collides;
- **clear** when every link's clearance at its centre exceeds its bound: every
  pose in it is free, and so are its sub-cells, which are never split;
- **mixed** otherwise, and split into four at the next level (as is a clear
  cell that may hold an end-effector in the target disk, to tell whether it does).

At each level the unblocked leaves (clear ones of any level, mixed ones of this
level) are joined by 8-connectivity: a curve leaves a cell through an edge or a
corner. Each leaf looks up the leaves at its own or a coarser level that touch
it, so every touching pair is found by its finer member, and a union-find gives
the start's set. If no leaf of that set can hold an end-effector inside the
target disk (the end-effector's bound), no episode can succeed. Only the mixed
leaves of the start's set are split, so the work grows with the boundary of the
free space, not its area.

The bound is uniform in the joint angles, with no ``1 / sin θ2`` blow-up near the
singularity, which is why the proof lives in joint space while the planner
searches the end-effector plane.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from arm_nav_env.geometry import link_gaps_scalar, norm_scalar
from arm_nav_env.kinematics import pose_scalar
from arm_nav_env.scenario import Scenario

Array = NDArray[np.float64]
Keys = NDArray[np.int64]

PROOF_SLACK = 1.0e-9
"""How far (m) beyond the bound a clearance must be before a cell counts as blocked, clear or away from the
target: more than the round-off of measuring it at the cell's centre."""
BASE_CELLS = (64, 32)
"""Cells along θ1 and θ2 at the coarsest level."""
PROOF_LEVELS = 13
"""Levels of halving, the coarsest included: the finest cells are 1/4096 of the coarsest (a link-2 bound of
about 0.2 mm for the default arm)."""
MAX_MIXED = 1_000_000
"""Mixed cells past which the proof stops refining (undecided): memory and time stay bounded."""
BLOCKED, CLEAR, MIXED = 0, 1, 2

NEIGHBOURS = np.array([(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)], dtype=np.int64)


def joint_range(l2: float, singularity_margin: float) -> tuple[float, float]:
    """θ2's range ``[asin(m / l2), π − asin(m / l2)]`` on the paper's branch, where ``R0 ≥ m``."""
    low = math.asin(singularity_margin / l2)
    return low, math.pi - low


@njit(cache=True)
def cell_clearances(
    theta1: float, theta2: float, half1: float, half2: float, obstacles: Array, l1: float, l2: float
) -> tuple[float, float, float, float, float]:  # fmt: skip
    """``(x, y, most, least, end-effector bound)`` of the cell centred at ``(θ1, θ2)`` with half-widths
    ``half1, half2``: its centre's end-effector, and bounds on the arm's clearance (the least over links and
    obstacles) at every pose of the cell, ``least ≤ clearance ≤ most``; the end-effector stays within the
    bound of the centre's."""
    elbow_x, elbow_y = l1 * math.cos(theta1), l1 * math.sin(theta1)
    x, y = elbow_x - l2 * math.cos(theta1 + theta2), elbow_y - l2 * math.sin(theta1 + theta2)
    move1 = l1 * half1
    move2 = (l1 + l2) * half1 + l2 * half2
    most, least = math.inf, math.inf
    for k in range(len(obstacles)):
        link1, link2, _, _ = link_gaps_scalar(
            elbow_x, elbow_y, x, y, obstacles[k, 0], obstacles[k, 1], obstacles[k, 2], l1, l2
        )
        most = min(most, link1 + move1, link2 + move2)
        least = min(least, link1 - move1, link2 - move2)
    return x, y, most, least, move2


@njit(cache=True)
def cell_state(
    theta1: float, theta2: float, half1: float, half2: float, obstacles: Array, l1: float, l2: float,
    target_x: float, target_y: float, target_radius: float,
) -> tuple[int, bool]:  # fmt: skip
    """``(BLOCKED | CLEAR | MIXED, may reach the target)`` of the cell centred at ``(θ1, θ2)`` with half-widths
    ``half1, half2``."""
    state, reaches, _ = _cell_facts(
        theta1, theta2, half1, half2, obstacles, l1, l2, target_x, target_y, target_radius
    )
    return state, reaches


@njit(cache=True)
def _cell_facts(
    theta1: float, theta2: float, half1: float, half2: float, obstacles: Array, l1: float, l2: float,
    target_x: float, target_y: float, target_radius: float,
) -> tuple[int, bool, float]:  # fmt: skip
    """:func:`cell_state` and the least clearance of any pose of the cell."""
    x, y, most, least, move = cell_clearances(theta1, theta2, half1, half2, obstacles, l1, l2)
    if most < -PROOF_SLACK:
        return BLOCKED, False, least
    reaches = norm_scalar(x - target_x, y - target_y) <= target_radius + move + PROOF_SLACK
    return (CLEAR if least > PROOF_SLACK else MIXED), reaches, least


@njit(cache=True)
def _classify(
    keys: Keys, n1: int, n2: int, low2: float, obstacles: Array, l1: float, l2: float, target_x: float,
    target_y: float, target_radius: float, margin: float, band_low2: float, band_high2: float,
) -> tuple[NDArray[np.int8], NDArray[np.bool_], NDArray[np.bool_]]:  # fmt: skip
    """:func:`cell_state` of each key ``i · n2 + j`` at a level of ``n1 × n2`` cells, and whether the cell is
    :func:`usable_cell`."""
    width1, width2 = 2.0 * math.pi / n1, (math.pi - 2.0 * low2) / n2
    count = len(keys)
    states, reach = np.empty(count, dtype=np.int8), np.empty(count, dtype=np.bool_)
    usable = np.empty(count, dtype=np.bool_)
    for k in range(count):
        i, j = keys[k] // n2, keys[k] % n2
        theta2 = low2 + (j + 0.5) * width2
        states[k], reach[k], least = _cell_facts(
            (i + 0.5) * width1, theta2, 0.5 * width1, 0.5 * width2, obstacles, l1, l2, target_x, target_y,
            target_radius,
        )  # fmt: skip
        usable[k] = usable_cell(theta2, 0.5 * width2, least, margin, band_low2, band_high2)
    return states, reach, usable


@njit(cache=True)
def usable_cell(
    theta2: float, half2: float, least: float, margin: float, band_low2: float, band_high2: float
) -> bool:
    """Whether a path may use a cell centred at ``theta2`` (half-width ``half2``) whose least clearance is
    ``least``: it lies inside the θ2 band ``[band_low2, band_high2]`` and every pose keeps ``margin``."""
    return theta2 - half2 > band_low2 and theta2 + half2 < band_high2 and least > margin + PROOF_SLACK


@njit(cache=True)
def _find(parent: Keys, node: int) -> int:
    root = node
    while parent[root] != root:
        root = parent[root]
    while parent[node] != root:  # path compression
        parent[node], node = root, parent[node]
    return root


@njit(cache=True)
def _leaf(leaves: Keys, first: Keys, levels: int, level: int, i: int, j: int, base1: int, base2: int) -> int:
    """Index in ``leaves`` of the leaf at ``level`` or coarser holding cell ``(i, j)`` of ``level``; -1 if none
    (blocked, or held by finer leaves). Level ``l``'s sorted keys are ``leaves[first[l]:first[l + 1]]``."""
    for coarser in range(level, -1, -1):
        shift = level - coarser
        key = (i >> shift) * (base2 << coarser) + (j >> shift)
        lo, hi = first[coarser], first[coarser + 1]
        if lo == hi:
            continue
        at = lo + np.searchsorted(leaves[lo:hi], key)
        if at < hi and leaves[at] == key:
            return at
    return -1


@njit(cache=True)
def touching(
    leaves: Keys, first: Keys, leaf_level: NDArray[np.int64], node: int, base1: int, base2: int, out: Keys
) -> None:
    """``out[n]``: the leaf of ``node``'s own level or coarser across its ``n``-th side or corner
    (:data:`NEIGHBOURS`), or -1 (none: blocked, beyond θ2's range, or held by finer leaves, which find
    ``node`` from their side)."""
    own = leaf_level[node]
    n1, n2 = base1 << own, base2 << own
    i, j = leaves[node] // n2, leaves[node] % n2
    for n in range(8):
        b = j + NEIGHBOURS[n, 1]
        out[n] = (
            -1
            if b < 0 or b >= n2
            else _leaf(leaves, first, own, own, (i + NEIGHBOURS[n, 0]) % n1, b, base1, base2)
        )


@njit(cache=True)
def _start_set(
    leaves: Keys, first: Keys, leaf_level: NDArray[np.int64], level: int, base1: int, base2: int,
    start_i: int, start_j: int, allowed: NDArray[np.bool_],
) -> NDArray[np.bool_]:  # fmt: skip
    """Which ``allowed`` leaves are 8-connected, through allowed leaves, to the leaf holding the start's cell
    ``(start_i, start_j)`` of ``level`` (none if that leaf is not allowed)."""
    count = len(leaves)
    parent = np.arange(count, dtype=np.int64)
    around = np.empty(8, dtype=np.int64)
    for node in range(count):
        if not allowed[node]:
            continue
        touching(leaves, first, leaf_level, node, base1, base2, around)
        for other in around:
            if other >= 0 and allowed[other]:
                root_a, root_b = _find(parent, node), _find(parent, other)
                if root_a != root_b:
                    parent[root_a] = root_b
    start = _leaf(leaves, first, level, level, start_i, start_j, base1, base2)
    members = np.zeros(count, dtype=np.bool_)
    if start < 0 or not allowed[start]:
        return members
    root = _find(parent, start)
    for node in range(count):
        members[node] = _find(parent, node) == root
    return members


@njit(cache=True)
def _inside_target(
    keys: Keys, n1: int, n2: int, low2: float, obstacles: Array, l1: float, l2: float, target_x: float,
    target_y: float, target_radius: float,
) -> NDArray[np.bool_]:  # fmt: skip
    """Whether every pose of each cell puts the end-effector inside the target disk."""
    width1, width2 = 2.0 * math.pi / n1, (math.pi - 2.0 * low2) / n2
    inside = np.empty(len(keys), dtype=np.bool_)
    for k in range(len(keys)):
        i, j = keys[k] // n2, keys[k] % n2
        x, y, _, _, move = cell_clearances(
            (i + 0.5) * width1, low2 + (j + 0.5) * width2, 0.5 * width1, 0.5 * width2, obstacles, l1, l2
        )
        inside[k] = norm_scalar(x - target_x, y - target_y) + move < target_radius - PROOF_SLACK
    return inside


@njit(cache=True)
def children_of(keys: Keys, n2: int) -> Keys:
    """The four children of each cell at the next level (``2 n2`` cells along θ2), sorted."""
    children = np.empty(4 * len(keys), dtype=np.int64)
    for k in range(len(keys)):
        i, j = keys[k] // n2, keys[k] % n2
        for c in range(4):
            children[4 * k + c] = (2 * i + c // 2) * (2 * n2) + 2 * j + c % 2
    return np.sort(children)


def prove_unsolvable(
    scenario: Scenario, l1: float, l2: float, singularity_margin: float, *, levels: int = PROOF_LEVELS
) -> tuple[bool, int]:
    """``(proved, levels used)``: whether no collision-free, non-singular motion takes ``scenario``'s start
    into its target disk (see the module). ``False`` is not a proof of the opposite; the search also stops
    early when a chain of clear cells joins the start's cell to one wholly inside the target disk."""
    obstacles = np.array(scenario.obstacles, dtype=np.float64).reshape(-1, 3)
    low2, _ = joint_range(l2, singularity_margin)
    theta1, theta2, *_ = pose_scalar(float(scenario.start[0]), float(scenario.start[1]), l1, l2, math.nan)
    theta1 %= 2.0 * math.pi
    target = (float(scenario.target[0]), float(scenario.target[1]), float(scenario.target_radius))
    base1, base2 = BASE_CELLS
    clear_keys: list[Keys] = []  # per level, the clear leaves still in the start's set
    clear_reach: list[NDArray[np.bool_]] = []
    mixed = np.arange(base1 * base2, dtype=np.int64)
    for level in range(levels):
        n1, n2 = base1 << level, base2 << level
        states, reach, _ = _classify(mixed, n1, n2, low2, obstacles, l1, l2, *target, 0.0, 0.0, math.pi)
        # Clear leaves stay whole, unless they may reach the target: those split, to be sure.
        settled = (states == CLEAR) & ~reach
        splits = (states == MIXED) | ((states == CLEAR) & reach)
        clear_keys.append(mixed[settled])
        clear_reach.append(reach[settled])
        mixed, mixed_reach, mixed_clear = mixed[splits], reach[splits], states[splits] == CLEAR
        # Leaves by level: each level's settled ones, and this level's splitting ones sorted in with its own.
        per_level = [*clear_keys[:-1], np.concatenate((clear_keys[-1], mixed))]
        order = np.argsort(per_level[-1], kind="stable")
        per_level[-1] = per_level[-1][order]
        leaves = np.concatenate(per_level)
        reach_all = np.concatenate([*clear_reach[:-1], np.concatenate((clear_reach[-1], mixed_reach))[order]])
        settled_here = np.ones(len(clear_keys[-1]), dtype=bool)
        is_mixed = np.concatenate(
            [np.zeros(len(k), dtype=bool) for k in per_level[:-1]] + [order >= len(clear_keys[-1])]
        )
        is_clear = np.concatenate(
            [np.ones(len(k), dtype=bool) for k in per_level[:-1]]
            + [np.concatenate((settled_here, mixed_clear))[order]]
        )
        first = np.concatenate(([0], np.cumsum([len(k) for k in per_level]))).astype(np.int64)
        leaf_level = np.repeat(np.arange(level + 1, dtype=np.int64), [len(k) for k in per_level])
        start_i = min(int(theta1 / (2.0 * math.pi / n1)), n1 - 1)
        start_j = min(max(int((theta2 - low2) / ((math.pi - 2.0 * low2) / n2)), 0), n2 - 1)
        everywhere = np.ones(len(leaves), dtype=bool)
        members = _start_set(leaves, first, leaf_level, level, base1, base2, start_i, start_j, everywhere)
        if not members.any():
            return False, level + 1  # the start's cell is blocked: round-off at a contact, prove nothing
        if not reach_all[members].any():
            return True, level + 1
        # A chain of clear cells from the start to one wholly inside the target: there is a way, stop.
        this_level = leaf_level == level
        inside = np.zeros(len(leaves), dtype=bool)
        candidates = np.flatnonzero(this_level & is_clear & reach_all & members)
        if len(candidates):
            inside[candidates] = _inside_target(leaves[candidates], n1, n2, low2, obstacles, l1, l2, *target)
            if inside.any():
                clear_chain = _start_set(
                    leaves, first, leaf_level, level, base1, base2, start_i, start_j, is_clear
                )
                if (clear_chain & inside).any():
                    return False, level + 1
        # Keep what the start reaches: its clear leaves stay, its mixed ones split.
        kept = members & ~is_mixed
        for coarser in range(level + 1):
            lo, hi = first[coarser], first[coarser + 1]
            keep = kept[lo:hi]
            clear_keys[coarser], clear_reach[coarser] = leaves[lo:hi][keep], reach_all[lo:hi][keep]
        mixed = leaves[members & is_mixed]
        if 4 * len(mixed) > MAX_MIXED or level == levels - 1:
            return False, level + 1
        mixed = children_of(mixed, n2)
    return False, levels
