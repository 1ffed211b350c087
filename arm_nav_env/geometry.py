"""Planar geometry of the arm and its obstacles: clearances, R0, crossing times.

No gym or pygame. As in :mod:`arm_nav_env.kinematics`, each piece of math is a
compiled scalar function (``*_scalar``) that the step kernels call, and the
public function without the suffix is the same function as a numpy
generalised ufunc that broadcasts (obstacle arrays with the obstacle index
last meet states of one dimension fewer). Lengths in metres, times in seconds.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from arm_nav_env.compiled import INLINED, lazy_guvectorize, lazy_vectorize

Array = NDArray[np.float64]

_SCALAR = INLINED
_LEAF = {"cache": True, "inline": "always"}
"""Tiny helpers are inlined where they are called: compiling each on its own costs more at a cold start."""
_UFUNC = {"cache": True}


@njit(**_LEAF)
def norm_scalar(x: float, y: float) -> float:
    """``√(x² + y²)``."""
    return math.sqrt(x * x + y * y)


@njit(**_SCALAR)
def singularity_distance_scalar(theta2: float, l2: float) -> float:
    """``R0 = l2 |sin θ2|``: distance from the end-effector to the line of link 1.

    The arm is singular (fully stretched or folded back) where ``R0 = 0``.
    """
    return singularity_distance_of_sine_scalar(math.sin(theta2), l2)


@njit(**_LEAF)
def singularity_distance_of_sine_scalar(sin_theta2: float, l2: float) -> float:
    """``R0 = l2 |sin θ2|`` from ``sin θ2`` (where the caller has it already)."""
    return l2 * abs(sin_theta2)


def singularity_free_radii(l1: float, l2: float, margin: float) -> tuple[float, float]:
    """Radii ``(d_low, d_high)`` of the annulus of end-effector positions with ``R0 ≥ margin``.

    From ``|P|² = l1² + l2² − 2 l1 l2 cos θ2``, ``R0 ≥ margin`` holds exactly when
    ``|cos θ2| ≤ √(1 − (margin/l2)²)``. With ``margin = 0`` this is the reachable
    annulus ``|l1 − l2| ≤ |P| ≤ l1 + l2`` (erratum E6). ``ValueError`` unless
    ``0 ≤ margin < l2``. Plain Python: no kernel calls it, and compiled it cost every
    program's import (``EnvParams`` checks the margin with it) a compile or a cache load.
    """
    if not 0.0 <= margin < l2:
        raise ValueError(f"singularity_margin must satisfy 0 <= margin < l2 = {l2}, got {margin}")
    l1, l2, ratio = float(l1), float(l2), float(margin) / float(l2)
    cos_limit = math.sqrt(1.0 - ratio * ratio)  # ratio * ratio: what the compiled ``** 2`` computed
    base = l1 * l1 + l2 * l2
    spread = 2.0 * l1 * l2 * cos_limit
    return math.sqrt(max(base - spread, 0.0)), math.sqrt(base + spread)


def singularity_sine_floor(l2: float, margin: float) -> float:
    """The ``|sin θ2|`` at which ``R0 = l2 |sin θ2|`` equals ``margin``: no pose outside the margin has less."""
    return margin / l2


@njit(**_LEAF)
def closest_point_on_segment_scalar(
    ax: float, ay: float, bx: float, by: float, px: float, py: float, length: float
) -> tuple[float, float, float]:
    """``(x, y, λ)`` of the point ``A + λ (B − A)`` of segment AB closest to P, ``λ`` clamped to [0, 1].

    ``length`` is ``|B − A|`` if known (a link's length), else NaN.
    """
    dx, dy = bx - ax, by - ay
    length_squared = length * length if not math.isnan(length) else max(dx * dx + dy * dy, 1e-300)
    lam = ((px - ax) * dx + (py - ay) * dy) / length_squared
    lam = min(max(lam, 0.0), 1.0)
    return ax + lam * dx, ay + lam * dy, lam


@njit(**_SCALAR)
def segment_circle_gap_scalar(
    ax: float, ay: float, bx: float, by: float, cx: float, cy: float, radius: float, length: float
) -> tuple[float, float, float]:
    """Clearance ``|X* − c| − r`` of segment AB to the disk (c, r), and ``X* − c``.

    ``X*`` is the point of AB closest to c; ``X* − c`` points from the centre
    to it, the direction in which the segment gains clearance. ``length`` is
    ``|B − A|`` if known, else NaN. Returns ``(clearance, dx, dy)``.
    """
    closest_x, closest_y, _ = closest_point_on_segment_scalar(ax, ay, bx, by, cx, cy, length)
    dx, dy = closest_x - cx, closest_y - cy
    return norm_scalar(dx, dy) - radius, dx, dy


@njit(**_SCALAR)
def link_gaps_scalar(
    elbow_x: float,
    elbow_y: float,
    x: float,
    y: float,
    ox: float,
    oy: float,
    radius: float,
    l1: float,
    l2: float,
) -> tuple[float, float, float, float]:
    """``(link 1 clearance, link 2 clearance, x and y of X* − o)`` to the obstacle ``(o, r)``.

    Link 1 runs from the origin to the elbow, link 2 from the end-effector
    ``(x, y)`` to the elbow. Link 2's clearance is the paper's ``R_l``
    (erratum E7: a clearance, not a distance to the centre); ``X* − o`` runs
    from the centre to link 2's closest point. ``l1``, ``l2`` are the link
    lengths (NaN: measure them).
    """
    link1 = segment_circle_gap_scalar(0.0, 0.0, elbow_x, elbow_y, ox, oy, radius, l1)[0]
    link2, away_x, away_y = segment_circle_gap_scalar(x, y, elbow_x, elbow_y, ox, oy, radius, l2)
    return link1, link2, away_x, away_y


@njit(**_SCALAR)
def disk_entry_time_scalar(
    x: float, y: float, u1: float, u2: float, cx: float, cy: float, radius: float, t_max: float
) -> float:
    """First time ``t ∈ [0, t_max]`` at which ``P + u t`` is inside the disk (c, r); ``inf`` if never."""
    rel_x, rel_y = x - cx, y - cy
    c = rel_x * rel_x + rel_y * rel_y - radius * radius
    if c <= 0.0:
        return 0.0
    a = u1 * u1 + u2 * u2
    b = rel_x * u1 + rel_y * u2
    discriminant = b * b - a * c
    if a <= 0.0 or discriminant < 0.0 or b >= 0.0:
        return math.inf
    entry = (-b - math.sqrt(discriminant)) / a
    return max(entry, 0.0) if entry <= t_max else math.inf


@njit(**_SCALAR)
def annulus_exit_time_scalar(
    x: float, y: float, u1: float, u2: float, r_low: float, r_high: float, t_max: float
) -> float:
    """First time ``t ∈ [0, t_max]`` at which ``|P + u t|`` reaches ``r_low`` or ``r_high``; ``inf`` if never.

    The end-effector's radius along a straight line is smallest at the foot of
    the perpendicular from the origin and largest at an end, so both crossings
    follow from quadratics.
    """
    radius_squared = x * x + y * y
    outer_c = radius_squared - r_high * r_high
    inner_c = radius_squared - r_low * r_low
    if outer_c >= 0.0 or inner_c <= 0.0:
        return 0.0
    a = u1 * u1 + u2 * u2
    if a <= 0.0:
        return math.inf
    b = x * u1 + y * u2
    # Outer circle: the positive root of |P + u t|² = r_high²; inner: the smaller root, moving inwards.
    first = (-b + math.sqrt(b * b - a * outer_c)) / a
    inner_discriminant = b * b - a * inner_c
    if b < 0.0 and inner_discriminant >= 0.0:
        first = min(first, (-b - math.sqrt(inner_discriminant)) / a)
    return max(first, 0.0) if first <= t_max else math.inf


@njit(**_LEAF)
def segment_radius_range_scalar(ax: float, ay: float, bx: float, by: float) -> tuple[float, float]:
    """Smallest and largest distance ``(r_min, r_max)`` from the origin to a point of segment AB."""
    closest_x, closest_y, _ = closest_point_on_segment_scalar(ax, ay, bx, by, 0.0, 0.0, math.nan)
    return norm_scalar(closest_x, closest_y), max(norm_scalar(ax, ay), norm_scalar(bx, by))


@njit(**_LEAF)
def sin_theta2_at_radius_scalar(radius: float, l1: float, l2: float) -> float:
    """``|sin θ2|`` of the arm with its end-effector at distance ``radius`` from the base.

    From ``|P|² = l1² + l2² − 2 l1 l2 cos θ2``.
    """
    cos_theta2 = (l1 * l1 + l2 * l2 - radius * radius) / (2.0 * l1 * l2)
    return math.sqrt(max(1.0 - cos_theta2 * cos_theta2, 0.0))


@njit(**_SCALAR)
def smallest_sin_theta2_on_segment_scalar(
    ax: float, ay: float, bx: float, by: float, l1: float, l2: float
) -> float:
    """Smallest ``|sin θ2|`` while the end-effector runs along segment AB.

    ``|cos θ2|`` is monotone in ``|P|`` on either side of ``|P|² = l1² + l2²``,
    so over the segment's radius range the extreme lies at one of its ends.
    """
    r_min, r_max = segment_radius_range_scalar(ax, ay, bx, by)
    return min(sin_theta2_at_radius_scalar(r_min, l1, l2), sin_theta2_at_radius_scalar(r_max, l1, l2))


# -- the same functions, broadcasting over arrays ---------------------------------


@lazy_vectorize(["f8(f8, f8)"], **_UFUNC)
def norm(x, y):  # type: ignore[no-untyped-def]
    """``√(x² + y²)``; broadcasts."""
    return norm_scalar(x, y)


@lazy_vectorize(["f8(f8, f8)"], **_UFUNC)
def singularity_distance(theta2, l2):  # type: ignore[no-untyped-def]
    """``R0 = l2 |sin θ2|`` (:func:`singularity_distance_scalar`); broadcasts."""
    return singularity_distance_scalar(theta2, l2)


@lazy_guvectorize(
    ["void(f8, f8, f8, f8, f8, f8, f8, f8, f8[:], f8[:], f8[:])"],
    "(),(),(),(),(),(),(),()->(),(),()",
    **_UFUNC,
)
def _segment_circle_gap(ax, ay, bx, by, cx, cy, radius, length, gap, dx, dy):  # type: ignore[no-untyped-def]
    gap[0], dx[0], dy[0] = segment_circle_gap_scalar(ax, ay, bx, by, cx, cy, radius, length)


def segment_circle_gap(ax, ay, bx, by, cx, cy, radius, length=None):  # type: ignore[no-untyped-def]
    """``(clearance, dx, dy)`` of :func:`segment_circle_gap_scalar`; broadcasts."""
    return _segment_circle_gap(ax, ay, bx, by, cx, cy, radius, math.nan if length is None else length)


@lazy_guvectorize(
    ["void(f8, f8, f8, f8, f8, f8, f8, f8, f8, f8[:], f8[:], f8[:], f8[:])"],
    "(),(),(),(),(),(),(),(),()->(),(),(),()",
    **_UFUNC,
)
def _link_gaps(elbow_x, elbow_y, x, y, ox, oy, radius, l1, l2, link1, link2, away_x, away_y):  # type: ignore[no-untyped-def]
    link1[0], link2[0], away_x[0], away_y[0] = link_gaps_scalar(
        elbow_x, elbow_y, x, y, ox, oy, radius, l1, l2
    )


def link_gaps(elbow_x, elbow_y, x, y, ox, oy, radius, l1=None, l2=None):  # type: ignore[no-untyped-def]
    """``(link 1 clearance, link 2 clearance, x and y of X* − o)`` of :func:`link_gaps_scalar`; broadcasts."""
    return _link_gaps(
        elbow_x, elbow_y, x, y, ox, oy, radius, math.nan if l1 is None else l1, math.nan if l2 is None else l2
    )


def link_clearances(elbow_x, elbow_y, x, y, ox, oy, radius):  # type: ignore[no-untyped-def]
    """Clearances ``(link 1, link 2)`` of :func:`link_gaps`; broadcasts."""
    return link_gaps(elbow_x, elbow_y, x, y, ox, oy, radius)[:2]


@lazy_vectorize(["f8(f8, f8, f8, f8, f8, f8, f8, f8)"], **_UFUNC)
def disk_entry_time(x, y, u1, u2, cx, cy, radius, t_max):  # type: ignore[no-untyped-def]
    """:func:`disk_entry_time_scalar`; broadcasts."""
    return disk_entry_time_scalar(x, y, u1, u2, cx, cy, radius, t_max)


@lazy_vectorize(["f8(f8, f8, f8, f8, f8, f8, f8)"], **_UFUNC)
def annulus_exit_time(x, y, u1, u2, r_low, r_high, t_max):  # type: ignore[no-untyped-def]
    """:func:`annulus_exit_time_scalar`; broadcasts."""
    return annulus_exit_time_scalar(x, y, u1, u2, r_low, r_high, t_max)


def link1_blocked_turns(
    theta1: Any,
    target_theta1: Any,
    ox: Any,
    oy: Any,
    radius: Any,
    l1: float,
    xp: Any = np,
) -> tuple[Any, Any]:
    """Whether each obstacle blocks link 1's turn from ``theta1`` to ``target_theta1`` ``(counter-clockwise,
    clockwise)``; broadcasts, with numpy (``xp=np``) or torch (``xp=torch``) arrays.

    Link 1 runs from the shoulder to the elbow whatever θ2 is, so it can never cross the angles at which it
    would meet an obstacle in its reach: the sector ``|θ1 − φ| < β`` round the centre's bearing ``φ``, where
    ``β`` is where link 1's distance to the centre is ``r``: ``asin(r / d)`` while the tangent point lies on
    the link (``√(d² − r²) ≤ l1``), else where the elbow meets the circle, ``acos((d² + l1² − r²) /
    (2 d l1))``. An obstacle out of reach (``d ≥ l1 + r``) blocks nothing; one over the shoulder blocks
    everything. A way round that crosses no sector may still be shut by link 2; one that crosses any is shut.
    """
    two_pi = 2.0 * math.pi
    d = xp.hypot(ox, oy)
    tangent = xp.sqrt(xp.clip(d * d - radius * radius, 0.0, None))
    half_width = xp.where(
        tangent <= l1,
        xp.arcsin(xp.clip(radius / d, 0.0, 1.0)),
        xp.arccos(xp.clip((d * d + l1 * l1 - radius * radius) / (2.0 * d * l1), -1.0, 1.0)),
    )
    half_width = xp.where(d <= radius, math.pi, half_width)
    in_reach = d < l1 + radius
    # Bearings as counter-clockwise offsets from θ1, in [0, 2π).
    turn = xp.remainder(target_theta1 - theta1, two_pi)
    bearing = xp.remainder(xp.arctan2(oy, ox) - theta1, two_pi)
    clear_counter_clockwise = (bearing - half_width > turn) & (bearing + half_width < two_pi)
    clear_clockwise = (bearing + half_width < turn) & (bearing - half_width > 0.0)
    return in_reach & ~clear_counter_clockwise, in_reach & ~clear_clockwise
