"""Exact continuous collision detection for the arm's links over one control step.

Within a step the end-effector moves on the straight segment ``P(t) = P0 + u t``
(the exact flow of system (1)) and both links sweep continuously. The first
contact is found by **conservative advancement**: if every point of both links
moves at most ``V`` m/s over the rest of the step and the arm's smallest
clearance at time ``t`` is ``c``, nothing can touch before ``t + c / V``, so
the arm advances there and measures again. The sequence never jumps past a
contact, for any obstacle radius and any step length, and converges to the
first one; the step stops when the clearance falls to
:data:`CONTACT_TOLERANCE`.

The speed bound: a point of link 2 is a convex combination of the elbow and the
end-effector, so it moves no faster than the faster of the two, and a point of
link 1 no faster than the elbow. The end-effector moves at ``|u|``; the elbow at
``l1 |θ̇1| ≤ |u| / |sin θ2|`` (from ``θ̇ = J⁻¹ u`` with ``det J = −l1 l2 sin θ2``),
and ``|sin θ2|`` is bounded below on the rest of the segment by
:func:`arm_nav_env.geometry.smallest_sin_theta2_on_segment_scalar`. So
``V = |u| / min |sin θ2|``, taken only over the window ``[t, t + c / |u|]``
that the next advance can at most cover (``V ≥ |u|``).

Compiled scalar functions (numba), called per arm by the step kernels of
:mod:`arm_nav_env.core`; the unsuffixed names broadcast over arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from arm_nav_env.compiled import INLINED
from arm_nav_env.geometry import (
    annulus_exit_time_scalar,
    link_gaps_scalar,
    norm_scalar,
    sin_theta2_at_radius_scalar,
    smallest_sin_theta2_on_segment_scalar,
)
from arm_nav_env.kinematics import elbow_of_cosine_sine_scalar, exact_flow_pose_scalar, pose_scalar

Array = NDArray[np.float64]

CONTACT_TOLERANCE = 1.0e-9
"""Clearance (m) at which the arm counts as touching an obstacle."""
GRAZE_ADVANCES = 10_000
"""Advances after which a clearance of :data:`GRAZE_TOLERANCE` counts as contact.

A pass that grazes an obstacle within a hair's breadth needs about
``V / √(curvature · clearance)`` advances; past this many, one within 1e-6 m
is declared a touch so that no step can take unbounded time.
"""
GRAZE_TOLERANCE = 1.0e-6
MAX_ADVANCES = 100_000_000
"""Guards against a bug, never reached: advancement steps are at least ``tolerance / V`` long."""


@njit(**INLINED)
def arm_clearance_scalar(
    cos_theta1: float, sin_theta1: float, x: float, y: float, obstacles: Array, row: int, first: int, count: int,
    grow: float, l1: float, l2: float,
) -> float:  # fmt: skip
    """Smallest clearance of either link to ``count`` obstacles ``(ox, oy, r)`` packed in a table's row, each
    grown by ``grow`` m (0: as they are).

    The arm's end-effector is at ``(x, y)`` and its elbow at ``l1 (cos θ1, sin θ1)``.
    Obstacle k is ``obstacles[row, first + 3k : first + 3k + 3]`` (indexing a
    2-D table directly is faster in the kernels than slicing it).
    Link 1 is checked too, since a user may lift Assumption 1; ``inf`` without obstacles.
    """
    elbow_x, elbow_y = elbow_of_cosine_sine_scalar(cos_theta1, sin_theta1, l1)
    smallest = math.inf
    for k in range(count):
        column = first + 3 * k
        link1, link2, _, _ = link_gaps_scalar(
            elbow_x, elbow_y, x, y, obstacles[row, column], obstacles[row, column + 1],
            obstacles[row, column + 2] + grow, l1, l2,
        )  # fmt: skip
        smallest = min(smallest, link1, link2)
    return smallest


@njit(**INLINED)
def link_speed_bound_scalar(
    x: float, y: float, u1: float, u2: float, t_from: float, t_to: float, l1: float, l2: float
) -> float:
    """Largest speed (m/s) of any point of either link while ``t`` runs from ``t_from`` to ``t_to``."""
    sin_low = smallest_sin_theta2_on_segment_scalar(
        x + u1 * t_from, y + u2 * t_from, x + u1 * t_to, y + u2 * t_to, l1, l2
    )
    return norm_scalar(u1, u2) / max(sin_low, 1e-12)


@njit(**INLINED)
def step_speed_bound_scalar(
    x: float, y: float, u1: float, u2: float, t_end: float, l1: float, l2: float, sin_floor: float
) -> float:
    """A cheap bound on the speed of any point of either link over ``[0, t_end]``, ≥ :func:`link_speed_bound_scalar`.

    The end-effector's radius moves at most ``|u| t_end`` either way, ``|sin θ2|``
    is least at an end of a radius interval, and never below ``sin_floor``
    inside the singularity-free annulus the step stays in.
    """
    speed = norm_scalar(u1, u2)
    radius, reach = norm_scalar(x, y), speed * t_end
    sin_low = min(
        sin_theta2_at_radius_scalar(max(radius - reach, 0.0), l1, l2),
        sin_theta2_at_radius_scalar(radius + reach, l1, l2),
    )
    return speed / max(sin_low, sin_floor)


@njit(**INLINED)
def safe_advance_scalar(
    x: float, y: float, u1: float, u2: float, t: float, gap: float, t_end: float, l1: float, l2: float
) -> float:
    """The time up to which no point of either link can move ``gap`` metres from where it is at ``t``.

    The arm holds the end-effector velocity ``u`` (``|u| > 0``) from ``(x, y)``
    at time 0. No point moves slower than the end-effector, so none can cover
    ``gap`` before ``t + gap / |u|``; the speed bound over that window alone
    gives the (tight) advancement step ``t + gap / V``.
    """
    window_end = min(t + gap / norm_scalar(u1, u2), t_end)
    return t + gap / link_speed_bound_scalar(x, y, u1, u2, t, window_end, l1, l2)


@njit(**INLINED)  # shared by every kernel, compiled once
def first_contact_time_scalar(
    theta1: float,
    x: float,
    y: float,
    u1: float,
    u2: float,
    t_end: float,
    clearance: float,
    obstacles: Array,
    row: int,
    first: int,
    count: int,
    grow: float,
    l1: float,
    l2: float,
    sin_floor: float,
) -> float:
    """First time in ``[0, t_end)`` at which the arm's clearance reaches :data:`CONTACT_TOLERANCE`; ``inf`` if none.

    ``(θ1, x, y)`` is the arm's pose at ``t = 0``, with smallest clearance
    ``clearance`` to the ``count`` obstacles of ``obstacles``' row ``row`` (packed
    from column ``first`` as in :func:`arm_clearance_scalar`, each grown by ``grow``); it holds the
    end-effector velocity ``u``. A contact exactly at ``t_end`` is left to the
    caller. ``sin_floor`` is the smallest ``|sin θ2|`` the step can reach (the
    singularity margin over ``l2``): with it a cheap bound first settles the
    arms that cannot reach any obstacle within the step.
    """
    if clearance <= CONTACT_TOLERANCE:
        return 0.0
    # |sin θ2| >= sin_floor on the whole step, so no point moves faster than |u| / sin_floor.
    if clearance * sin_floor > norm_scalar(u1, u2) * t_end:
        return math.inf
    if clearance > step_speed_bound_scalar(x, y, u1, u2, t_end, l1, l2, sin_floor) * t_end:
        return math.inf
    if clearance >= link_speed_bound_scalar(x, y, u1, u2, 0.0, t_end, l1, l2) * t_end:
        return math.inf
    # From here |u| > 0: a resting arm has a speed bound of zero and left above.
    t, gap = 0.0, clearance
    for advances in range(MAX_ADVANCES):
        t = safe_advance_scalar(x, y, u1, u2, t, gap, t_end, l1, l2)
        if t >= t_end:
            return math.inf
        _, _, pose_x, pose_y, cos1, sin1, _, _ = exact_flow_pose_scalar(theta1, x, y, u1, u2, t, l1, l2)
        gap = arm_clearance_scalar(cos1, sin1, pose_x, pose_y, obstacles, row, first, count, grow, l1, l2)
        if gap <= CONTACT_TOLERANCE or (advances >= GRAZE_ADVANCES and gap <= GRAZE_TOLERANCE):
            return t
    raise RuntimeError("conservative advancement did not converge")  # pragma: no cover


@njit(**INLINED)
def sweep_is_clear_scalar(
    x: float, y: float, u1: float, u2: float, t_end: float, obstacles: Array, row: int, first: int, count: int,
    margin: float, r_low: float, r_high: float, l1: float, l2: float,
) -> bool:  # fmt: skip
    """Whether the arm's whole sweep keeps more than ``margin`` from every obstacle and stays off the singularities.

    The end-effector starts at ``(x, y)`` and holds the velocity ``u`` for
    ``t_end`` s (for a segment A→B: ``u = B − A``, ``t_end = 1``). Clear means:
    the end-effector stays strictly inside the annulus ``r_low < |P| < r_high``
    (which must lie inside the reachable one, where ``sin θ2 > 0``), and both
    links keep a clearance above ``margin`` to the ``count`` obstacles of
    ``obstacles``' row (packed as in :func:`arm_clearance_scalar`) at every
    instant, found by the same conservative advancement as a step's first
    contact, against the obstacles grown by ``margin``.
    """
    if annulus_exit_time_scalar(x, y, u1, u2, r_low, r_high, t_end) <= t_end:
        return False
    theta1, _, cos1, sin1, _, _ = pose_scalar(x, y, l1, l2, math.nan)
    clearance = arm_clearance_scalar(cos1, sin1, x, y, obstacles, row, first, count, margin, l1, l2)
    if clearance <= CONTACT_TOLERANCE:
        return False
    sin_floor = min(sin_theta2_at_radius_scalar(r_low, l1, l2), sin_theta2_at_radius_scalar(r_high, l1, l2))
    t_contact = first_contact_time_scalar(
        theta1, x, y, u1, u2, t_end, clearance, obstacles, row, first, count, margin, l1, l2, sin_floor
    )
    if t_contact < math.inf:
        return False
    # A contact exactly at the end is left to the caller by the search: measure the end pose.
    _, _, end_x, end_y, cos1, sin1, _, _ = exact_flow_pose_scalar(theta1, x, y, u1, u2, t_end, l1, l2)
    return arm_clearance_scalar(cos1, sin1, end_x, end_y, obstacles, row, first, count, margin, l1, l2) > (
        CONTACT_TOLERANCE
    )
