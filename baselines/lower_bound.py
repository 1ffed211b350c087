"""A lower bound on the optimal time: the end-effector point's shortest path among disks.

Every collision-free, non-singular motion of the arm moves its end-effector (a
point of link 2) outside every obstacle disk and outside the inner singularity
disk ``|P| ≤ d_low``. Its length is therefore at least the shortest path of a
*point* in the plane minus those disks: a relaxation whose free space contains
the arm's. That shortest path is made of free tangent segments and arcs of the
disks' circles (the visibility graph of disks), so Dijkstra on the tangent graph
finds it exactly.

Three relaxations keep the bound valid and cheap, each only enlarging the free
space or adding edges, so each can only shorten the result:

- arcs join consecutive tangent points of a circle even where another disk covers them;
- the annulus's outer circle is ignored;
- disks that meet the target disk (or hold the start) are dropped. In what is left
  the target disk is free, so every point ``Q`` of it is within ``r_T`` of the
  target's centre by a free segment, and the path to the disk is at least the
  path to the centre minus ``r_T`` (triangle inequality for shortest paths).

The time bound is that length over ``v_max``: the end-effector never moves faster.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from arm_nav_env.geometry import closest_point_on_segment_scalar, norm_scalar, singularity_free_radii
from arm_nav_env.scenario import Scenario

Array = NDArray[np.float64]

TANGENT_SLACK = 1.0e-9
"""How far (m) a tangent segment may dip into a disk and still count as free: round-off must never drop a
free segment (dropping one could lengthen the result past the true optimum; keeping a near one only
shortens it)."""


@njit(cache=True)
def _segment_is_free(ax: float, ay: float, bx: float, by: float, circles: Array) -> bool:
    """Whether segment AB keeps out of the interior of every circle (up to :data:`TANGENT_SLACK`)."""
    for k in range(len(circles)):
        cx, cy, r = circles[k, 0], circles[k, 1], circles[k, 2]
        px, py, _ = closest_point_on_segment_scalar(ax, ay, bx, by, cx, cy, math.nan)
        if norm_scalar(px - cx, py - cy) < r - TANGENT_SLACK:
            return False
    return True


@njit(cache=True)
def _add_node(nodes: Array, on_circle: NDArray[np.int64], size: int, x: float, y: float, circle: int) -> int:
    nodes[size, 0], nodes[size, 1] = x, y
    on_circle[size] = circle
    return size + 1


@njit(cache=True)
def shortest_point_path(
    start_x: float, start_y: float, goal_x: float, goal_y: float, circles: Array
) -> float:
    """Length of the shortest path from start to goal that enters no disk ``(cx, cy, r)`` of ``circles``.

    ``inf`` when the disks close the start (or the goal) off. Start and goal must lie outside every disk.
    """
    m = len(circles)
    capacity = 2 + 4 * m + 4 * m * m
    nodes = np.empty((capacity, 2))
    on_circle = np.full(capacity, -1, dtype=np.int64)
    edges_from, edges_to, edges_length = [0], [0], [0.0]
    edges_from.pop(), edges_to.pop(), edges_length.pop()
    size = _add_node(nodes, on_circle, 0, start_x, start_y, -1)
    size = _add_node(nodes, on_circle, size, goal_x, goal_y, -1)
    if _segment_is_free(start_x, start_y, goal_x, goal_y, circles):
        return norm_scalar(goal_x - start_x, goal_y - start_y)
    for end in range(2):  # tangents from the start and the goal to each circle
        px, py = nodes[end, 0], nodes[end, 1]
        for k in range(m):
            cx, cy, r = circles[k, 0], circles[k, 1], circles[k, 2]
            d = norm_scalar(px - cx, py - cy)
            if d <= r:
                continue
            base, spread = math.atan2(py - cy, px - cx), math.acos(r / d)
            for sign in (-1.0, 1.0):
                tx, ty = cx + r * math.cos(base + sign * spread), cy + r * math.sin(base + sign * spread)
                if _segment_is_free(px, py, tx, ty, circles):
                    edges_from.append(end)
                    edges_to.append(size)
                    edges_length.append(norm_scalar(tx - px, ty - py))
                    size = _add_node(nodes, on_circle, size, tx, ty, k)
    for i in range(m):  # the bitangents of each pair of circles
        for j in range(i + 1, m):
            x1, y1, r1 = circles[i, 0], circles[i, 1], circles[i, 2]
            x2, y2, r2 = circles[j, 0], circles[j, 1], circles[j, 2]
            d = norm_scalar(x2 - x1, y2 - y1)
            base = math.atan2(y2 - y1, x2 - x1)
            for inner in range(2):  # outer tangents (same side), then inner ones (crossing between)
                reach = r1 + r2 if inner else r1 - r2
                if d <= abs(reach):
                    continue
                spread = math.acos(reach / d)
                for sign in (-1.0, 1.0):
                    angle = base + sign * spread
                    ax, ay = x1 + r1 * math.cos(angle), y1 + r1 * math.sin(angle)
                    far = r2 if not inner else -r2
                    bx, by = x2 + far * math.cos(angle), y2 + far * math.sin(angle)
                    if _segment_is_free(ax, ay, bx, by, circles):
                        edges_from.append(size)
                        edges_to.append(size + 1)
                        edges_length.append(norm_scalar(bx - ax, by - ay))
                        size = _add_node(nodes, on_circle, size, ax, ay, i)
                        size = _add_node(nodes, on_circle, size, bx, by, j)
    for k in range(m):  # arcs between consecutive tangent points of each circle
        members = np.flatnonzero(on_circle[:size] == k)
        if len(members) < 2:
            continue
        cx, cy, r = circles[k, 0], circles[k, 1], circles[k, 2]
        angles = np.empty(len(members))
        for n in range(len(members)):
            angles[n] = math.atan2(nodes[members[n], 1] - cy, nodes[members[n], 0] - cx)
        order = np.argsort(angles)
        for n in range(len(order)):
            a, b = order[n], order[(n + 1) % len(order)]
            gap = angles[b] - angles[a]
            if gap < 0.0:
                gap += 2.0 * math.pi
            edges_from.append(members[a])
            edges_to.append(members[b])
            edges_length.append(r * gap)
    return _dijkstra(size, edges_from, edges_to, edges_length)


@njit(cache=True)
def _dijkstra(size: int, edges_from: list, edges_to: list, edges_length: list) -> float:  # type: ignore[type-arg]
    """Shortest distance from node 0 to node 1 over undirected edges."""
    count = len(edges_from)
    degree = np.zeros(size + 1, dtype=np.int64)
    for e in range(count):
        degree[edges_from[e] + 1] += 1
        degree[edges_to[e] + 1] += 1
    first = np.cumsum(degree)
    fill = first[:-1].copy()
    neighbour, length = np.empty(2 * count, dtype=np.int64), np.empty(2 * count)
    for e in range(count):
        for a, b in ((edges_from[e], edges_to[e]), (edges_to[e], edges_from[e])):
            neighbour[fill[a]], length[fill[a]] = b, edges_length[e]
            fill[a] += 1
    best = np.full(size, np.inf)
    best[0] = 0.0
    heap = [(0.0, 0)]
    while heap:
        distance, node = heapq.heappop(heap)
        if node == 1:
            return distance
        if distance > best[node]:
            continue
        for k in range(first[node], first[node + 1]):
            other, through = neighbour[k], distance + length[k]
            if through < best[other]:
                best[other] = through
                heapq.heappush(heap, (through, other))
    return math.inf


def path_length_lower_bound(scenario: Scenario, l1: float, l2: float, singularity_margin: float) -> float:
    """A length (m) that every successful end-effector path of ``scenario`` is at least (see the module).

    ``inf`` when the obstacles and the singularity disk close the start off from the target.
    """
    start, target, radius = scenario.start, scenario.target, scenario.target_radius
    inner = singularity_free_radii(l1, l2, singularity_margin)[0]
    circles = [(*o,) for o in scenario.obstacles]
    if inner > 0.0:
        circles.append((0.0, 0.0, inner))
    kept = np.array(
        [c for c in circles if math.dist(c[:2], target) > c[2] + radius and math.dist(c[:2], start) > c[2]],
        dtype=np.float64,
    ).reshape(-1, 3)
    length = shortest_point_path(*map(float, start), *map(float, target), kept)
    straight = math.dist(start, target)
    return max(length, straight) - radius if straight > radius else 0.0
