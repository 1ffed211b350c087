"""Planar geometry of the arm and its obstacles: clearances, R0, crossing times.

Pure numpy, no gym or pygame; every function broadcasts over batches. Obstacle
arrays have the obstacle index last, so a state of shape ``S`` meets obstacles
of shape ``S + (M,)``. Lengths are in metres, times in seconds.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def norm(x: ArrayLike, y: ArrayLike) -> Array:
    """``√(x² + y²)``; several times faster than ``np.hypot`` on large arrays, exact enough at arm scales."""
    x = np.asarray(x)
    y = np.asarray(y)
    return np.sqrt(x * x + y * y)


def singularity_distance(theta2: ArrayLike, l2: float) -> Array:
    """``R0 = l2 |sin θ2|``: distance from the end-effector to the line of link 1.

    The arm is singular (fully stretched or folded back) where ``R0 = 0``.
    """
    return l2 * np.abs(np.sin(theta2))


def singularity_free_radii(l1: float, l2: float, margin: float) -> tuple[float, float]:
    """Radii ``(d_low, d_high)`` of the annulus of end-effector positions with ``R0 ≥ margin``.

    From ``|P|² = l1² + l2² − 2 l1 l2 cos θ2``, ``R0 ≥ margin`` holds exactly when
    ``|cos θ2| ≤ √(1 − (margin/l2)²)``. With ``margin = 0`` this is the reachable
    annulus ``|l1 − l2| ≤ |P| ≤ l1 + l2`` (erratum E6).
    """
    if not 0.0 <= margin < l2:
        raise ValueError(f"singularity_margin must satisfy 0 <= margin < l2 = {l2}, got {margin}")
    cos_limit = np.sqrt(1.0 - (margin / l2) ** 2)
    base = l1 * l1 + l2 * l2
    spread = 2.0 * l1 * l2 * cos_limit
    return float(np.sqrt(max(base - spread, 0.0))), float(np.sqrt(base + spread))


def closest_point_on_segment(
    ax: ArrayLike,
    ay: ArrayLike,
    bx: ArrayLike,
    by: ArrayLike,
    px: ArrayLike,
    py: ArrayLike,
    length: float | None = None,
) -> tuple[Array, Array, Array]:
    """Point ``A + λ (B − A)`` of segment AB closest to P, with ``λ`` clamped to [0, 1].

    ``length``, if given, is ``|B − A|`` (a link's length), which saves computing it.
    Returns ``(x, y, λ)``.
    """
    dx, dy = np.subtract(bx, ax), np.subtract(by, ay)
    length_squared = length * length if length is not None else np.maximum(dx * dx + dy * dy, 1e-300)
    lam = (np.subtract(px, ax) * dx + np.subtract(py, ay) * dy) / length_squared
    lam = np.minimum(np.maximum(lam, 0.0), 1.0)  # np.clip is several times slower on small arrays
    return ax + lam * dx, ay + lam * dy, lam


def segment_circle_gap(
    ax: ArrayLike,
    ay: ArrayLike,
    bx: ArrayLike,
    by: ArrayLike,
    cx: ArrayLike,
    cy: ArrayLike,
    radius: ArrayLike,
    length: float | None = None,
) -> tuple[Array, Array, Array]:
    """Clearance ``|X* − c| − r`` of segment AB to the disk (c, r), and ``X* − c``.

    ``X*`` is the point of AB closest to c; ``X* − c`` points from the centre
    to it, the direction in which the segment gains clearance. ``length`` is
    ``|B − A|`` if known. Returns ``(clearance, dx, dy)``.
    """
    closest_x, closest_y, _ = closest_point_on_segment(ax, ay, bx, by, cx, cy, length)
    dx, dy = closest_x - cx, closest_y - cy
    return norm(dx, dy) - radius, dx, dy


def link_gaps(
    elbow_x: ArrayLike,
    elbow_y: ArrayLike,
    x: ArrayLike,
    y: ArrayLike,
    ox: ArrayLike,
    oy: ArrayLike,
    radius: ArrayLike,
    l1: float | None = None,
    l2: float | None = None,
) -> tuple[Array, Array, Array, Array]:
    """``(link 1 clearance, link 2 clearance, x and y of X* − o)`` to each obstacle, shape of the broadcast.

    Link 1 runs from the origin to the elbow, link 2 from the end-effector
    ``(x, y)`` to the elbow. Link 2's clearance is the paper's ``R_l``
    (erratum E7: a clearance, not a distance to the centre); ``X* − o`` runs
    from each centre to link 2's closest point. ``l1``, ``l2``, if given, are
    the link lengths, which saves computing them.
    """
    link1 = segment_circle_gap(0.0, 0.0, elbow_x, elbow_y, ox, oy, radius, l1)[0]
    link2, away_x, away_y = segment_circle_gap(x, y, elbow_x, elbow_y, ox, oy, radius, l2)
    return link1, link2, away_x, away_y


def link_clearances(
    elbow_x: ArrayLike,
    elbow_y: ArrayLike,
    x: ArrayLike,
    y: ArrayLike,
    ox: ArrayLike,
    oy: ArrayLike,
    radius: ArrayLike,
) -> tuple[Array, Array]:
    """Clearances ``(link 1, link 2)`` of :func:`link_gaps`."""
    return link_gaps(elbow_x, elbow_y, x, y, ox, oy, radius)[:2]


def disk_entry_time(
    x: ArrayLike,
    y: ArrayLike,
    u1: ArrayLike,
    u2: ArrayLike,
    cx: ArrayLike,
    cy: ArrayLike,
    radius: ArrayLike,
    t_max: ArrayLike,
) -> Array:
    """First time ``t ∈ [0, t_max]`` at which ``P + u t`` is inside the disk (c, r); ``inf`` if never."""
    rel_x, rel_y = np.subtract(x, cx), np.subtract(y, cy)
    a = np.multiply(u1, u1) + np.multiply(u2, u2)
    b = rel_x * u1 + rel_y * u2
    c = rel_x * rel_x + rel_y * rel_y - np.multiply(radius, radius)
    discriminant = b * b - a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        entry = (-b - np.sqrt(discriminant)) / a
    entry = np.where(c <= 0.0, 0.0, entry)
    hit = (c <= 0.0) | ((discriminant >= 0.0) & (b < 0.0) & (entry <= t_max))
    return np.where(hit, np.maximum(entry, 0.0), np.inf)


def annulus_exit_time(
    x: ArrayLike,
    y: ArrayLike,
    u1: ArrayLike,
    u2: ArrayLike,
    r_low: float,
    r_high: float,
    t_max: ArrayLike,
) -> Array:
    """First time ``t ∈ [0, t_max]`` at which ``|P + u t|`` reaches ``r_low`` or ``r_high``; ``inf`` if never.

    The end-effector's radius along a straight line is smallest at the foot of
    the perpendicular from the origin and largest at an end, so both crossings
    follow from quadratics.
    """
    a = np.multiply(u1, u1) + np.multiply(u2, u2)
    b = np.multiply(x, u1) + np.multiply(y, u2)
    radius_squared = np.multiply(x, x) + np.multiply(y, y)
    with np.errstate(invalid="ignore", divide="ignore"):
        # Outer circle: the positive root of |P + u t|² = r_high².
        outer_c = radius_squared - r_high * r_high
        outer = (-b + np.sqrt(b * b - a * outer_c)) / a
        outer = np.where(outer_c >= 0.0, 0.0, outer)
        # Inner circle: the smaller root, reached only while moving inwards.
        inner_c = radius_squared - r_low * r_low
        inner_discriminant = b * b - a * inner_c
        inner = (-b - np.sqrt(inner_discriminant)) / a
        inner = np.where(inner_discriminant >= 0.0, inner, np.inf)
        inner = np.where(b < 0.0, inner, np.inf)
        inner = np.where(inner_c <= 0.0, 0.0, inner)
    first = np.fmin(np.where(a > 0.0, outer, np.inf), np.where(a > 0.0, inner, np.inf))
    first = np.where((outer_c >= 0.0) | (inner_c <= 0.0), 0.0, first)
    return np.where(first <= t_max, np.maximum(first, 0.0), np.inf)


def segment_radius_range(ax: ArrayLike, ay: ArrayLike, bx: ArrayLike, by: ArrayLike) -> tuple[Array, Array]:
    """Smallest and largest distance ``(r_min, r_max)`` from the origin to a point of segment AB."""
    closest_x, closest_y, _ = closest_point_on_segment(ax, ay, bx, by, 0.0, 0.0)
    return norm(closest_x, closest_y), np.maximum(norm(ax, ay), norm(bx, by))


def sin_theta2_at_radius(radius: ArrayLike, l1: float, l2: float) -> Array:
    """``|sin θ2|`` of the arm with its end-effector at distance ``radius`` from the base.

    From ``|P|² = l1² + l2² − 2 l1 l2 cos θ2``.
    """
    radius = np.asarray(radius, dtype=np.float64)
    cos_theta2 = (l1 * l1 + l2 * l2 - radius * radius) / (2.0 * l1 * l2)
    return np.sqrt(np.maximum(1.0 - cos_theta2 * cos_theta2, 0.0))


def smallest_sin_theta2_on_segment(
    ax: ArrayLike, ay: ArrayLike, bx: ArrayLike, by: ArrayLike, l1: float, l2: float
) -> Array:
    """Smallest ``|sin θ2|`` while the end-effector runs along segment AB.

    ``|cos θ2|`` is monotone in ``|P|`` on either side of ``|P|² = l1² + l2²``,
    so over the segment's radius range the extreme lies at one of its ends.
    """
    r_min, r_max = segment_radius_range(ax, ay, bx, by)
    return np.minimum(sin_theta2_at_radius(r_min, l1, l2), sin_theta2_at_radius(r_max, l1, l2))
