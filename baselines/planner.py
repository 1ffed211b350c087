"""The ceiling: a shortest collision-free path for the end-effector, and a policy that follows it.

On the branch ``0 < θ2 < π`` the arm's whole pose is a function of the
end-effector point, so the configuration space is the end-effector annulus
itself. :func:`plan` searches it:

1. **Occupancy grid** of the end-effector plane at resolution ``h``. A cell is
   free when its whole square is: it lies inside the annulus where
   ``R0 > singularity_margin + singularity_spare``, and the arm's clearance
   (both links, every obstacle) at its centre exceeds
   ``margin + (h/√2) / min sin θ2`` — no point of either link moves more than
   ``|ΔP| / sin θ2`` when the end-effector moves ``|ΔP|`` (the bound of
   :mod:`arm_nav_env.collision`), so every pose in the cell keeps ``margin``.
   Cells are classified lazily, as the search reaches them.
2. **A\\*** over 16 neighbours (the knight moves too, which cross two more cells
   that must be free), from the start to the target's centre; the start and the
   target join the grid through segments checked exactly (below).
3. **String pulling**: from each kept vertex, the farthest later vertex that a
   straight segment reaches with the exact check.
4. **Verification**: every segment of the returned path has passed
   :func:`arm_nav_env.collision.sweep_is_clear_scalar` — the core's conservative
   advancement over the whole sweep of both links, against the obstacles grown by
   ``margin``, and the singularity annulus.

Where the grid finds no path, the **joint stage**
(:func:`arm_nav_baselines.certificate.decide`) searches joint space coarse to
fine: it either proves that no motion reaches the target (verdict
``unsolvable``), or finds a path through a passage too narrow for the grid,
verified by the same exact check (``solvable``), or stops at its floor;
then the grid is refined (to ``h/2``, and once more at ``h/4`` with thinner margins), and a scenario
that none of them solves is ``undecided``. Every plan also carries a **lower bound** on the optimal time,
the end-effector point's shortest way among the disks
(:mod:`arm_nav_baselines.lower_bound`), so the optimal time is bracketed:
``lower_bound ≤ optimal ≤ optimal_time``, where ``optimal_time`` is the path's
length to the target disk over ``v_max``. Grid paths are straight-line segments
between cell centres, so the length is optimal up to the grid's angular
resolution (16 neighbours: within about 1% of the continuous shortest path before
string pulling, which shortens it further).
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from arm_nav_baselines.certificate import SOLVABLE, UNDECIDED, decide
from arm_nav_baselines.lower_bound import path_length_lower_bound
from arm_nav_baselines.policy import BatchedPolicy
from arm_nav_env.collision import CONTACT_TOLERANCE, arm_clearance_scalar, sweep_is_clear_scalar
from arm_nav_env.compiled import INLINED
from arm_nav_env.core import EnvParams, as_params, env_default, params_of, real_number
from arm_nav_env.geometry import (
    disk_entry_time_scalar,
    norm_scalar,
    sin_theta2_at_radius_scalar,
    singularity_free_radii,
)
from arm_nav_env.kinematics import pose_scalar
from arm_nav_env.observation import (
    TASK_ENTRIES,
    rounding_bound_scalar,
    unpack_observation,
)
from arm_nav_env.scenario import Scenario

Array = NDArray[np.float64]
GridScratch = tuple[NDArray[np.int8], Array, NDArray[np.int64], Array, NDArray[np.bool_], NDArray[np.int64]]

UNKNOWN, FREE, BLOCKED = 0, 1, 2
# The 16 neighbours and, for knight moves, the two cells the segment crosses (else repeats of the target).
_MOVES = np.array(
    [
        (1, 0, 0, 0, 0, 0), (-1, 0, 0, 0, 0, 0), (0, 1, 0, 0, 0, 0), (0, -1, 0, 0, 0, 0),
        (1, 1, 0, 0, 0, 0), (1, -1, 0, 0, 0, 0), (-1, 1, 0, 0, 0, 0), (-1, -1, 0, 0, 0, 0),
        (2, 1, 1, 0, 1, 1), (2, -1, 1, 0, 1, -1), (-2, 1, -1, 0, -1, 1), (-2, -1, -1, 0, -1, -1),
        (1, 2, 0, 1, 1, 1), (1, -2, 0, -1, 1, -1), (-1, 2, 0, 1, -1, 1), (-1, -2, 0, -1, -1, -1),
    ],
    dtype=np.int64,
)  # fmt: skip
FOLLOW_STRAY = 3.0
"""How many position errors an arm following a path may stray from it: each step aims from a position off by
at most one error and lands off by at most one more, so it stays within two of the path (one more spare)."""
CONNECT_CELLS = 3.0
"""The start and the target join grid cells within this many cell widths, by exactly checked segments."""


@njit(**INLINED)
def _cell_status(
    i: int, j: int, offset: int, h: float, table: Array, count: int, margin: float, r_low: float, r_high: float,
    l1: float, l2: float,
) -> int:  # fmt: skip
    """FREE if every end-effector point of cell ``(i, j)`` keeps ``margin`` and the singularity annulus."""
    x, y = (i - offset) * h, (j - offset) * h
    radius, half = norm_scalar(x, y), h * math.sqrt(0.5)
    if radius - half <= r_low or radius + half >= r_high:
        return BLOCKED
    sin_low = min(
        sin_theta2_at_radius_scalar(radius - half, l1, l2), sin_theta2_at_radius_scalar(radius + half, l1, l2)
    )
    _, _, cos1, sin1, _, _ = pose_scalar(x, y, l1, l2, math.nan)
    clearance = arm_clearance_scalar(cos1, sin1, x, y, table, 0, 0, count, 0.0, l1, l2)
    return FREE if clearance > margin + half / sin_low else BLOCKED


@njit(**INLINED)
def _segment_clear(
    ax: float, ay: float, bx: float, by: float, table: Array, count: int, margin: float, r_low: float,
    r_high: float, l1: float, l2: float,
) -> bool:  # fmt: skip
    return sweep_is_clear_scalar(
        ax, ay, bx - ax, by - ay, 1.0, table, 0, 0, count, margin, r_low, r_high, l1, l2
    )


@njit(**INLINED)
def _end_spares(
    start_x: float, start_y: float, target_x: float, target_y: float, table: Array, count: int, l1: float,
    l2: float, floor: float,
) -> tuple[float, float]:  # fmt: skip
    """The arm's clearance at the start and at the target beyond ``floor``, m."""
    _, _, c1, s1, _, _ = pose_scalar(start_x, start_y, l1, l2, math.nan)
    start_spare = arm_clearance_scalar(c1, s1, start_x, start_y, table, 0, 0, count, 0.0, l1, l2) - floor
    _, _, c1, s1, _, _ = pose_scalar(target_x, target_y, l1, l2, math.nan)
    return start_spare, arm_clearance_scalar(
        c1, s1, target_x, target_y, table, 0, 0, count, 0.0, l1, l2
    ) - floor


@njit(cache=True)
def _grid_scratch(cells: int) -> GridScratch:
    """The grid search's work arrays for ``cells`` cells, reset: each cell's status, cost from the start,
    parent, last leg to the target and whether it is done, and the list of the cells classified so far."""
    return (
        np.zeros(cells, dtype=np.int8), np.full(cells, np.inf), np.full(cells, -1, dtype=np.int64),
        np.full(cells, np.inf), np.zeros(cells, dtype=np.bool_), np.empty(cells, dtype=np.int64),
    )  # fmt: skip


@njit(cache=True)
def _reset(scratch: GridScratch, classified: int) -> None:
    """Reset the first ``classified`` cells of the scratch's list: every other cell is untouched (a search
    writes only to cells it has classified)."""
    status, cost, parent, to_target, done, cells = scratch
    for k in range(classified):
        cell = cells[k]
        status[cell], parent[cell], done[cell] = UNKNOWN, -1, False
        cost[cell] = to_target[cell] = np.inf


@njit(cache=True)
def _grid_side(h: float, r_high: float) -> tuple[int, int]:
    """``(offset, n)`` of the search's ``n × n`` grid at cell width ``h`` for end-effector radii up to
    ``r_high``: cell ``(i, j)`` is centred at ``((i − offset) h, (j − offset) h)``."""
    offset = math.ceil(r_high / h) + 1
    return offset, 2 * offset + 1


@njit(cache=True)
def _grid_cells(h: float, r_high: float) -> int:
    """Cells of the search's grid (:func:`_grid_side`)."""
    n = _grid_side(h, r_high)[1]
    return n * n


@njit(cache=True)
def _plan_kernel(
    start_x: float, start_y: float, target_x: float, target_y: float, table: Array, count: int, h: float,
    margin: float, r_low: float, r_high: float, end_low: float, end_high: float, l1: float, l2: float,
    floor: float, polish: bool, scratch: GridScratch,
) -> Array:  # fmt: skip
    """The path's vertices ``(K, 2)`` from the start to the target's centre (:func:`_polished` if ``polish``);
    ``(0, 2)`` if none is found.

    ``scratch`` (:func:`_grid_scratch`) holds the search's arrays, reset, for a grid of at least this one's
    cells (else the kernel makes its own); it is left reset. Reused from one scenario to the next, it spares
    each scenario allocating and filling megabytes, which cost more than the search in an open workspace.

    ``r_low``/``r_high`` bound the grid's end-effector radius; segments that
    touch the start or the target may use the wider ``end_low``/``end_high``
    and a margin no larger than ``floor`` plus half the arm's clearance beyond ``floor`` there. ``floor``
    (m) is the clearance no segment may go below: how far the arm that follows the path may stray from it
    (:meth:`Planner.follow_error`).
    """
    start_spare, target_spare = _end_spares(start_x, start_y, target_x, target_y, table, count, l1, l2, floor)
    if not (start_spare > CONTACT_TOLERANCE and target_spare > CONTACT_TOLERANCE):
        return np.empty((0, 2))  # within the follower's error of contact: no step from there is certain
    margin = max(margin, floor)
    start_margin = min(margin, floor + 0.5 * start_spare)
    target_margin = min(margin, floor + 0.5 * target_spare)
    both = min(start_margin, target_margin)
    if _segment_clear(start_x, start_y, target_x, target_y, table, count, both, end_low, end_high, l1, l2):
        path = np.empty((2, 2))
        path[0, 0], path[0, 1], path[1, 0], path[1, 1] = start_x, start_y, target_x, target_y
        return path

    offset, n = _grid_side(h, r_high)
    if len(scratch[0]) < n * n:
        scratch = _grid_scratch(n * n)
    # to_target: the last leg's length where a cell joins the target. Only cells whose status is set are
    # written at, in any of these arrays: listed as they are classified, they are reset from that list.
    status, cost, parent, to_target, done, classified_cells = scratch
    classified = 0
    heap = [(0.0, np.int64(0))]
    heap.pop()
    reach = math.ceil(CONNECT_CELLS)
    for end in range(2):
        px, py = (start_x, start_y) if end == 0 else (target_x, target_y)
        ci, cj = round(px / h) + offset, round(py / h) + offset
        for i in range(max(ci - reach, 0), min(ci + reach + 1, n)):
            for j in range(max(cj - reach, 0), min(cj + reach + 1, n)):
                x, y = (i - offset) * h, (j - offset) * h
                gap = norm_scalar(x - px, y - py)
                if gap > CONNECT_CELLS * h:
                    continue
                node = i * n + j
                if status[node] == UNKNOWN:
                    status[node] = _cell_status(i, j, offset, h, table, count, margin, r_low, r_high, l1, l2)
                    classified_cells[classified] = node
                    classified += 1
                if status[node] != FREE:
                    continue
                if end == 0:
                    if gap < cost[node] and _segment_clear(
                        px, py, x, y, table, count, start_margin, end_low, end_high, l1, l2
                    ):
                        cost[node] = gap
                        heapq.heappush(heap, (gap + norm_scalar(x - target_x, y - target_y), np.int64(node)))
                elif _segment_clear(x, y, px, py, table, count, target_margin, end_low, end_high, l1, l2):
                    to_target[node] = gap
    best, best_node = np.inf, -1
    while heap:
        estimate, node = heapq.heappop(heap)
        if estimate >= best:
            break
        if done[node]:
            continue
        done[node] = True
        if cost[node] + to_target[node] < best:
            best, best_node = cost[node] + to_target[node], node
        i, j = node // n, node % n
        for move in range(16):
            di, dj = _MOVES[move, 0], _MOVES[move, 1]
            a, b = i + di, j + dj
            if a < 0 or b < 0 or a >= n or b >= n:
                continue
            neighbour = a * n + b
            if done[neighbour]:
                continue
            blocked = False
            for k in range(3):  # the neighbour, then the cells a knight move crosses
                ca = a if k == 0 else i + _MOVES[move, 2 * k]
                cb = b if k == 0 else j + _MOVES[move, 2 * k + 1]
                cell = ca * n + cb
                if status[cell] == UNKNOWN:
                    status[cell] = _cell_status(
                        ca, cb, offset, h, table, count, margin, r_low, r_high, l1, l2
                    )
                    classified_cells[classified] = cell
                    classified += 1
                if status[cell] != FREE:
                    blocked = True
                    break
            if blocked:
                continue
            step = h * math.sqrt(di * di + dj * dj)
            if cost[node] + step < cost[neighbour]:
                cost[neighbour] = cost[node] + step
                parent[neighbour] = node
                x, y = (a - offset) * h, (b - offset) * h
                heapq.heappush(
                    heap, (cost[neighbour] + norm_scalar(x - target_x, y - target_y), np.int64(neighbour))
                )
    if best_node < 0:
        _reset(scratch, classified)
        return np.empty((0, 2))

    cells = 0
    node = best_node
    while node >= 0:
        cells += 1
        node = parent[node]
    points = np.empty((cells + 2, 2))
    points[0, 0], points[0, 1] = start_x, start_y
    points[cells + 1, 0], points[cells + 1, 1] = target_x, target_y
    node = best_node
    for k in range(cells, 0, -1):
        points[k, 0], points[k, 1] = (node // n - offset) * h, (node % n - offset) * h
        node = parent[node]
    _reset(scratch, classified)

    # String pulling: from each kept vertex, the farthest later one an exactly checked segment reaches.
    last = cells + 1
    kept = np.empty(cells + 2, dtype=np.int64)
    kept[0], size, anchor = 0, 1, 0
    while anchor < last:
        reach_to = anchor + 1
        for later in range(last, anchor + 1, -1):
            segment_margin = margin
            if anchor == 0:
                segment_margin = min(segment_margin, start_margin)
            if later == last:
                segment_margin = min(segment_margin, target_margin)
            low = end_low if anchor == 0 or later == last else r_low
            high = end_high if anchor == 0 or later == last else r_high
            ax, ay, bx, by = points[anchor, 0], points[anchor, 1], points[later, 0], points[later, 1]
            if _segment_clear(ax, ay, bx, by, table, count, segment_margin, low, high, l1, l2):
                reach_to = later
                break
        kept[size] = reach_to
        size += 1
        anchor = reach_to
    path = np.empty((size, 2))
    for k in range(size):
        path[k, 0], path[k, 1] = points[kept[k], 0], points[kept[k], 1]
    if not polish:
        return path
    return _polished(
        path, table, count, margin, start_margin, target_margin, r_low, r_high, end_low, end_high, l1, l2
    )


POLISH_SWEEPS = 6
"""Most sweeps of :func:`_polished` over a path's vertices."""
POLISH_TOLERANCE = 1.0e-4
"""A sweep that moves no vertex further than this (m) is the last."""
POLISH_HALVINGS = 8
"""Checks per vertex and sweep: the whole way, then halvings of the rest (about 1/512 of the way)."""


@njit(cache=True)
def _polished(
    path: Array, table: Array, count: int, margin: float, start_margin: float, target_margin: float,
    r_low: float, r_high: float, end_low: float, end_high: float, l1: float, l2: float,
) -> Array:  # fmt: skip
    """``path`` pulled tight: each inner vertex moves towards the line through its neighbours, as far as both
    its segments still pass the exact check (found by halving), for a few sweeps.

    A grid path's vertices sit at cell centres, up to a cell off the margin's boundary; this takes them
    close to it. A segment changes only when one of its ends moves, and every move checks both its
    segments with the neighbours where they are, so every final segment has passed the check.
    """
    if len(path) < 3:
        return path
    size = len(path)
    points = path.copy()
    # An end segment that keeps the full margin goes on keeping it: the polish must not spend the spare
    # that an arm replanning from each pose (imitation's expert) relies on.
    if _segment_clear(
        path[0, 0], path[0, 1], path[1, 0], path[1, 1], table, count, margin, end_low, end_high, l1, l2
    ):
        start_margin = margin
    if _segment_clear(
        path[-2, 0], path[-2, 1], path[-1, 0], path[-1, 1], table, count, margin, end_low, end_high, l1, l2
    ):
        target_margin = margin
    for _ in range(POLISH_SWEEPS):
        moved = 0.0
        for k in range(1, size - 1):
            ax, ay, bx, by = points[k - 1, 0], points[k - 1, 1], points[k + 1, 0], points[k + 1, 1]
            px, py = points[k, 0], points[k, 1]
            dx, dy = bx - ax, by - ay
            lam = min(max(((px - ax) * dx + (py - ay) * dy) / max(dx * dx + dy * dy, 1e-300), 0.0), 1.0)
            first = (start_margin, end_low, end_high) if k == 1 else (margin, r_low, r_high)
            second = (target_margin, end_low, end_high) if k + 2 == size else (margin, r_low, r_high)
            # Towards the line through the neighbours; then along each segment, once the other one is tight.
            for direction in range(3):
                if direction == 0:
                    toward_x, toward_y = ax + lam * dx - px, ay + lam * dy - py
                elif direction == 1:
                    toward_x, toward_y = 0.5 * (points[k - 1, 0] - px), 0.5 * (points[k - 1, 1] - py)
                else:
                    toward_x, toward_y = 0.5 * (points[k + 1, 0] - px), 0.5 * (points[k + 1, 1] - py)
                low, high = (
                    0.0,
                    1.0,
                )  # the share of the way known clear, and one that is not (or not yet tried)
                for attempt in range(POLISH_HALVINGS):
                    share = 1.0 if attempt == 0 else 0.5 * (low + high)
                    cx, cy = px + share * toward_x, py + share * toward_y
                    if _segment_clear(ax, ay, cx, cy, table, count, *first, l1, l2) and _segment_clear(
                        cx, cy, bx, by, table, count, *second, l1, l2
                    ):
                        low = share
                        if attempt == 0:
                            break
                    else:
                        high = share
                if low > 0.0:
                    px, py = px + low * toward_x, py + low * toward_y
                    points[k, 0], points[k, 1] = px, py
                    moved = max(moved, low * norm_scalar(toward_x, toward_y))
                    dx, dy = bx - ax, by - ay
                    lam = min(
                        max(((px - ax) * dx + (py - ay) * dy) / max(dx * dx + dy * dy, 1e-300), 0.0), 1.0
                    )
        if moved < POLISH_TOLERANCE:
            break
    # Drop the vertices whose neighbours see each other: the follower loses up to a step at each vertex.
    kept = np.zeros(size, dtype=np.bool_)
    kept[0] = kept[size - 1] = True
    anchor = 0
    for k in range(1, size - 1):
        first = (start_margin, end_low, end_high) if anchor == 0 else (margin, r_low, r_high)
        margin_b = target_margin if k + 2 == size else margin
        low_b, high_b = (end_low, end_high) if anchor == 0 or k + 2 == size else (r_low, r_high)
        if not _segment_clear(
            points[anchor, 0], points[anchor, 1], points[k + 1, 0], points[k + 1, 1], table, count,
            min(first[0], margin_b), min(first[1], low_b), max(first[2], high_b), l1, l2,
        ):  # fmt: skip
            kept[k], anchor = True, k
    return points[kept]


@dataclass(frozen=True)
class Plan:
    """The planner's answer for one scenario: a verdict and the optimal time bracketed."""

    verdict: str
    """``"solvable"`` (a verified path), ``"unsolvable"`` (proved: no motion reaches the target) or
    ``"undecided"`` (neither at the search's floor); see :mod:`arm_nav_baselines.certificate`."""
    path: Array = field(repr=False)
    """Vertices ``(K, 2)`` in m from the start into the target disk; ``(0, 2)`` if not solvable."""
    length: float
    """Length of the path until it enters the target disk, m (``inf`` if not solvable)."""
    optimal_time: float
    """``length / v_max``, s: an upper bound on the optimal time (``inf`` if not solvable)."""
    lower_bound: float
    """A time no successful motion can beat, s (:mod:`arm_nav_baselines.lower_bound`); ``inf`` where even
    the end-effector point has no way through."""
    resolution: float
    """The plane grid's cell width that found the path (or the finest tried), m; for a path of the joint
    stage, that stage's end-effector bound per cell."""
    seconds: float
    """Planning time, s, the proof and the bound included."""

    @property
    def solvable(self) -> bool:
        """Whether a verified path exists."""
        return self.verdict == SOLVABLE


def path_length_to_disk(path: Array, target: Sequence[float], radius: float) -> float:
    """Length along ``path`` until it first enters the disk ``(target, radius)``; the whole length if never."""
    total = 0.0
    for (ax, ay), (bx, by) in itertools.pairwise(path):
        step = math.hypot(bx - ax, by - ay)
        t = disk_entry_time_scalar(ax, ay, bx - ax, by - ay, target[0], target[1], radius, 1.0)
        if t <= 1.0:
            return total + t * step
        total += step
    return total


class Planner:
    """Shortest collision-free end-effector paths on an occupancy grid (see the module docstring).

    Args:
        l1, l2: link lengths, m.
        singularity_margin: the env's; paths keep ``R0`` above it plus ``singularity_spare``.
        v_max: the env's speed, m/s (for the optimal time).
        resolution: cell width ``h``, m; refined to ``h / 2`` where neither a path nor a proof is found.
        margin: clearance every pose of a path keeps to every obstacle, m.
        singularity_spare: extra ``R0`` kept beyond ``singularity_margin``, m.
        refinements: halvings of ``h`` where neither a path nor a proof is found.
        certify: run the joint stage (proof or narrow path) and the finer grid where the grid finds no
            path; without it a scenario the grid cannot solve is ``undecided`` (the planner of earlier
            releases, as imitation's expert uses it).
        polish: pull each path tight along the margin's boundary (:func:`_polished`).
    """

    def __init__(
        self,
        *,
        l1: float = env_default("l1"),
        l2: float = env_default("l2"),
        singularity_margin: float = env_default("singularity_margin"),
        v_max: float = env_default("v_max"),
        resolution: float = 0.05,
        margin: float = 0.02,
        singularity_spare: float = 0.02,
        refinements: int = 1,
        certify: bool = True,
        polish: bool = True,
    ) -> None:
        positive = {
            "l1": l1, "l2": l2, "v_max": v_max, "resolution": resolution, "singularity_margin": singularity_margin,
        }  # fmt: skip
        for name, value in (*positive.items(), ("margin", margin), ("singularity_spare", singularity_spare)):
            number = real_number(name, value)  # a real, finite number: not a bool, not a string
            if name in positive and not number > 0:
                raise ValueError(f"{name} must be finite and > 0, got {value}")
            if not number >= 0:
                raise ValueError(f"{name} must be finite and >= 0, got {value}")
        if isinstance(refinements, bool) or not (isinstance(refinements, int) and refinements >= 0):
            raise ValueError(f"refinements must be a whole number >= 0, got {refinements!r}")
        self.l1, self.l2, self.v_max = float(l1), float(l2), float(v_max)
        self.singularity_margin = float(singularity_margin)
        self.resolution, self.margin = float(resolution), float(margin)
        self.singularity_spare, self.refinements = float(singularity_spare), refinements
        for name, flag in (("certify", certify), ("polish", polish)):
            if not isinstance(flag, bool):
                raise ValueError(f"{name} must be True or False, got {flag!r}")
        self.certify, self.polish = certify, polish
        self.end_radii = singularity_free_radii(self.l1, self.l2, self.singularity_margin)
        # How far an arm following a path from float32 positions may stray from it (see follow_error).
        self.follow_position_error = FOLLOW_STRAY * rounding_bound_scalar(self.l1 + self.l2)
        self.radii = singularity_free_radii(
            self.l1, self.l2, self.singularity_margin + self.singularity_spare
        )

    def __repr__(self) -> str:
        return (
            f"Planner(resolution={self.resolution}, refinements={self.refinements}, margin={self.margin}, "
            f"singularity_spare={self.singularity_spare}, certify={self.certify}, polish={self.polish})"
        )

    @classmethod
    def from_env(cls, env: Any, **kwargs: Any) -> Planner:
        """A planner for an env's arm, singularity margin and speed (single or vector, wrapped or not)."""
        params = params_of(env)
        return cls(
            l1=params.l1,
            l2=params.l2,
            singularity_margin=params.singularity_margin,
            v_max=params.v_max,
            **kwargs,
        )

    def follow_error(self, scenario: Scenario) -> float:
        """How far (m) any link point of an arm following a plan of ``scenario`` may stray from the plan.

        :class:`PlannerPolicy` aims from the float32 position an observation gives, at most
        :func:`~arm_nav_env.observation.rounding_bound` of ``l1 + l2`` from the true one, so the arm stays
        within :data:`FOLLOW_STRAY` times that of the path, and a link point within that over the smallest
        ``sin θ2`` of the annulus; the obstacles are read from float32 too, so each may be off by its own
        rounding. Every segment keeps this much clearance more than its margin's floor.
        """
        obstacle_error = max(
            (
                rounding_bound_scalar(math.hypot(ox, oy)) + rounding_bound_scalar(r)
                for ox, oy, r in scenario.obstacles
            ),
            default=0.0,
        )
        return self.follow_position_error * self.l2 / self.singularity_margin + obstacle_error

    def plan(self, scenario: Scenario) -> Plan:
        """The shortest path for ``scenario`` at the planner's resolution, refined where none is found."""
        return self.plan_all([scenario], threads=False)[0]

    def plan_all(self, scenarios: Sequence[Scenario], *, threads: bool = True) -> list[Plan]:
        """:meth:`plan` for each scenario, in order; with ``threads``, several at once (numba threads).

        Each plan's ``seconds`` is its own planning time without threads, and the
        batch's time per scenario with them.
        """
        began = time.perf_counter()
        batch = self._batch(scenarios)
        grid = (
            *batch.rows(), self.resolution, 0 if self.certify else self.refinements, self.margin, *self.radii,
            *batch.end_radii, self.l1, self.l2, self.polish,
        )  # fmt: skip
        if threads and len(scenarios) > 1:
            paths, sizes, used, seconds = _plan_batch_parallel(*grid, numba.get_num_threads())
        else:
            paths, sizes, used, seconds = _plan_batch(*grid)
        batch.verdicts = [SOLVABLE if size else UNDECIDED for size in sizes]
        batch.paths = [paths[row, : sizes[row]].copy() for row in range(len(scenarios))]
        batch.resolutions, batch.spent = [float(r) for r in used], np.nan_to_num(seconds)
        if self.certify:
            self._joint_stage(scenarios, batch)
            self._finer_grids(batch)
        plans = [self._plan(scenario, batch, row) for row, scenario in enumerate(scenarios)]
        if threads and len(scenarios) > 1:
            share = (time.perf_counter() - began) / len(scenarios)
            return [dataclasses.replace(plan, seconds=share) for plan in plans]
        return plans

    def _batch(self, scenarios: Sequence[Scenario]) -> _Batch:
        """The scenarios packed for the kernels."""
        count = len(scenarios)
        slots = max((len(s.obstacles) for s in scenarios), default=0)
        tasks = np.array(
            [(*s.start, *s.target, self.follow_error(s)) for s in scenarios], dtype=np.float64
        ).reshape(count, 5)
        tables = np.zeros((count, 3 * slots))
        counts = np.zeros(count, dtype=np.int64)
        for row, scenario in enumerate(scenarios):
            counts[row] = len(scenario.obstacles)
            tables[row, : 3 * counts[row]] = [value for obstacle in scenario.obstacles for value in obstacle]
        # The follower may stray from the path by its position's error: the end annulus shrinks by that.
        end_radii = (
            self.end_radii[0] + self.follow_position_error,
            self.end_radii[1] - self.follow_position_error,
        )
        # A start within the follower's error of contact has no certain step: no later stage plans it.
        # (A target pose in contact is no reason: the joint stage may enter the disk elsewhere.)
        certain = [
            _end_spares(*tasks[row, :4], tables[row : row + 1], counts[row], self.l1, self.l2, tasks[row, 4])[
                0
            ]
            > CONTACT_TOLERANCE
            for row in range(count)
        ]
        return _Batch(tasks, tables, counts, end_radii, certain)

    def _joint_stage(self, scenarios: Sequence[Scenario], batch: _Batch) -> None:
        """Where the grid found no path: a proof that none exists, or a narrow path."""
        for row in np.flatnonzero(
            [v == UNDECIDED and c for v, c in zip(batch.verdicts, batch.certain, strict=True)]
        ):
            began = time.perf_counter()
            margin, ends = self.follow_error(scenarios[row]) + JOINT_STAGE_SPARE, batch.end_radii
            decision = decide(scenarios[row], self.l1, self.l2, self.singularity_margin, margin, ends)
            batch.verdicts[row], batch.paths[row] = decision.verdict, decision.path
            if decision.verdict == SOLVABLE:
                batch.resolutions[row] = decision.bound
                if self.polish:
                    batch.paths[row] = _polished(
                        decision.path, batch.tables[row : row + 1], int(batch.counts[row]), margin, margin,
                        margin, *ends, *ends, self.l1, self.l2,
                    )  # fmt: skip
            batch.spent[row] += time.perf_counter() - began

    def _finer_grids(self, batch: _Batch) -> None:
        """Still undecided: the grid refined (h/2, ...), then a finer one with thinner margins."""
        finer = (
            [(self.resolution / 2, self.refinements - 1, self.margin, self.radii)] if self.refinements else []
        )
        finer.append((self.resolution / FINE_GRID_DIVISOR, 0, FINE_GRID_MARGIN, batch.end_radii))
        for h, refinements, margin, radii in finer:
            rows = np.flatnonzero(
                [v == UNDECIDED and c for v, c in zip(batch.verdicts, batch.certain, strict=True)]
            ).astype(np.int64)
            if not len(rows):
                return
            found, sizes, used, seconds = _plan_batch(
                *batch.rows(rows), h, refinements, margin, *radii, *batch.end_radii, self.l1, self.l2, self.polish
            )  # fmt: skip
            for k, row in enumerate(rows):
                batch.spent[row] += seconds[k]
                batch.resolutions[row] = float(used[k])
                if sizes[k]:
                    batch.verdicts[row], batch.paths[row] = SOLVABLE, found[k, : sizes[k]].copy()

    def _plan(self, scenario: Scenario, batch: _Batch, row: int) -> Plan:
        """Row ``row``'s plan, with its lower bound; a bound above the path's time is a bug and raises."""
        began = time.perf_counter()
        path = batch.paths[row]
        bound = path_length_lower_bound(scenario, self.l1, self.l2, self.singularity_margin) / self.v_max
        length = path_length_to_disk(path, scenario.target, scenario.target_radius) if len(path) else math.inf
        if not bound <= length / self.v_max + 1e-9:
            raise RuntimeError(f"planner bug: scenario {row}'s lower bound {bound} s exceeds its path's time")
        seconds = float(batch.spent[row]) + time.perf_counter() - began
        return Plan(
            batch.verdicts[row], path, length, length / self.v_max, bound, batch.resolutions[row], seconds
        )


@dataclass
class _Batch:
    """Scenarios packed for the kernels, and each one's answer so far as the stages go."""

    tasks: Array
    tables: Array
    counts: NDArray[np.int64]
    end_radii: tuple[float, float]
    certain: list[bool]
    verdicts: list[str] = field(default_factory=list)
    paths: list[Array] = field(default_factory=list)
    resolutions: list[float] = field(default_factory=list)
    spent: Array = field(default_factory=lambda: np.zeros(0))

    def rows(self, rows: NDArray[np.int64] | None = None) -> tuple[Array, Array, NDArray[np.int64]]:
        """``(tasks, tables, counts)`` of every row, or of ``rows``."""
        if rows is None:
            return self.tasks, self.tables, self.counts
        return self.tasks[rows], self.tables[rows], self.counts[rows]


JOINT_STAGE_SPARE = 1.0e-4
"""Clearance (m) the joint stage's paths keep beyond the follower's error: the grid's margin is for
comfort, this stage is for passages too narrow for it."""
FINE_GRID_DIVISOR = 4
"""Where the joint stage leaves a scenario undecided, the plane grid tries once more at ``h`` over this."""
FINE_GRID_MARGIN = 0.005
"""That finer grid's margin, m."""
PATH_CAPACITY = 1024
"""Most vertices of a returned path (string pulling leaves far fewer; a longer one is cut and flagged)."""


@njit(cache=True)
def _plan_row(
    tasks: Array, tables: Array, counts: NDArray[np.int64], i: int, h: float, refinements: int, margin: float,
    r_low: float, r_high: float, end_low: float, end_high: float, l1: float, l2: float, polish: bool,
    paths: Array, sizes: NDArray[np.int64], used: Array, scratch: GridScratch,
) -> None:  # fmt: skip
    step = h
    path = np.empty((0, 2))
    for refinement in range(refinements + 1):
        path = _plan_kernel(
            tasks[i, 0], tasks[i, 1], tasks[i, 2], tasks[i, 3], tables[i : i + 1], counts[i], step, margin,
            r_low, r_high, end_low, end_high, l1, l2, tasks[i, 4], polish, scratch,
        )  # fmt: skip
        if len(path) or refinement == refinements:
            break
        step /= 2.0
    used[i] = step
    size = min(len(path), PATH_CAPACITY)
    paths[i, :size] = path[:size]
    sizes[i] = size


@njit(cache=True)
def _plan_batch(
    tasks, tables, counts, h, refinements, margin, r_low, r_high, end_low, end_high, l1, l2, polish
):  # type: ignore[no-untyped-def]
    n = len(tasks)
    paths, sizes, used = np.empty((n, PATH_CAPACITY, 2)), np.zeros(n, dtype=np.int64), np.empty(n)
    seconds = np.empty(n)
    scratch = _grid_scratch(_grid_cells(h, r_high))
    for i in range(n):
        with numba.objmode(began="f8"):
            began = time.perf_counter()
        _plan_row(tasks, tables, counts, i, h, refinements, margin, r_low, r_high, end_low, end_high, l1, l2, polish, paths, sizes, used, scratch)  # fmt: skip
        with numba.objmode(spent="f8"):
            spent = time.perf_counter() - began
        seconds[i] = spent
    return paths, sizes, used, seconds


@njit(cache=True, parallel=True)
def _plan_batch_parallel(
    tasks, tables, counts, h, refinements, margin, r_low, r_high, end_low, end_high, l1, l2, polish, threads
):  # type: ignore[no-untyped-def]
    n = len(tasks)
    paths, sizes, used = np.empty((n, PATH_CAPACITY, 2)), np.zeros(n, dtype=np.int64), np.empty(n)
    parts = min(n, threads)
    # A scratch per part, one part per thread: contiguous rows, as prange gave each thread its rows before.
    for part in prange(parts):
        scratch = _grid_scratch(_grid_cells(h, r_high))
        for i in range(part * n // parts, (part + 1) * n // parts):
            _plan_row(tasks, tables, counts, i, h, refinements, margin, r_low, r_high, end_low, end_high, l1, l2, polish, paths, sizes, used, scratch)  # fmt: skip
    return paths, sizes, used, np.full(n, np.nan)


@njit(cache=True)
def _follow(
    paths: Array, first: NDArray[np.int64], size: NDArray[np.int64], positions: Array, step: float
) -> Array:
    """Velocities (in units of the speed) along each row's polyline from its position, landing on vertices."""
    actions = np.zeros((len(positions), 2))
    for row in range(len(positions)):
        k0, count = first[row], size[row]
        if count < 2:
            continue  # no path: stay (stopping is always safe)
        px, py = positions[row, 0], positions[row, 1]
        best, segment = np.inf, 0
        for k in range(count - 1):  # the segment nearest the position; at a vertex, the later one
            ax, ay = paths[k0 + k, 0], paths[k0 + k, 1]
            dx, dy = paths[k0 + k + 1, 0] - ax, paths[k0 + k + 1, 1] - ay
            length_squared = dx * dx + dy * dy
            lam = (
                0.0
                if length_squared == 0.0
                else min(max(((px - ax) * dx + (py - ay) * dy) / length_squared, 0.0), 1.0)
            )
            gap = norm_scalar(ax + lam * dx - px, ay + lam * dy - py)
            if gap <= best + 1e-6:
                best, segment = min(gap, best), k
        vx, vy = paths[k0 + segment + 1, 0] - px, paths[k0 + segment + 1, 1] - py
        distance = norm_scalar(vx, vy)
        if distance == 0.0:
            continue
        scale = 1.0 / distance if distance > step else 1.0 / step
        actions[row, 0], actions[row, 1] = vx * scale, vy * scale
    return actions


class PlannerPolicy(BatchedPolicy):
    """The planner as a policy with SB3's ``predict``: plan once per scenario, then follow the path at ``v_max``.

    The scenario is read from the observation (start, target, obstacle slots), so
    the policy runs through the same harness as every other. Each step heads for
    the next vertex at full speed and lands exactly on it when it is nearer than
    one step, so every step's segment lies on the verified path. Without a path
    (unsolvable) the action is zero: the arm stays, which is always safe. Plans
    are cached per scenario; :meth:`share_plans` fills the cache from plans made
    elsewhere (the comparison plans each scenario once for its table).
    """

    def __init__(self, planner: Planner, params: EnvParams | None = None) -> None:
        if not isinstance(planner, Planner):
            raise ValueError(f"planner must be a Planner, got {type(planner).__name__}")
        params = as_params(params, "PlannerPolicy")
        self.planner, self.dt, self.max_obstacles = planner, params.dt, params.max_obstacles
        self._plans: dict[bytes, Plan] = {}
        self._task_plans: dict[bytes, Plan] = {}
        """Plans by a row's task as :meth:`predict_batch` reads it from the observation."""
        self._last_task: np.ndarray | None = None
        self._row_plans: list[Any] = []

    @classmethod
    def from_env(cls, env: Any, **planner_kwargs: Any) -> PlannerPolicy:
        """A policy for an env's arm, step and slots."""
        return cls(Planner.from_env(env, **planner_kwargs), params_of(env))

    def __repr__(self) -> str:
        p = self.planner
        return f"PlannerPolicy(resolution={p.resolution}, margin={p.margin}, singularity_spare={p.singularity_spare})"

    def _key(self, scenario: Scenario) -> bytes:
        """The scenario as the observation carries it (float32), so a plan made from a scenario is found again."""
        slots = np.zeros((self.max_obstacles, 4), dtype=np.float32)
        for k, obstacle in enumerate(scenario.obstacles):
            slots[k] = (*obstacle, 1.0)
        task = np.array([*scenario.target, *scenario.start, scenario.target_radius], dtype=np.float32)
        return task.tobytes() + slots.tobytes()

    def share_plans(self, scenarios: Sequence[Scenario], plans: Sequence[Plan]) -> None:
        """Remember plans made for ``scenarios`` (same order)."""
        for scenario, plan in zip(scenarios, plans, strict=True):
            self._plans[self._key(scenario)] = plan

    def plan_for(self, scenario: Scenario) -> Plan:
        """The cached plan of ``scenario``, planned now if new."""
        key = self._key(scenario)
        if key not in self._plans:
            self._plans[key] = self.planner.plan(scenario)
        return self._plans[key]

    def predict_batch(
        self, batch: np.ndarray, state: Any, episode_start: np.ndarray | None, deterministic: bool
    ) -> tuple[np.ndarray, None]:
        """Actions ``(N, 2)`` along each row's plan (planned on first sight of its scenario)."""
        batch = batch.astype(np.float32)
        fields = unpack_observation(batch, self.max_obstacles)
        # Rows whose scenario is the one they had at the last call keep their plan.
        task = np.concatenate(
            (
                batch[:, TASK_ENTRIES],
                fields.obstacle_x, fields.obstacle_y, fields.obstacle_radius, fields.obstacle_present,
            ),
            axis=1,
        )  # fmt: skip
        if self._last_task is not None and self._last_task.shape == task.shape:
            kept = (self._last_task == task).all(axis=1)
            rows = self._row_plans
        else:  # another batch (the harness drops the rows that ended): each row's plan found by its task
            rows = [self._task_plans.get(row.tobytes()) for row in task]
            kept = np.array([plan is not None for plan in rows], dtype=bool)
        for row in np.flatnonzero(~kept):
            rows[row] = self.plan_for(scenario_of_observation(fields, int(row)))
            self._task_plans[task[row].tobytes()] = rows[row]
        self._last_task, self._row_plans = task, rows
        positions = np.stack((fields.end_effector_x, fields.end_effector_y), axis=-1).astype(np.float64)
        return follow_paths(rows, positions, self.planner.v_max * self.dt), None


def follow_paths(plans: Sequence[Plan], positions: Array, step: float) -> Array:
    """Each row's action (in units of the speed) along its plan's path from ``positions`` ``(N, 2)``:
    towards the next vertex, landing on it when it is nearer than ``step``; zero without a path."""
    sizes = np.array([len(plan.path) for plan in plans], dtype=np.int64)
    first = np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.int64)
    points = np.concatenate([plan.path for plan in plans]) if sizes.sum() else np.zeros((0, 2))
    return _follow(points, first, sizes, np.asarray(positions, dtype=np.float64), float(step))


def plan_with_fallback(planners: Sequence[Planner], scenarios: Sequence[Scenario]) -> list[Plan]:
    """Plans by the first of ``planners`` (e.g. by decreasing margin) that solves each scenario; the last
    one's unsolvable plan where none does."""
    plans: list[Plan | None] = [None] * len(scenarios)
    todo = list(range(len(scenarios)))
    for index, planner in enumerate(planners):
        last = index == len(planners) - 1
        found = planner.plan_all([scenarios[row] for row in todo]) if todo else []
        for row, plan in zip(todo, found, strict=True):
            if plan.solvable or last:
                plans[row] = plan
        todo = [row for row in todo if plans[row] is None]
    return plans  # type: ignore[return-value]


def scenario_of_observation(fields: Any, row: int) -> Scenario:
    """The scenario an observation row describes (start, target and the present obstacle slots)."""
    present = fields.obstacle_present[row] > 0.5
    obstacles = tuple(
        zip(
            fields.obstacle_x[row][present].tolist(),
            fields.obstacle_y[row][present].tolist(),
            fields.obstacle_radius[row][present].tolist(),
            strict=True,
        )
    )
    return Scenario(
        start=(float(fields.start_x[row]), float(fields.start_y[row])),
        target=(float(fields.target_x[row]), float(fields.target_y[row])),
        target_radius=float(fields.target_radius[row]),
        obstacles=obstacles,
    )
