"""Exact continuous collision detection for the arm's links over one control step.

Within a step the end-effector moves on the straight segment ``P(t) = P0 + u t``
(the exact flow of system (1)) and both links sweep continuously. The first
contact is found by **conservative advancement**: if every point of both links
moves at most ``V`` m/s over the rest of the step and the arm's smallest
clearance at time ``t`` is ``c``, nothing can touch before ``t + c / V``, so
the arm advances there and measures again. The sequence never jumps past a
contact, for any obstacle radius and any step length, and converges to the
first one; the step stops when the clearance falls to
:data:`CONTACT_TOLERANCE`. To need fewer rounds, each round also measures
guesses towards the predicted contact, and the arm moves on only as far as
the measured clearances certify (see :func:`first_contact_time`).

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

from arm_nav_env.geometry import norm, sin_theta2_at_radius, smallest_sin_theta2_on_segment
from arm_nav_env.kinematics import exact_flow

Array = NDArray[np.float64]

CONTACT_TOLERANCE = 1.0e-9
"""Clearance (m) at which the arm counts as touching an obstacle."""
MAX_ADVANCES = 1_000_000
"""Guards against a bug, never reached: advancement steps are at least ``tolerance / V`` long."""
SAMPLES = 32
"""Poses measured per arm and round."""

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


def step_speed_bound(
    x: Array, y: Array, u1: Array, u2: Array, t_end: Array, l1: float, l2: float, sin_floor: float
) -> Array:
    """A cheap bound on the speed of any point of either link over ``[0, t_end]``, ≥ :func:`link_speed_bound`.

    The end-effector's radius moves at most ``|u| t_end`` either way, ``|sin θ2|``
    is least at an end of a radius interval, and never below ``sin_floor``
    inside the singularity-free annulus the step stays in.
    """
    speed = norm(u1, u2)
    radius, reach = norm(x, y), speed * t_end
    sin_low = np.minimum(
        sin_theta2_at_radius(np.maximum(radius - reach, 0.0), l1, l2),
        sin_theta2_at_radius(radius + reach, l1, l2),
    )
    return speed / np.maximum(sin_low, sin_floor)


def first_contact_time(
    theta1: Array,
    x: Array,
    y: Array,
    u1: Array,
    u2: Array,
    t_end: Array,
    clearance: Array,
    end_clearance: Array,
    clearance_at: ClearanceAt,
    l1: float,
    l2: float,
    sin_floor: float,
    tolerance: float = CONTACT_TOLERANCE,
    samples: int = SAMPLES,
) -> Array:
    """First time in ``[0, t_end)`` at which the arm's clearance reaches ``tolerance``; ``inf`` if none.

    ``(θ1, x, y)`` is each arm's pose at ``t = 0`` with smallest clearance
    ``clearance`` (and ``end_clearance`` at ``t_end``); it holds the
    end-effector velocity ``u`` (shapes ``(N,)``). A contact exactly at
    ``t_end`` is left to the caller. ``sin_floor`` is the smallest
    ``|sin θ2|`` the step can reach (the singularity margin over ``l2``); it
    gives a cheap first bound so that arms far from every obstacle cost almost
    nothing.

    Each round measures ``samples`` poses per arm at once: the conservative
    advancement point, then points packed geometrically towards the contact
    predicted from the clearances seen so far. Every measured clearance ``c``
    at ``τ`` clears ``[τ − c/V, τ + c/V]``; the arm moves on to the last
    sample that this chain of cleared intervals reaches from the start, so a
    prediction can speed the search up but never let it skip a contact.
    """
    end_speed = norm(u1, u2)
    contact = np.where(clearance <= tolerance, 0.0, np.inf)
    # Only arms that could reach an obstacle within the step need advancing:
    # first by a cheap bound (the radius moves at most |u| t_end either way, and
    # |sin θ2| is least at an end of a radius interval), then by the step's own.
    cheap_speed = step_speed_bound(x, y, u1, u2, t_end, l1, l2, sin_floor)
    active = (clearance > tolerance) & (clearance <= cheap_speed * t_end)
    if not active.any():
        return contact
    rows = np.flatnonzero(active)
    zero = np.zeros(len(rows))
    speed = link_speed_bound(x[rows], y[rows], u1[rows], u2[rows], zero, t_end[rows], l1, l2)
    active[rows] = clearance[rows] < speed * t_end[rows]
    t = np.zeros_like(clearance)
    gap = clearance.copy()
    end_speed = np.maximum(end_speed, 1e-300)
    # The latest known pose in contact or beyond (a bracket of the contact), and the previous sample.
    bracket_t = np.where(end_clearance <= tolerance, t_end, np.inf)
    bracket_gap = np.where(end_clearance <= tolerance, end_clearance, np.nan)
    previous_t, previous_gap = np.full_like(t, np.nan), np.full_like(t, np.nan)
    for _ in range(MAX_ADVANCES):
        if not active.any():
            return contact
        rows = np.flatnonzero(active)
        t_now, gap_now, t_last = t[rows], gap[rows], t_end[rows]
        # No point moves slower than the end-effector, so nothing touches before gap / |u|:
        # the speed bound over that window alone gives the (tight) advancement step.
        near = np.minimum(t_now + gap_now / end_speed[rows], t_last)
        near_speed = link_speed_bound(x[rows], y[rows], u1[rows], u2[rows], t_now, near, l1, l2)
        far_speed = link_speed_bound(x[rows], y[rows], u1[rows], u2[rows], t_now, t_last, l1, l2)
        first = np.minimum(t_now + gap_now / near_speed, t_last)
        times = _sample_times(
            t_now, gap_now, first, t_last, far_speed, previous_t[rows], previous_gap[rows],
            bracket_t[rows], bracket_gap[rows], samples,
        )  # fmt: skip
        flat_rows = np.repeat(rows, samples)
        flat_t = times.reshape(-1)
        pose_theta1, _, pose_x, pose_y = exact_flow(
            theta1[flat_rows], x[flat_rows], y[flat_rows], u1[flat_rows], u2[flat_rows], flat_t, l1, l2
        )
        gaps = clearance_at(flat_rows, pose_theta1, pose_x, pose_y).reshape(len(rows), samples)
        # The chain of cleared intervals: sample k joins it if its interval starts
        # before the chain so far ends; sample 0 (the advancement point) always does.
        radius = gaps / far_speed[:, None]
        reach_so_far = np.maximum.accumulate(np.maximum(times + radius, first[:, None]), axis=1)
        chain_end = np.concatenate((first[:, None], reach_so_far[:, :-1]), axis=1)
        breaks = times - radius > chain_end
        breaks[:, 0] = False
        touching = gaps <= tolerance
        event = breaks | touching
        has_event = event.any(axis=1)
        at = np.where(has_event, event.argmax(axis=1), samples)
        index = np.arange(len(rows))
        # Contact: the first event is a touching sample that the chain reaches.
        hit = (
            has_event
            & touching[index, np.minimum(at, samples - 1)]
            & ~breaks[index, np.minimum(at, samples - 1)]
        )
        contact[rows[hit]] = times[index[hit], at[hit]]
        # Otherwise go on from the last sample in the chain.
        last = np.where(hit, 0, np.maximum(at - 1, 0))
        new_t, new_gap = times[index, last], gaps[index, last]
        previous_t[rows], previous_gap[rows] = t_now, gap_now
        # A sample inside an obstacle brackets the contact from above.
        behind = has_event & ~hit & (gaps[index, np.minimum(at, samples - 1)] <= tolerance)
        inside_t = times[index, np.minimum(at, samples - 1)]
        closer = behind & (inside_t < bracket_t[rows])
        bracket_t[rows[closer]] = inside_t[closer]
        bracket_gap[rows[closer]] = gaps[index[closer], np.minimum(at, samples - 1)[closer]]
        t[rows], gap[rows] = new_t, new_gap
        done = hit | (
            np.where(has_event, chain_end[index, np.minimum(at, samples - 1)], reach_so_far[:, -1]) >= t_last
        )
        active[rows[done]] = False
    raise RuntimeError("conservative advancement did not converge")  # pragma: no cover


def _sample_times(
    t: Array,
    gap: Array,
    first: Array,
    t_end: Array,
    speed: Array,
    previous_t: Array,
    previous_gap: Array,
    bracket_t: Array,
    bracket_gap: Array,
    samples: int,
) -> Array:
    """``(R, samples)`` increasing times: the advancement point first, then guesses.

    Where the clearance is falling, the contact is predicted on the line
    through the current clearance and the bracket (a pose in contact) if there
    is one, else the previous measurement, and the guesses run geometrically
    towards it with a ratio such that, if the prediction is right, each
    sample's cleared interval reaches the next one. Where it is not falling
    (or nothing is known yet), they are growing multiples of the advancement step.
    """
    step = first - t
    with np.errstate(invalid="ignore", divide="ignore"):
        slope_bracket = (gap - bracket_gap) / (bracket_t - t)
        slope_previous = (previous_gap - gap) / (t - previous_t)
        slope = np.where(np.isfinite(bracket_t) & (slope_bracket > 0), slope_bracket, slope_previous)
        falling = np.isfinite(slope) & (slope > 0)
        slope = np.where(falling, slope, speed)
        predicted = np.maximum(np.minimum(t + gap / slope, t_end), first)
        # Half the slope: room for a clearance that falls faster than the line predicts.
        ratio = np.clip((speed - 0.5 * slope) / (speed + 0.5 * slope), 0.2, 0.999)
    k = np.arange(1, samples)[None, :]
    towards = predicted[:, None] - (predicted - first)[:, None] * ratio[:, None] ** k
    growing = first[:, None] + step[:, None] * (1.5**k - 1.0)
    run = np.where(falling[:, None], towards, growing)
    times = np.concatenate((first[:, None], run), axis=1)
    return np.minimum(np.maximum.accumulate(times, axis=1), t_end[:, None])
