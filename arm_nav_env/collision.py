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
:func:`arm_nav_env.geometry.smallest_sin_theta2_on_segment`. So
``V = |u| / min |sin θ2|``, taken only over the window ``[t, t + c / |u|]``
that the next advance can at most cover (``V ≥ |u|``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from arm_nav_env.geometry import norm, smallest_sin_theta2_on_segment
from arm_nav_env.kinematics import exact_flow

Array = NDArray[np.float64]

CONTACT_TOLERANCE = 1.0e-9
"""Clearance (m) at which the arm counts as touching an obstacle."""
MAX_ADVANCES = 1_000_000
"""Guards against a bug, never reached: advancement steps are at least ``tolerance / V`` long."""

ClearanceAt = Callable[[NDArray[np.intp], Array, Array, Array], Array]
"""``(rows, θ1, x, y) -> smallest clearance`` of those rows' arms at those poses."""


def link_speed_bound(
    x: Array, y: Array, u1: Array, u2: Array, t_from: Array, t_to: Array, l1: float, l2: float
) -> Array:
    """Largest speed (m/s) of any point of either link while ``t`` runs from ``t_from`` to ``t_to``."""
    ax, ay = x + u1 * t_from, y + u2 * t_from
    bx, by = x + u1 * t_to, y + u2 * t_to
    sin_low = smallest_sin_theta2_on_segment(ax, ay, bx, by, l1, l2)
    return norm(u1, u2) / np.maximum(sin_low, 1e-12)


def first_contact_time(
    theta1: Array,
    x: Array,
    y: Array,
    u1: Array,
    u2: Array,
    t_end: Array,
    clearance: Array,
    clearance_at: ClearanceAt,
    l1: float,
    l2: float,
    tolerance: float = CONTACT_TOLERANCE,
) -> Array:
    """First time in ``[0, t_end)`` at which the arm's clearance reaches ``tolerance``; ``inf`` if none.

    ``(θ1, x, y)`` is each arm's pose at ``t = 0`` with smallest clearance
    ``clearance``; it holds the end-effector velocity ``u`` (shapes ``(N,)``).
    A contact exactly at ``t_end`` is left to the caller, which measures the
    clearance there anyway.
    """
    t = np.zeros_like(clearance)
    gap = clearance.copy()
    contact = np.where(gap <= tolerance, 0.0, np.inf)
    speed = link_speed_bound(x, y, u1, u2, t, t_end, l1, l2)
    end_speed = np.maximum(norm(u1, u2), 1e-300)
    # Only arms that could reach an obstacle within the step need advancing.
    active = (gap > tolerance) & (gap < speed * t_end)
    for _ in range(MAX_ADVANCES):
        if not active.any():
            return contact
        rows = np.flatnonzero(active)
        # No point moves slower than the end-effector, so no contact can come
        # before gap / |u|: bounding the speed over that window only is valid
        # and far tighter than over the whole step when the step is long.
        window_end = np.minimum(t[rows] + gap[rows] / end_speed[rows], t_end[rows])
        speed = link_speed_bound(x[rows], y[rows], u1[rows], u2[rows], t[rows], window_end, l1, l2)
        t_next = t[rows] + gap[rows] / speed
        beyond = t_next >= t_end[rows]
        active[rows[beyond]] = False
        rows, t_next = rows[~beyond], t_next[~beyond]
        t[rows] = t_next
        pose_theta1, _, pose_x, pose_y = exact_flow(
            theta1[rows], x[rows], y[rows], u1[rows], u2[rows], t_next, l1, l2
        )
        gap[rows] = clearance_at(rows, pose_theta1, pose_x, pose_y)
        touching = gap[rows] <= tolerance
        contact[rows[touching]] = t_next[touching]
        active[rows[touching]] = False
    raise RuntimeError("conservative advancement did not converge")  # pragma: no cover
