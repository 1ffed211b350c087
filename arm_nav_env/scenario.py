"""Scenarios: start, target disk and circular obstacles; presets, random generation, validation.

No gym or pygame. A :class:`Scenario` is plain data (positions in metres) and knows
nothing of the arm; :func:`validate_scenario` checks it against an arm.
"""

from __future__ import annotations

import json
import math
import zlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from arm_nav_env.collision import CONTACT_TOLERANCE
from arm_nav_env.compiled import KERNEL_ONLY
from arm_nav_env.geometry import link_gaps_scalar, norm_scalar, singularity_free_radii
from arm_nav_env.kinematics import (
    elbow_position,
    elbow_position_scalar,
    inverse_kinematics,
    inverse_kinematics_scalar,
)

Point = tuple[float, float]
Obstacle = tuple[float, float, float]


def _is_real(value: Any) -> bool:
    """A real number: an int or a float (numpy's too), not a bool or a string."""
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )


def _numbers(field: str, value: Any, count: int, what: str) -> tuple[float, ...]:
    """``value`` as ``count`` finite floats, or a ``ValueError`` naming ``field``."""
    if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray) or len(value) != count:
        raise ValueError(f"scenario.{field} must be {what}, got {value!r}")
    if not all(_is_real(v) for v in value):
        raise ValueError(f"scenario.{field} must be {what}, got {value!r}")
    try:
        numbers = tuple(float(v) for v in value)
    except OverflowError:  # an int too large for a float
        raise ValueError(f"scenario.{field} must be finite, got a number too large for a float") from None
    if not all(math.isfinite(v) for v in numbers):
        raise ValueError(f"scenario.{field} must be finite, got {numbers}")
    return numbers


def _finite_point(field: str, value: Sequence[float]) -> Point:
    if type(value) is tuple and len(value) == 2:  # the common case, checked fast
        x, y = value
        if type(x) is float and type(y) is float and math.isfinite(x) and math.isfinite(y):
            return value
    x, y = _numbers(field, value, 2, "a pair (x, y) of numbers")
    return x, y


def _plain_obstacle(obstacle: Any) -> bool:
    """Whether ``obstacle`` is already a tuple of three finite floats with a positive radius."""
    if type(obstacle) is not tuple or len(obstacle) != 3:
        return False
    ox, oy, r = obstacle
    return (
        type(ox) is float
        and type(oy) is float
        and type(r) is float
        and math.isfinite(ox)
        and math.isfinite(oy)
        and math.isfinite(r)
        and r > 0.0
    )


@dataclass(frozen=True)
class Scenario:
    """One navigation task: the arm's end-effector goes from ``start`` into the target disk.

    Attributes:
        start: initial end-effector position ``(x, y)`` in m.
        target: centre ``(p1, p2)`` of the target disk in m.
        target_radius: radius ``r_T`` of the target disk in m (Table I: 0.2).
        obstacles: circular obstacles ``(ox, oy, r)`` in m.
    """

    start: Point
    target: Point
    target_radius: float = 0.2
    obstacles: tuple[Obstacle, ...] = ()

    def __post_init__(self) -> None:
        # Normalise to floats and tuples so that scenarios compare, hash and pickle cleanly.
        object.__setattr__(self, "start", _finite_point("start", self.start))
        object.__setattr__(self, "target", _finite_point("target", self.target))
        if not _is_real(self.target_radius):
            raise ValueError(f"scenario.target_radius must be a number, got {self.target_radius!r}")
        radius = float(self.target_radius)
        if not math.isfinite(radius) or radius <= 0.0:
            raise ValueError(f"scenario.target_radius must be finite and > 0, got {self.target_radius}")
        object.__setattr__(self, "target_radius", radius)
        obstacles = []
        for index, obstacle in enumerate(self.obstacles):
            if _plain_obstacle(obstacle):  # the common case, checked fast (random scenarios make many)
                obstacles.append(obstacle)
                continue
            ox, oy, r = _numbers(f"obstacles[{index}]", obstacle, 3, "a triple (ox, oy, r) of numbers")
            if r <= 0.0:
                raise ValueError(f"scenario.obstacles[{index}] radius must be > 0, got {r}")
            obstacles.append((ox, oy, r))
        object.__setattr__(self, "obstacles", tuple(obstacles))
        gap = math.dist(self.start, self.target)
        if gap <= radius:
            raise ValueError(
                f"scenario.start {self.start} lies inside the target disk "
                f"(distance {gap:.3f} m <= target_radius {radius} m): nothing to do"
            )

    @classmethod
    def _drawn(
        cls, start: Point, target: Point, target_radius: float, obstacles: tuple[Obstacle, ...]
    ) -> Scenario:
        """A scenario of the random sampler, whose values are already tuples of finite floats that pass every
        check of ``__post_init__`` (tested), built without repeating them: an autoreset pool builds
        thousands, and the checks were a fifth of drawing one."""
        scenario, assign = object.__new__(cls), object.__setattr__
        assign(scenario, "start", start)
        assign(scenario, "target", target)
        assign(scenario, "target_radius", target_radius)
        assign(scenario, "obstacles", obstacles)
        return scenario

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict: ``{"start": [x, y], "target": [x, y], "target_radius": r, "obstacles": [[ox, oy, r], ...]}``."""
        return {
            "start": list(self.start),
            "target": list(self.target),
            "target_radius": self.target_radius,
            "obstacles": [list(o) for o in self.obstacles],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Scenario:
        """Inverse of :meth:`to_dict`; ``target_radius`` and ``obstacles`` are optional."""
        if not isinstance(data, Mapping):
            raise ValueError(f"scenario must be an object with start and target, got {data!r}")
        unknown = set(data) - {"start", "target", "target_radius", "obstacles"}
        if unknown:
            raise ValueError(f"scenario has unknown fields {sorted(unknown)}")
        for field in ("start", "target"):
            if field not in data:
                raise ValueError(f"scenario.{field} is missing")
        obstacles = data.get("obstacles", ())
        if isinstance(obstacles, str | bytes) or not isinstance(obstacles, Sequence):
            raise ValueError(f"scenario.obstacles must be a list of (ox, oy, r), got {obstacles!r}")
        return cls(
            start=data["start"],
            target=data["target"],
            target_radius=data.get("target_radius", 0.2),
            obstacles=tuple(obstacles),
        )


def scenarios_to_json(scenarios: Iterable[Scenario]) -> str:
    """Serialise scenarios as ``{"format": "arm-nav-scenarios/1", "scenarios": [...]}``."""
    body = {"format": SCENARIO_FORMAT, "scenarios": [s.to_dict() for s in scenarios]}
    return json.dumps(body, indent=1)


def scenarios_from_json(text: str, source: str = "scenario file") -> list[Scenario]:
    """Parse the format written by :func:`scenarios_to_json`; a bare list of scenarios works too.

    Errors are ``ValueError`` naming ``source``, the entry's index and the field.
    """
    try:
        body = json.loads(text.removeprefix("\ufeff"))  # a UTF-8 byte order mark, as some editors write
    except json.JSONDecodeError as error:
        raise ValueError(f"{source} is not JSON: {error}") from None
    except RecursionError:
        raise ValueError(f"{source} is nested too deeply to be a scenario file") from None
    except ValueError as error:  # e.g. an integer of more digits than Python converts
        raise ValueError(f"{source} is not a scenario file: {error}") from None
    if isinstance(body, dict):
        if body.get("format") != SCENARIO_FORMAT:
            raise ValueError(f"{source}: format must be {SCENARIO_FORMAT!r}, got {body.get('format')!r}")
        body = body.get("scenarios")
    if not isinstance(body, list):
        raise ValueError(f"{source} must hold a list of scenarios")
    if not body:
        raise ValueError(f"{source} holds no scenarios")
    scenarios = []
    for index, item in enumerate(body):
        try:
            scenarios.append(Scenario.from_dict(item))
        except ValueError as error:
            raise ValueError(f"{source}: scenarios[{index}]: {error}") from None
    return scenarios


def read_scenario_file(path: str | Path) -> list[Scenario]:
    """The scenarios of a JSON file (:func:`scenarios_from_json`), or a ``ValueError`` naming the file."""
    path = Path(path)
    if not path.exists():
        raise ValueError(f"scenario file {path} does not exist")
    if not path.is_file():
        raise ValueError(f"scenario file {path} is not a file")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"scenario file {path} is not text (UTF-8 JSON)") from None
    if not text.strip():
        raise ValueError(f"scenario file {path} is empty")
    return scenarios_from_json(text, source=f"scenario file {path}")


SCENARIO_FORMAT = "arm-nav-scenarios/1"

# Table I (Simulation 1) and Table II (Example 1) of the paper.
PAPER_SIM1 = Scenario(start=(6.0, 7.0), target=(8.0, -6.0))
PAPER_EX1 = Scenario(start=(8.0, -5.0), target=(5.0, 8.0), obstacles=((6.0, 4.0, 0.8),))
# Example 2's obstacles were "generated randomly" and are not printed in the paper:
# this set is ours, drawn once with the random generator's rules near the
# start-to-target line and frozen here.
PAPER_EX2 = Scenario(
    start=(-7.0, 8.0),
    target=(8.0, 7.0),
    obstacles=((-3.2, 8.9, 0.7), (1.0, 8.0, 0.8), (4.2, 8.3, 0.6), (-5.5, 5.6, 0.5)),
)
PRESETS: dict[str, Scenario] = {
    "paper-sim1": PAPER_SIM1,
    "paper-ex1": PAPER_EX1,
    "paper-ex2": PAPER_EX2,
}


def arm_clearance_at(point: Point, obstacles: Sequence[Obstacle], l1: float, l2: float) -> float:
    """Smallest clearance of either link to any obstacle with the end-effector at ``point``."""
    if not obstacles:
        return math.inf
    ox, oy, r = np.asarray(obstacles, dtype=np.float64).reshape(1, -1, 3).transpose(2, 0, 1).copy()
    clearances = np.empty(ox.shape)
    _arm_clearances(np.array([[point]], dtype=np.float64), ox, oy, r, l1, l2, clearances)
    return float(clearances.min())


def in_link1_reach(obstacle: Obstacle, l1: float) -> bool:
    """Whether link 1 can touch the obstacle ``(x, y, r)``: its centre within ``l1 + r`` of the shoulder, the
    obstacles Assumption 1 rules out."""
    ox, oy, r = obstacle
    return math.hypot(ox, oy) <= l1 + r


def validate_scenario(
    scenario: Scenario,
    *,
    l1: float,
    l2: float,
    singularity_margin: float,
    max_obstacles: int,
    enforce_assumption_1: bool = True,
    name: str = "scenario",
) -> None:
    """Raise ``ValueError`` naming the field and the rule if ``scenario`` does not suit the arm.

    Rules: at most ``max_obstacles`` obstacles; Assumption 1, ``|o_l| > l1 + r_l``
    (unless ``enforce_assumption_1`` is false); start and target inside the
    reachable annulus ``|l1 − l2| ≤ |P| ≤ l1 + l2`` and at least
    ``singularity_margin`` away from the singular configurations (``R0``); the arm
    collision-free with the end-effector at the start and at the target.
    Messages name the field as ``{name}.field`` (``scenario[3].start`` in a batch).
    """
    if len(scenario.obstacles) > max_obstacles:
        raise ValueError(
            f"{name}.obstacles has {len(scenario.obstacles)} obstacles, more than "
            f"max_obstacles={max_obstacles} observation slots"
        )
    if enforce_assumption_1:
        for index, (ox, oy, r) in enumerate(scenario.obstacles):
            if in_link1_reach((ox, oy, r), l1):
                raise ValueError(
                    f"{name}.obstacles[{index}]=({ox}, {oy}, {r}) breaks Assumption 1: "
                    f"|o| = {math.hypot(ox, oy):.3f} m must exceed l1 + r = {l1 + r:.3f} m "
                    "(pass enforce_assumption_1=False to allow it)"
                )
    reach_low, reach_high = abs(l1 - l2), l1 + l2
    safe_low, safe_high = singularity_free_radii(l1, l2, singularity_margin)
    for field, point in (("start", scenario.start), ("target", scenario.target)):
        radius = math.hypot(*point)
        if not reach_low <= radius <= reach_high:
            raise ValueError(
                f"{name}.{field}={point} is unreachable: |P| = {radius:.3f} m is outside the "
                f"reachable annulus [{reach_low:.3f}, {reach_high:.3f}] m"
            )
        if not safe_low < radius < safe_high:
            raise ValueError(
                f"{name}.{field}={point} is too near a singularity: R0 < singularity_margin="
                f"{singularity_margin} m (|P| must lie in ({safe_low:.3f}, {safe_high:.3f}) m)"
            )
        clearance = arm_clearance_at(point, scenario.obstacles, l1, l2)
        if not clearance > CONTACT_TOLERANCE:  # the env's own contact rule
            raise ValueError(
                f"{name}.{field}={point} puts the arm in collision with an obstacle: its clearance "
                f"{clearance:.3g} m must exceed the contact tolerance {CONTACT_TOLERANCE:g} m"
            )


@dataclass(frozen=True)
class RandomScenarioConfig:
    """Rules for :func:`random_scenario` (lengths in m)."""

    min_obstacles: int = 1
    max_obstacles: int = 4
    obstacle_radius: tuple[float, float] = (0.4, 1.0)
    min_start_target_distance: float = 4.0
    edge_margin: float = 0.75
    """Start and target keep this far inside the singularity-free annulus."""
    arm_clearance: float = 0.3
    """Smallest clearance of the arm to every obstacle at start and at target."""
    path_offset: float = 0.6
    """The first obstacle's centre lies within this fraction of its radius of the straight path."""
    target_radius: float = 0.2
    assumption_1_spare: float = 0.05
    """Obstacle centres satisfy ``|o| > l1 + r + assumption_1_spare`` (with ``assumption_1``)."""
    assumption_1: bool = True
    """Keep every obstacle out of link 1's reach (the paper's Assumption 1); false lifts it."""
    inner_obstacles: int = 0
    """Extra obstacles with their centre within link 1's reach, ``|o| ≤ l1 + r`` (needs ``assumption_1=False``)."""
    near_start_clearance: tuple[float, float] | None = None
    """If set, one extra obstacle whose clearance to the arm at the start lies in this range."""

    @classmethod
    def for_arm(cls, l1: float, l2: float, **changes: Any) -> RandomScenarioConfig:
        """The default rules scaled to an arm of reach ``l1 + l2`` (Table I's 12 m is scale 1)."""
        scale = (l1 + l2) / 12.0
        base = cls()
        scaled = {
            "obstacle_radius": (base.obstacle_radius[0] * scale, base.obstacle_radius[1] * scale),
            "min_start_target_distance": base.min_start_target_distance * scale,
            "edge_margin": base.edge_margin * scale,
            "arm_clearance": base.arm_clearance * scale,
            "target_radius": base.target_radius * scale,
            "assumption_1_spare": base.assumption_1_spare * scale,
        }
        for key in ("obstacle_radius", "near_start_clearance"):  # lengths given for the 12 m arm
            if changes.get(key) is not None:
                low, high = changes.pop(key)
                scaled[key] = (low * scale, high * scale)
        return cls(**{**scaled, **changes})

    def start_radii(self, l1: float, l2: float, singularity_margin: float) -> tuple[float, float]:
        """The radii between which starts and targets are drawn (``edge_margin`` inside the singularity-free
        annulus), or a ``ValueError`` if the arm leaves no room there."""
        safe_low, safe_high = singularity_free_radii(l1, l2, singularity_margin)
        radius_low, radius_high = safe_low + self.edge_margin, safe_high - self.edge_margin
        if not radius_low < radius_high:
            raise ValueError(
                f"random scenarios need room for starts and targets: singularity_margin={singularity_margin} "
                f"with l1={l1}, l2={l2} leaves the annulus ({safe_low:.3f}, {safe_high:.3f}) m, narrower than "
                f"twice the edge margin {self.edge_margin:.3f} m"
            )
        return radius_low, radius_high

    @property
    def most_obstacles(self) -> int:
        """The most obstacles a scenario drawn by these rules can have (the count's range plus the extras)."""
        return self.max_obstacles + self.inner_obstacles + (self.near_start_clearance is not None)

    def __post_init__(self) -> None:
        if not 0 <= self.min_obstacles <= self.max_obstacles:
            raise ValueError(
                f"obstacle count range must satisfy 0 <= min_obstacles <= max_obstacles, "
                f"got ({self.min_obstacles}, {self.max_obstacles})"
            )
        low, high = self.obstacle_radius
        if not 0 < low <= high:
            raise ValueError(
                f"obstacle_radius range must satisfy 0 < low <= high, got {self.obstacle_radius}"
            )
        if self.inner_obstacles < 0 or (self.inner_obstacles and self.assumption_1):
            raise ValueError(
                f"inner_obstacles={self.inner_obstacles} must be >= 0, and > 0 only with assumption_1=False"
            )
        if self.near_start_clearance is not None:
            low, high = self.near_start_clearance
            if not 0 < low <= high:
                raise ValueError(
                    f"near_start_clearance range must satisfy 0 < low <= high, got {self.near_start_clearance}"
                )


@dataclass(frozen=True)
class ScenarioFamily:
    """A named, seeded distribution of scenarios: :func:`random_scenarios` under its own rules."""

    name: str
    description: str
    changes: Mapping[str, Any]
    """Fields of :class:`RandomScenarioConfig` that differ from the random family's, lengths for the 12 m arm."""

    def config(self, l1: float, l2: float) -> RandomScenarioConfig:
        """The family's rules scaled to an arm of reach ``l1 + l2``."""
        return RandomScenarioConfig.for_arm(l1, l2, **dict(self.changes))

    @property
    def assumption_1(self) -> bool:
        """Whether the family honours Assumption 1 (an env must set ``enforce_assumption_1=False`` if not)."""
        return bool(self.changes.get("assumption_1", True))

    def draw(
        self, rng: np.random.Generator, count: int, *, l1: float, l2: float, singularity_margin: float
    ) -> list[Scenario]:
        """``count`` scenarios of the family from ``rng``."""
        return random_scenarios(
            rng, count, l1=l1, l2=l2, singularity_margin=singularity_margin, config=self.config(l1, l2)
        )


FAMILIES: dict[str, ScenarioFamily] = {
    family.name: family
    for family in (
        ScenarioFamily(
            "random",
            "1–4 obstacles of radius 0.4–1 m honouring Assumption 1, one blocking the straight path",
            {},
        ),
        ScenarioFamily("clutter", "as random, with 5–8 obstacles", {"min_obstacles": 5, "max_obstacles": 8}),
        ScenarioFamily(
            "near-start",
            "random's obstacles plus one whose clearance to the arm at the start is 0.1–0.5 m",
            {"near_start_clearance": (0.1, 0.5)},
        ),
        ScenarioFamily(
            "tiny",
            "1–8 obstacles of radius 0.01–0.2 m (smaller than a step of 0.1 m)",
            {"min_obstacles": 1, "max_obstacles": 8, "obstacle_radius": (0.01, 0.2)},
        ),
        ScenarioFamily(
            "unassumed",
            "Assumption 1 lifted: random's obstacles anywhere in the workspace plus one centred within "
            "link 1's reach (|o| <= l1 + r)",
            {"assumption_1": False, "inner_obstacles": 1},
        ),
        ScenarioFamily(
            "unassumed-wide",
            "as unassumed, with obstacles of radius 0.15–1.4 m",
            {"assumption_1": False, "inner_obstacles": 1, "obstacle_radius": (0.15, 1.4)},
        ),
    )
}
"""The scenario families of ``arm-nav scenarios --family`` and ``arm-nav compare --family``."""


@dataclass(frozen=True)
class ScenarioMixture:
    """Random scenarios from several families: each episode draws its family with these probabilities.

    Built from a mapping ``{family name: weight}`` (``gym.make(..., scenario={"random": 2, "clutter": 1})``)
    or a sequence of names (equal weights). ``"random"`` in a mixture means the env's own random
    rules (so ``min_random_obstacles`` still applies to it).
    """

    names: tuple[str, ...]
    probabilities: tuple[float, ...]

    @classmethod
    def of(cls, value: Mapping[str, float] | Sequence[str], where: str = "scenario") -> ScenarioMixture:
        """A mixture from ``{name: weight}`` or ``[name, ...]``; ``ValueError`` naming ``where`` if invalid."""
        pairs = list(value.items()) if isinstance(value, Mapping) else [(name, 1.0) for name in value]
        if not pairs:
            raise ValueError(f"{where}: a scenario mixture needs at least one family, got none")
        names, weights = [], []
        for name, weight in pairs:
            if name not in FAMILIES:
                raise ValueError(f"{where}: mixture family must be one of {sorted(FAMILIES)}, got {name!r}")
            if name in names:
                raise ValueError(f"{where}: mixture family {name!r} is given twice")
            try:
                finite = _is_real(weight) and math.isfinite(weight) and weight >= 0
            except OverflowError:  # an int too large for a float
                finite = False
            if not finite:
                shown = (
                    repr(weight)
                    if len(repr(weight)) <= 40
                    else f"{repr(weight)[:20]}... ({len(repr(weight))} digits)"
                )
                raise ValueError(f"{where}[{name!r}] must be a finite weight >= 0, got {shown}")
            names.append(str(name))
            weights.append(float(weight))
        largest = max(weights)
        if largest <= 0:
            raise ValueError(f"{where}: mixture weights must not all be 0, got {dict(pairs)}")
        scaled = [weight / largest for weight in weights]  # the sum of huge weights would overflow
        return cls(tuple(names), tuple(weight / sum(scaled) for weight in scaled))

    @property
    def assumption_1(self) -> bool:
        """Whether every family of the mixture honours Assumption 1."""
        return all(FAMILIES[name].assumption_1 for name in self.names)

    def choose(self, rng: np.random.Generator, count: int) -> list[str]:
        """The family of each of ``count`` scenarios, drawn from ``rng``."""
        picks = rng.choice(len(self.names), size=count, p=np.array(self.probabilities))
        return [self.names[index] for index in picks]


def family_rng(seed: int, name: str) -> np.random.Generator:
    """The generator of family ``name``'s seeded set: ``random`` draws from ``seed`` itself, the others
    from ``(seed, crc32(name))``, so a family's set does not depend on which others are drawn.

    ``EnvParams(...).draw([name] * count, family_rng(seed, name))`` is the set; ``arm-nav compare``,
    ``arm-nav scenarios`` and training's evaluation sets all draw it so.
    """
    return np.random.default_rng(seed if name == "random" else [seed, zlib.crc32(name.encode())])


def family(name: str) -> ScenarioFamily:
    """The family called ``name``, or a ``ValueError`` listing the known ones."""
    if name not in FAMILIES:
        raise ValueError(f"scenario family must be one of {sorted(FAMILIES)}, got {name!r}")
    return FAMILIES[name]


@njit(cache=True)
def _arm_clearances(
    points: np.ndarray, ox: np.ndarray, oy: np.ndarray, r: np.ndarray, l1: float, l2: float, out: np.ndarray
) -> None:
    """Smallest clearance of either link to obstacle ``(ox, oy, r)[i, j]`` (each ``(k, m)``) with the
    end-effector at ``points[i, j]`` (``(k, m, 2)``, or ``(k, 1, 2)``: one point per row), into ``out[i, j]``.

    The sampler's candidates are tested here in one compiled pass (the same scalar
    functions as the broadcasting ``inverse_kinematics``, ``elbow_position`` and
    ``link_clearances``, so the same numbers), not in a dozen array calls.
    """
    rows, columns = ox.shape
    shared = points.shape[1] == 1
    for i in range(rows):
        for j in range(columns):
            point = 0 if shared else j
            out[i, j] = _arm_clearance(
                points[i, point, 0], points[i, point, 1], ox[i, j], oy[i, j], r[i, j], l1, l2
            )


@njit(**KERNEL_ONLY)
def _arm_clearance(x: float, y: float, ox: float, oy: float, r: float, l1: float, l2: float) -> float:
    """Smallest clearance of either link to the obstacle ``(ox, oy, r)`` with the end-effector at ``(x, y)``."""
    theta1, _ = inverse_kinematics_scalar(x, y, l1, l2, math.nan)
    elbow_x, elbow_y = elbow_position_scalar(theta1, l1)
    link1, link2, _, _ = link_gaps_scalar(elbow_x, elbow_y, x, y, ox, oy, r, math.nan, math.nan)
    return min(link1, link2)


def _uniform_between(rng: np.random.Generator, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """``rng.uniform(low, high)`` for arrays of bounds, drawn the way numpy draws it (``low + (high − low) · U``
    with ``U = rng.random()``, the same numbers from the same stream) without its slow broadcasting path."""
    return low + (high - low) * rng.random(np.shape(low))


@njit(**KERNEL_ONLY)
def _obstacle_fits(
    ox: float, oy: float, r: float, start_x: float, start_y: float, target_x: float, target_y: float,
    assumption_1: bool, spare: float, arm_clearance: float, l1: float, l2: float,
) -> bool:  # fmt: skip
    """Whether one obstacle keeps Assumption 1 with ``spare`` (when ``assumption_1``) and leaves the arm
    ``arm_clearance`` with the end-effector at the start and at the target."""
    if assumption_1 and not norm_scalar(ox, oy) > l1 + r + spare:
        return False
    return (
        _arm_clearance(start_x, start_y, ox, oy, r, l1, l2) >= arm_clearance
        and _arm_clearance(target_x, target_y, ox, oy, r, l1, l2) >= arm_clearance
    )


@njit(cache=True)
def _obstacles_fit(
    ox: np.ndarray, oy: np.ndarray, r: np.ndarray, start: np.ndarray, target: np.ndarray, assumption_1: bool,
    spare: float, arm_clearance: float, l1: float, l2: float, fits: np.ndarray,
) -> None:  # fmt: skip
    """:func:`_obstacle_fits` of each obstacle ``(ox, oy, r)[i, j]`` with the points ``start[i, j]`` and
    ``target[i, j]`` (points ``(k, m, 2)``, or ``(k, 1, 2)``: one per row), into ``fits[i, j]``."""
    rows, columns = ox.shape
    s, t = int(start.shape[1] > 1), int(target.shape[1] > 1)  # 0 where a row has one point
    for i in range(rows):
        for j in range(columns):
            fits[i, j] = _obstacle_fits(
                ox[i, j], oy[i, j], r[i, j], start[i, s * j, 0], start[i, s * j, 1], target[i, t * j, 0],
                target[i, t * j, 1], assumption_1, spare, arm_clearance, l1, l2,
            )  # fmt: skip


@njit(**KERNEL_ONLY)
def _path_blockers(
    starts: np.ndarray, targets: np.ndarray, r: np.ndarray, along: np.ndarray, offset: np.ndarray,
    counts: np.ndarray, min_distance: float, assumption_1: bool, spare: float, arm_clearance: float, l1: float,
    l2: float, start: np.ndarray, target: np.ndarray, blocking: np.ndarray, found: np.ndarray,
) -> None:  # fmt: skip
    """The path blocker of each row: from candidate ``j``'s start and target ``(k, c, 2)``, the obstacle of
    radius ``r`` at ``along`` of the segment and ``offset · r`` beside it; the first candidate whose ends
    are ``min_distance`` apart and whose obstacle fits (any obstacle where the row has ``counts`` 0).
    Writes ``start``, ``target`` ``(k, 2)``, the blocker ``(x, y, r)`` ``(k, 3)`` and ``found`` (all
    False on entry) per row (candidate 0 where none fits). The caller allocates them: an allocation
    here compiles numba's array constructors, a quarter of a second of every cold start."""
    rows, columns = r.shape
    for i in range(rows):
        for j in range(columns):  # the first that fits, else candidate 0 (then the row draws again)
            gap_x, gap_y = targets[i, j, 0] - starts[i, j, 0], targets[i, j, 1] - starts[i, j, 1]
            length = math.sqrt(gap_x * gap_x + gap_y * gap_y)
            blocker_x = starts[i, j, 0] + along[i, j] * gap_x + offset[i, j] * r[i, j] * (-gap_y / length)
            blocker_y = starts[i, j, 1] + along[i, j] * gap_y + offset[i, j] * r[i, j] * (gap_x / length)
            fits = length >= min_distance and (
                counts[i] == 0
                or _obstacle_fits(
                    blocker_x, blocker_y, r[i, j], starts[i, j, 0], starts[i, j, 1], targets[i, j, 0],
                    targets[i, j, 1], assumption_1, spare, arm_clearance, l1, l2,
                )
            )  # fmt: skip
            if fits or j == 0:
                start[i, 0], start[i, 1] = starts[i, j, 0], starts[i, j, 1]
                target[i, 0], target[i, 1] = targets[i, j, 0], targets[i, j, 1]
                blocking[i, 0], blocking[i, 1], blocking[i, 2] = blocker_x, blocker_y, r[i, j]
            if fits:
                found[i] = True
                break


@njit(**KERNEL_ONLY)
def _first_fitting(
    others: np.ndarray, start: np.ndarray, target: np.ndarray, needed: np.ndarray, assumption_1: bool,
    spare: float, arm_clearance: float, l1: float, l2: float, picks: np.ndarray, enough: np.ndarray,
) -> None:  # fmt: skip
    """Per row of candidates ``others`` ``(k, m, 3)``, the indices of the first ``needed[i]`` that fit
    (:func:`_obstacle_fits` with the row's ``start`` and ``target``, each ``(k, 2)``) into ``picks`` (zeros
    on entry, ``(k, max(needed))``), in order, and into ``enough`` whether the row has that many.
    Candidates past the last one needed are not tested."""
    rows, columns = others.shape[0], others.shape[1]
    for i in range(rows):
        taken = 0
        for j in range(columns):
            if taken >= needed[i]:
                break
            if _obstacle_fits(
                others[i, j, 0], others[i, j, 1], others[i, j, 2], start[i, 0], start[i, 1], target[i, 0],
                target[i, 1], assumption_1, spare, arm_clearance, l1, l2,
            ):  # fmt: skip
                picks[i, taken] = j
                taken += 1
        enough[i] = taken >= needed[i]


@njit(cache=True)
def _round_fits(
    starts: np.ndarray, targets: np.ndarray, r: np.ndarray, along: np.ndarray, offset: np.ndarray,
    counts: np.ndarray, others: np.ndarray, needed: np.ndarray, min_distance: float, assumption_1: bool,
    spare: float, arm_clearance: float, l1: float, l2: float, start: np.ndarray, target: np.ndarray,
    blocking: np.ndarray, found: np.ndarray, picks: np.ndarray, enough: np.ndarray,
) -> None:  # fmt: skip
    """A round's tests in one compiled call (one entry for a program to compile, not two):
    :func:`_path_blockers`, then :func:`_first_fitting` of ``others`` between the chosen start and target."""
    _path_blockers(
        starts, targets, r, along, offset, counts, min_distance, assumption_1, spare, arm_clearance, l1, l2,
        start, target, blocking, found,
    )  # fmt: skip
    _first_fitting(others, start, target, needed, assumption_1, spare, arm_clearance, l1, l2, picks, enough)


def _extra_obstacles(
    rng: np.random.Generator,
    rows: int,
    candidates: int,
    config: RandomScenarioConfig,
    l1: float,
    l2: float,
    start: np.ndarray,
    target: np.ndarray,
    obstacles_fit: Any,
    *,
    inner: bool,
) -> tuple[np.ndarray, np.ndarray] | None:
    """Candidates ``(rows, candidates, 3)`` for the inner (within link 1's reach) or the near-start
    obstacles of ``config``, and which of them fit; ``None`` if ``config`` asks for none."""
    if (config.inner_obstacles == 0) if inner else (config.near_start_clearance is None):
        return None
    r_min, r_max = config.obstacle_radius
    r = rng.uniform(r_min, r_max, size=(rows, candidates))
    if inner:
        centre_radius = _uniform_between(rng, r + config.assumption_1_spare, l1 + r)
        angle = rng.uniform(-np.pi, np.pi, size=(rows, candidates))
        ox, oy = centre_radius * np.cos(angle), centre_radius * np.sin(angle)
        fitting = obstacles_fit(ox, oy, r, start[:, None, :], target[:, None, :])
    else:
        # Beside link 2 at the start, at a clearance drawn from the range, then measured for both links.
        low, high = config.near_start_clearance  # type: ignore[misc]
        theta1, _ = inverse_kinematics(start[:, 0], start[:, 1], l1, l2)
        elbow_x, elbow_y = elbow_position(theta1, l1)
        link_x, link_y = start[:, 0] - elbow_x, start[:, 1] - elbow_y
        length = np.hypot(link_x, link_y)
        along = rng.uniform(0.2, 1.0, size=(rows, candidates))
        side = rng.choice((-1.0, 1.0), size=(rows, candidates))
        gap = rng.uniform(low, high, size=(rows, candidates))
        offset = side * (r + gap) / length[:, None]
        ox = elbow_x[:, None] + along * link_x[:, None] - offset * link_y[:, None]
        oy = elbow_y[:, None] + along * link_y[:, None] + offset * link_x[:, None]
        near = np.empty(ox.shape)
        _arm_clearances(start[:, None, :], ox, oy, r, l1, l2, near)
        far_at_target = obstacles_fit(ox, oy, r, target[:, None, :], target[:, None, :])
        fitting = (near >= low) & (near <= high) & far_at_target
    return np.stack((ox, oy, r), axis=-1), fitting


def random_scenarios(
    rng: np.random.Generator,
    count: int,
    *,
    l1: float,
    l2: float,
    singularity_margin: float,
    config: RandomScenarioConfig = RandomScenarioConfig(),
    candidates: int = 32,
    max_rounds: int = 200,
) -> list[Scenario]:
    """Draw ``count`` scenarios that need avoidance, batched: one obstacle blocks the straight path.

    Start and target lie ``edge_margin`` inside the singularity-free annulus and
    at least ``min_start_target_distance`` apart; every obstacle satisfies
    Assumption 1 with ``assumption_1_spare`` and leaves the arm ``arm_clearance`` at
    both ends; the first one's centre lies within ``path_offset`` of its radius
    of the straight start-to-target segment. The count is uniform in
    ``[min_obstacles, max_obstacles]``. Rejection sampling runs on ``candidates``
    draws per scenario at once; rows that find none draw again.
    """
    sampler = _RandomScenarioSampler(rng, config, l1, l2, singularity_margin, candidates)
    scenarios: list[Scenario | None] = [None] * count
    pending = np.arange(count)
    for _ in range(max_rounds):
        if len(pending) == 0:
            break
        drawn, found = sampler.round(len(pending))
        for row, scenario in zip(found.tolist(), drawn, strict=True):
            scenarios[pending[row]] = scenario
        pending = np.delete(pending, found)
    if len(pending):
        raise ValueError(
            f"found no random scenario in {max_rounds} rounds of rejection sampling for l1={l1}, l2={l2}, "
            f"singularity_margin={singularity_margin} and {config.min_obstacles}-{config.max_obstacles} "
            "obstacles: lower max_random_obstacles or singularity_margin"
        )
    return scenarios  # type: ignore[return-value]


class _RandomScenarioSampler:
    """The rejection sampler of :func:`random_scenarios`: each round draws candidates for every pending row
    (in a fixed order of draws from ``rng``, so a seed gives the same scenarios)."""

    def __init__(
        self, rng: np.random.Generator, config: RandomScenarioConfig, l1: float, l2: float,
        singularity_margin: float, candidates: int,
    ) -> None:  # fmt: skip
        self.rng, self.config, self.l1, self.l2, self.candidates = rng, config, l1, l2, candidates
        self.radius_low, self.radius_high = config.start_radii(l1, l2, singularity_margin)
        # What Scenario would check of every scenario drawn, checked once (Scenario._drawn skips it).
        radius = config.target_radius
        if not (_is_real(radius) and math.isfinite(radius) and radius > 0):
            raise ValueError(f"config.target_radius must be finite and > 0, got {radius!r}")
        if not config.min_start_target_distance > radius:
            raise ValueError(
                f"config.min_start_target_distance={config.min_start_target_distance} must exceed "
                f"target_radius={radius}: a start inside the target disk leaves nothing to do"
            )
        self.target_radius = float(radius)

    def points(self, shape: tuple[int, ...]) -> np.ndarray:
        """Points uniform over the annulus' area."""
        radius = np.sqrt(self.rng.uniform(self.radius_low**2, self.radius_high**2, size=shape))
        angle = self.rng.uniform(-np.pi, np.pi, size=shape)
        points = np.empty((*shape, 2))
        np.multiply(radius, np.cos(angle), out=points[..., 0])
        np.multiply(radius, np.sin(angle), out=points[..., 1])
        return points

    def obstacles_fit(
        self, ox: np.ndarray, oy: np.ndarray, r: np.ndarray, start: np.ndarray, target: np.ndarray
    ) -> np.ndarray:
        """Assumption 1 with ``assumption_1_spare`` and the arm clear at both ends: obstacles ``(k, m)``, points
        ``(k, m, 2)`` or ``(k, 1, 2)``."""
        config, fits = self.config, np.empty(ox.shape, dtype=np.bool_)
        _obstacles_fit(
            ox, oy, r, start, target, config.assumption_1, config.assumption_1_spare, config.arm_clearance,
            self.l1, self.l2, fits,
        )  # fmt: skip
        return fits

    def draw_round(self, k: int) -> tuple[np.ndarray, ...]:
        """``(start, target, blocking, counts, found, others, picks, enough)`` for ``k`` rows.

        The path blocker: start, target and the obstacle near the straight path, drawn together (the first
        candidate where all three fit), the row's obstacle count, and whether a candidate fitted. The
        others: candidates ``(k, others, 3)`` anywhere Assumption 1 allows near the reachable disk, the
        first ``counts − 1`` of each row that fit between the chosen start and target
        (:func:`_first_fitting`), and whether it has that many. Everything is drawn first, blockers then
        others, then tested in one compiled call."""
        config, rng, candidates, l1, l2 = self.config, self.rng, self.candidates, self.l1, self.l2
        r_min, r_max = config.obstacle_radius
        starts, targets = self.points((k, candidates)), self.points((k, candidates))
        r = rng.uniform(r_min, r_max, size=(k, candidates))
        along = rng.uniform(0.25, 0.75, size=(k, candidates))
        offset = rng.uniform(-config.path_offset, config.path_offset, size=(k, candidates))
        counts = rng.integers(config.min_obstacles, config.max_obstacles + 1, size=k)
        start, target, blocking = np.empty((k, 2)), np.empty((k, 2)), np.empty((k, 3))
        found = np.zeros(k, dtype=np.bool_)
        needed = np.maximum(counts - 1, 0)
        other_count = candidates * max(config.max_obstacles, 1)
        other_r = rng.uniform(r_min, r_max, size=(k, other_count))
        centre_low = l1 + other_r if config.assumption_1 else other_r
        centre_radius = _uniform_between(rng, centre_low + config.assumption_1_spare, l1 + l2 + other_r)
        angle = rng.uniform(-np.pi, np.pi, size=(k, other_count))
        others = np.empty((k, other_count, 3))
        np.multiply(centre_radius, np.cos(angle), out=others[..., 0])
        np.multiply(centre_radius, np.sin(angle), out=others[..., 1])
        others[..., 2] = other_r
        picks, enough = np.zeros((k, int(needed.max())), dtype=np.int64), np.zeros(k, dtype=np.bool_)
        _round_fits(
            starts, targets, r, along, offset, counts, others, needed, config.min_start_target_distance,
            config.assumption_1, config.assumption_1_spare, config.arm_clearance, l1, l2, start, target,
            blocking, found, picks, enough,
        )  # fmt: skip
        return start, target, blocking, counts, found, others, picks, enough

    def round(self, k: int) -> tuple[list[Scenario], np.ndarray]:
        """One round for ``k`` pending rows: the scenarios found and the rows (of the ``k``) they are for."""
        config = self.config
        start, target, blocking, counts, complete, others, picks, enough = self.draw_round(k)
        needed = np.maximum(counts - 1, 0)
        complete &= enough
        extras = []
        for inner, wanted in ((True, config.inner_obstacles), (False, 1)):
            extra = _extra_obstacles(self.rng, k, self.candidates, config, self.l1, self.l2, start, target,
                                     self.obstacles_fit, inner=inner)  # fmt: skip
            if extra is not None:
                complete &= extra[1].sum(axis=1) >= wanted
                extras.append((extra, wanted))
        found = np.flatnonzero(complete)
        chosen = np.take_along_axis(others[found], picks[found][..., None], axis=1).tolist()
        # Python floats through tolist(): one conversion per array, not per number.
        starts, targets, blockers = start[found].tolist(), target[found].tolist(), blocking[found].tolist()
        scenarios = []
        for j, (row, count, more) in enumerate(
            zip(found.tolist(), counts[found].tolist(), needed[found].tolist(), strict=True)
        ):
            obstacles = [tuple(blockers[j])] if count > 0 else []
            obstacles += [tuple(obstacle) for obstacle in chosen[j][:more]]
            for (candidates_xyr, extra_fits), wanted in extras:
                picks = np.flatnonzero(extra_fits[row])[:wanted]
                obstacles += [tuple(candidates_xyr[row, pick].tolist()) for pick in picks]
            scenarios.append(
                Scenario._drawn(tuple(starts[j]), tuple(targets[j]), self.target_radius, tuple(obstacles))
            )
        return scenarios, found


def random_scenario(
    rng: np.random.Generator,
    *,
    l1: float,
    l2: float,
    singularity_margin: float,
    config: RandomScenarioConfig = RandomScenarioConfig(),
) -> Scenario:
    """One scenario of :func:`random_scenarios`."""
    return random_scenarios(rng, 1, l1=l1, l2=l2, singularity_margin=singularity_margin, config=config)[0]
