"""The narrow-passage search: a joint-space quadtree refined only along the cheapest channel.

Where the uniform cells of :mod:`~arm_nav_baselines.certificate` are too coarse for
a passage, this search (after Zhu and Latombe's hierarchical planning) keeps a
quadtree of unblocked leaves, cells of :mod:`~arm_nav_baselines.proof` at any
level. A leaf is **usable** when every pose in it keeps ``margin`` inside the θ2
band, and **splittable** otherwise. Each round, Dijkstra on end-effector length
(splittable leaves cost a factor of :data:`SPLIT_WEIGHTS` more) finds the cheapest
chain of 8-connected leaves from the start's leaf to one that may reach the
target, and splits the splittable leaves on it; blocked children are dropped,
and so are splittable leaves at the floor. A chain of usable leaves ending in
one wholly inside the target is the answer: only the channel's cells are
refined, so a passage a fraction of a millimetre wide costs a few hundred rounds,
not a grid of billions of cells.

The chain is a guide, not a path: its end-effector points go through the exact
sweep check and string pulling of the certificate like any other.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from arm_nav_baselines.proof import (
    BASE_CELLS,
    BLOCKED,
    _classify,
    _inside_target,
    _leaf,
    children_of,
    joint_range,
    touching,
)
from arm_nav_env.geometry import norm_scalar
from arm_nav_env.kinematics import forward_kinematics_scalar, pose_scalar
from arm_nav_env.scenario import Scenario

Array = NDArray[np.float64]
Keys = NDArray[np.int64]

CHANNEL_LEVELS = 15
"""Levels of halving, the coarsest included: the finest cells are 1/16384 of the coarsest (a link-2 bound
of about 50 µm for the default arm)."""
MAX_ROUNDS = 2_000
"""Rounds of refinement past which the search gives up."""
MAX_VISITS = 500_000
"""Leaves summed over the rounds past which the search gives up: each round's adjacency and Dijkstra visit
every leaf (a few µs each), so this bounds the time where refining floods a closed passage's rim, and the
memory (no round holds more leaves)."""
SPLIT_WEIGHTS = (2.0, 8.0)
"""How much more a step through a splittable leaf costs than one through a usable leaf, per search tried in
turn: the first finds the shortest channels; where it spends its budget in a corridor that may be closed
(scenario 7348 of unassumed's 10,000), the second prefers a detour that is already usable."""
CHAIN_STEP = 0.05
"""Longest piece (m, by the displacement bound) of a step of the chain: short enough that a straight
end-effector segment stays near the joint line it stands for."""
USABLE, SPLITTABLE = 1, 2


@njit(cache=True)
def _box(
    leaves: Keys, leaf_level: NDArray[np.int64], node: int, base1: int, base2: int, low2: float
) -> Array:
    """``[θ1 low, θ1 high, θ2 low, θ2 high]`` of leaf ``node``."""
    n1, n2 = base1 << leaf_level[node], base2 << leaf_level[node]
    width1, width2 = 2.0 * math.pi / n1, (math.pi - 2.0 * low2) / n2
    i, j = leaves[node] // n2, leaves[node] % n2
    return np.array([i * width1, (i + 1) * width1, low2 + j * width2, low2 + (j + 1) * width2])


@njit(cache=True)
def _portal(a: Array, b: Array) -> tuple[float, float]:
    """The middle of where touching boxes ``a`` and ``b`` meet (a side or a corner), θ1 near ``a``'s."""
    shift = 2.0 * math.pi * round((a[0] + a[1] - b[0] - b[1]) / (4.0 * math.pi))
    low1, high1 = max(a[0], b[0] + shift), min(a[1], b[1] + shift)
    return 0.5 * (low1 + high1), 0.5 * (max(a[2], b[2]) + min(a[3], b[3]))


@njit(cache=True)
def _centre(box: Array) -> tuple[float, float]:
    return 0.5 * (box[0] + box[1]), 0.5 * (box[2] + box[3])


@njit(cache=True)
def _adjacency(
    leaves: Keys, first: Keys, leaf_level: NDArray[np.int64], base1: int, base2: int
) -> tuple[Keys, Keys]:
    """CSR ``(offsets, neighbours)`` of the 8-connected leaves: each touching pair is found by its finer
    member (:func:`~arm_nav_baselines.proof._leaf` looks up its own level and coarser)."""
    count = len(leaves)
    degree = np.zeros(count + 1, dtype=np.int64)
    found = np.full(8 * count, -1, dtype=np.int64)
    around = np.empty(8, dtype=np.int64)
    for node in range(count):
        touching(leaves, first, leaf_level, node, base1, base2, around)
        for n in range(8):
            other = around[n]
            if other >= 0 and other != node:
                found[8 * node + n] = other
                degree[node + 1] += 1
                degree[other + 1] += 1
    offsets = np.cumsum(degree)
    fill = offsets[:-1].copy()
    neighbours = np.empty(offsets[-1], dtype=np.int64)
    for node in range(count):
        for n in range(8):
            other = found[8 * node + n]
            if other >= 0:
                neighbours[fill[node]], neighbours[fill[other]] = other, node
                fill[node] += 1
                fill[other] += 1
    return offsets, neighbours


@njit(cache=True)
def _cheapest(
    leaves: Keys, leaf_level: NDArray[np.int64], base1: int, base2: int, low2: float, offsets: Keys,
    neighbours: Keys, weight: Array, goal: NDArray[np.bool_], start: int, start_x: float, start_y: float,
    l1: float, l2: float,
) -> Keys:  # fmt: skip
    """Leaves from ``start`` to the nearest ``goal`` leaf (Dijkstra; a step runs centre, shared middle,
    centre, each half costing its leaf's ``weight`` per metre of end-effector); empty if none."""
    count = len(leaves)
    cost, parent = np.full(count, np.inf), np.full(count, -1, dtype=np.int64)
    done = np.zeros(count, dtype=np.bool_)
    cx, cy = forward_kinematics_scalar(*_centre(_box(leaves, leaf_level, start, base1, base2, low2)), l1, l2)
    cost[start] = weight[start] * norm_scalar(cx - start_x, cy - start_y)
    heap = [(cost[start], np.int64(start))]
    reached = -1
    while heap:
        _, node = heapq.heappop(heap)
        if done[node]:
            continue
        done[node] = True
        if goal[node]:
            reached = node
            break
        box = _box(leaves, leaf_level, node, base1, base2, low2)
        ax, ay = forward_kinematics_scalar(*_centre(box), l1, l2)
        for k in range(offsets[node], offsets[node + 1]):
            other = neighbours[k]
            if done[other]:
                continue
            near = _box(leaves, leaf_level, other, base1, base2, low2)
            px, py = forward_kinematics_scalar(*_portal(box, near), l1, l2)
            bx, by = forward_kinematics_scalar(*_centre(near), l1, l2)
            through = (
                cost[node]
                + weight[node] * norm_scalar(px - ax, py - ay)
                + weight[other] * norm_scalar(bx - px, by - py)
            )
            if through < cost[other]:
                cost[other], parent[other] = through, node
                heapq.heappush(heap, (through, other))
    if reached < 0:
        return np.empty(0, dtype=np.int64)
    size, node = 0, reached
    while node >= 0:
        size, node = size + 1, parent[node]
    nodes = np.empty(size, dtype=np.int64)
    node = reached
    for k in range(size - 1, -1, -1):
        nodes[k], node = node, parent[node]
    return nodes


@njit(cache=True)
def _chain(
    nodes: Keys, leaves: Keys, leaf_level: NDArray[np.int64], base1: int, base2: int, low2: float,
    start_theta1: float, start_theta2: float, start_x: float, start_y: float, l1: float, l2: float,
) -> Array:  # fmt: skip
    """End-effector points along ``nodes``: the start, then centre, shared middle, centre, ..., each step cut
    into pieces of at most :data:`CHAIN_STEP` on the straight joint line inside one leaf."""
    joints = [(start_theta1, start_theta2)]
    for k in range(len(nodes)):
        box = _box(leaves, leaf_level, nodes[k], base1, base2, low2)
        if k:
            joints.append(_portal(box, _box(leaves, leaf_level, nodes[k - 1], base1, base2, low2)))
        joints.append(_centre(box))
    points = [(start_x, start_y)]
    for k in range(1, len(joints)):
        a1, a2 = joints[k - 1]
        turn1 = (joints[k][0] - a1 + math.pi) % (2.0 * math.pi) - math.pi
        turn2 = joints[k][1] - a2
        pieces = max(1, math.ceil(((l1 + l2) * abs(turn1) + l2 * abs(turn2)) / CHAIN_STEP))
        for piece in range(1, pieces + 1):
            points.append(
                forward_kinematics_scalar(a1 + turn1 * piece / pieces, a2 + turn2 * piece / pieces, l1, l2)
            )
    chain = np.empty((len(points), 2))
    for k in range(len(points)):
        chain[k, 0], chain[k, 1] = points[k]
    return chain


def find_channel(
    scenario: Scenario, l1: float, l2: float, singularity_margin: float, margin: float,
    band: tuple[float, float], *, levels: int = CHANNEL_LEVELS, rounds: int = MAX_ROUNDS,
    split_weight: float = SPLIT_WEIGHTS[0],
) -> tuple[Array, int]:  # fmt: skip
    """End-effector points from ``scenario``'s start through joint cells whose every pose keeps ``margin``
    inside the θ2 ``band``, into a cell wholly inside the target disk (see the module), and the finest level
    of those cells; ``(0, 2)`` if the search finds none within ``levels``, ``rounds`` and
    :data:`MAX_VISITS`."""
    obstacles = np.array(scenario.obstacles, dtype=np.float64).reshape(-1, 3)
    low2, _ = joint_range(l2, singularity_margin)
    start_x, start_y = float(scenario.start[0]), float(scenario.start[1])
    theta1, theta2, *_ = pose_scalar(start_x, start_y, l1, l2, math.nan)
    theta1 %= 2.0 * math.pi
    target = (float(scenario.target[0]), float(scenario.target[1]), float(scenario.target_radius))
    base1, base2 = BASE_CELLS
    finest = levels - 1
    start_i = min(int(theta1 / (2.0 * math.pi / (base1 << finest))), (base1 << finest) - 1)
    span2 = math.pi - 2.0 * low2
    start_j = min(max(int((theta2 - low2) / (span2 / (base2 << finest))), 0), (base2 << finest) - 1)
    empty_keys, empty_flags = np.empty(0, dtype=np.int64), np.empty(0, dtype=bool)
    # Per level: the leaves' sorted keys, whether each is usable, may reach the target, lies inside it.
    keys, usable, reach, inside = ([empty_keys] * levels, [empty_flags] * levels, [empty_flags] * levels,
                                   [empty_flags] * levels)  # fmt: skip

    def add(level: int, new_keys: Keys) -> None:
        n1, n2 = base1 << level, base2 << level
        # "May reach" is asked of half the target's radius: cells near its rim, split, stay near its rim.
        states, reaches, usable_here = _classify(
            new_keys, n1, n2, low2, obstacles, l1, l2, target[0], target[1], 0.5 * target[2], margin, *band
        )
        kept = states != BLOCKED
        new_keys, reaches, usable_here = new_keys[kept], reaches[kept], usable_here[kept]
        inside_here = np.zeros(len(new_keys), dtype=bool)
        inside_here[usable_here] = _inside_target(
            new_keys[usable_here], n1, n2, low2, obstacles, l1, l2, *target
        )
        merged = np.concatenate((keys[level], new_keys))
        order = np.argsort(merged, kind="stable")
        keys[level] = merged[order]
        usable[level] = np.concatenate((usable[level], usable_here))[order]
        reach[level] = np.concatenate((reach[level], reaches))[order]
        inside[level] = np.concatenate((inside[level], inside_here))[order]

    add(0, np.arange(base1 * base2, dtype=np.int64))
    visits = 0
    for _ in range(rounds):
        sizes = [len(k) for k in keys]
        visits += sum(sizes)
        if visits > MAX_VISITS:
            return np.empty((0, 2)), 0
        leaves = np.concatenate(keys)
        first = np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)
        leaf_level = np.repeat(np.arange(levels, dtype=np.int64), sizes)
        usable_all, reach_all, inside_all = (np.concatenate(f) for f in (usable, reach, inside))
        start = _leaf(leaves, first, finest, finest, start_i, start_j, base1, base2)
        if start < 0:
            return np.empty((0, 2)), 0
        offsets, neighbours = _adjacency(leaves, first, leaf_level, base1, base2)
        weight = np.where(usable_all, 1.0, split_weight)
        nodes = _cheapest(
            leaves, leaf_level, base1, base2, low2, offsets, neighbours, weight, reach_all | inside_all, start,
            start_x, start_y, l1, l2,
        )  # fmt: skip
        if not len(nodes):
            return np.empty((0, 2)), 0
        # A splittable leaf on the way, or a last one not wholly inside the target, is refined.
        split = nodes[~usable_all[nodes]]
        if len(split):  # and their splittable neighbours: a channel one leaf wide seldom survives refining
            around = np.concatenate([neighbours[offsets[n] : offsets[n + 1]] for n in split])
            split = np.concatenate((split, around[~usable_all[around]]))
        if not inside_all[nodes[-1]]:
            split = np.append(split, nodes[-1])
        if not len(split):
            chain = _chain(
                nodes, leaves, leaf_level, base1, base2, low2, theta1, theta2, start_x, start_y, l1, l2
            )
            return chain, int(leaf_level[nodes].max())
        # Remove first (the indices are this round's), then add the children.
        children = []
        for level in range(levels):
            lo, hi = first[level], first[level + 1]
            here = np.unique(split[(split >= lo) & (split < hi)]) - lo
            if not len(here):
                continue
            gone = np.zeros(hi - lo, dtype=bool)
            gone[here] = True
            if level == finest:
                # At the floor: a usable leaf stays (but can no longer be a goal), the rest go.
                gone[here] = ~usable[level][here]
                reach[level][here] = False
            else:
                children.append((level + 1, children_of(keys[level][here], base2 << level)))
            keys[level], usable[level] = keys[level][~gone], usable[level][~gone]
            reach[level], inside[level] = reach[level][~gone], inside[level][~gone]
        for level, new_keys in children:
            add(level, new_keys)
    return np.empty((0, 2)), 0
