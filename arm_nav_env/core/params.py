"""The env's parameters: one frozen dataclass, validated field by field, that both shells take."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, make_dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arm_nav_env.core.layout import (
    CONSTANT,
    OBSTACLE_CENTRE_BOUND,
    REWARD,
    observation_bounds,
    observation_size,
)
from arm_nav_env.core.validation import boolean, real_number, whole_number
from arm_nav_env.geometry import singularity_free_radii
from arm_nav_env.scenario import (
    FAMILIES,
    PRESETS,
    RandomScenarioConfig,
    Scenario,
    ScenarioMixture,
    random_scenarios,
    validate_scenario,
)

Array = NDArray[np.float64]
ScenarioSpec = str | Scenario | ScenarioMixture | Mapping[str, float]

MAX_LINK_LENGTH = 1e4
"""Longest link, m: beyond it float32 observations lose the millimetres a step of the arm moves by."""
MAX_OBSTACLE_SLOTS = 256
"""Most obstacle slots an env may have (the observation grows by 7 entries a slot)."""
MAX_EPISODE_STEPS = 1000
"""Default episode limit: 100 s at ``dt = 0.1`` s, room for the paper's exponential approach (E8)."""


class _RewardWeightsMethods:
    """What :class:`RewardWeights` does besides holding its fields."""

    def __post_init__(self) -> None:
        for item in fields(self):  # type: ignore[arg-type]
            object.__setattr__(
                self, item.name, real_number(f"reward_weights.{item.name}", getattr(self, item.name))
            )

    @classmethod
    def coerce(cls, value: Any) -> Any:
        """A ``RewardWeights`` from itself, a mapping of some of its fields, or ``None`` (the defaults)."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if not isinstance(value, Mapping):
            raise ValueError(
                f"reward_weights must be a RewardWeights, a dict of its fields or None, got {value!r}"
            )
        known = set(REWARD.names)
        unknown = sorted(set(value) - known, key=str)
        if unknown:
            raise ValueError(f"reward_weights has unknown keys {unknown}; known: {sorted(known)}")
        return cls(**value)


def _reward_formula() -> str:
    """``reward = progress·Δdistance + success·[reached] − collision·[collided] − ...`` from the declaration."""
    text = ""
    for term in REWARD:
        negative = term.factor.startswith("−")
        factor = term.factor.removeprefix("−")
        product = term.name if factor == "1" else f"{term.name}·{factor}"
        text += (" − " if negative else " + ") + product if text else ("−" if negative else "") + product
    return f"reward = {text}"


RewardWeights = make_dataclass(
    "RewardWeights",
    [(term.name, float, field(default=term.default, metadata={"term": term})) for term in REWARD],
    bases=(_RewardWeightsMethods,),
    frozen=True,
)
RewardWeights.__module__ = __name__  # pickles by reference, as a class statement's would
RewardWeights.__doc__ = (
    "Weights of the named reward terms (:data:`~arm_nav_env.core.layout.REWARD`); every weighted term is\n"
    f"reported in ``info`` as ``reward_<name>``.\n\n``{_reward_formula()}``, defaults "
    + ", ".join(f"{term.name}={term.default:g}" for term in REWARD)
    + "."
)
REWARD_TERMS = tuple(f"reward_{name}" for name in REWARD.names)
"""The ``info`` keys of the weighted reward terms."""


def env_default(name: str) -> Any:
    """The default of :class:`EnvParams` field ``name``, for classes that take one of its fields (one place)."""
    return EnvParams.__dataclass_fields__[name].default


def as_params(params: Any, owner: str) -> EnvParams:
    """``params`` if it is an :class:`EnvParams`, the defaults for ``None``, else a ``ValueError`` naming ``owner``."""
    if params is None:
        return EnvParams()
    if not isinstance(params, EnvParams):
        raise ValueError(
            f"{owner} needs the env's EnvParams (or use {owner}.from_env(env)), got {type(params).__name__}"
        )
    return params


def params_of(env: Any) -> EnvParams:
    """The :class:`EnvParams` of a ``TwoLinkArmObstacles`` env (single or vector, wrapped or not), or a
    ``ValueError`` naming what was given instead (the policies' ``from_env``)."""
    params = getattr(getattr(env, "unwrapped", env), "params", None)
    if not isinstance(params, EnvParams):
        raise ValueError(
            "from_env needs a TwoLinkArmObstacles env (single or vector, wrapped or not), got "
            f"{type(getattr(env, 'unwrapped', env)).__name__}"
        )
    return params


@dataclass(frozen=True)
class EnvParams:
    """Everything an env needs besides its state: arm, control, scenarios, rewards, episode limit.

    This is the one constructor signature of the single and the vector env;
    each field is validated here, and a bad value raises ``ValueError`` naming
    the field and the rule.
    """

    scenario: ScenarioSpec = "random"
    """``"random"``, a scenario family's name (``clutter``, ``near-start``, ``tiny``, ``unassumed``), a
    mixture of families (``{name: weight}``, see ``ScenarioMixture``), a preset name (``paper-sim1``,
    ``paper-ex1``, ``paper-ex2``) or a ``Scenario``."""
    l1: float = 6.0
    """Length of link 1, m."""
    l2: float = 6.0
    """Length of link 2, m."""
    dt: float = 0.1
    """Control step, s."""
    v_max: float = 1.0
    """Largest end-effector speed, m/s; an action of norm 1 commands it (the paper's ``|v0|``)."""
    max_obstacles: int = 8
    """Obstacle slots in the observation."""
    min_random_obstacles: int = 1
    """Fewest obstacles of a random scenario."""
    max_random_obstacles: int = 4
    """Most obstacles of a random scenario."""
    singularity_margin: float = 0.25
    """The episode ends as singular when ``R0 = l2 |sin θ2|`` falls to this, m (> 0)."""
    safety_margin: float = 0.25
    """``info["cost"]`` is 1 and the proximity penalty applies within this clearance, m."""
    enforce_assumption_1: bool = True
    """Refuse obstacles with ``|o| ≤ l1 + r`` (the paper's Assumption 1)."""
    reward_weights: RewardWeights = field(default_factory=RewardWeights)
    """A ``RewardWeights`` or a dict of some of its fields."""
    max_episode_steps: int | None = MAX_EPISODE_STEPS
    """Steps after which an episode is truncated (``None``: never)."""

    def __post_init__(self) -> None:
        put = object.__setattr__  # a frozen dataclass stores its validated fields this way
        for name in ("l1", "l2", "dt", "v_max"):
            put(self, name, real_number(name, getattr(self, name), above=0.0))
        for name in ("l1", "l2"):
            if getattr(self, name) > MAX_LINK_LENGTH:
                raise ValueError(f"{name} must be <= {MAX_LINK_LENGTH:g} m, got {getattr(self, name)!r}")
        put(self, "singularity_margin", real_number("singularity_margin", self.singularity_margin, above=0.0))
        put(self, "safety_margin", real_number("safety_margin", self.safety_margin, minimum=0.0))
        singularity_free_radii(self.l1, self.l2, self.singularity_margin)  # margin < l2
        put(self, "max_obstacles", whole_number("max_obstacles", self.max_obstacles, minimum=1))
        if self.max_obstacles > MAX_OBSTACLE_SLOTS:
            raise ValueError(f"max_obstacles must be <= {MAX_OBSTACLE_SLOTS}, got {self.max_obstacles}")
        put(
            self,
            "min_random_obstacles",
            whole_number("min_random_obstacles", self.min_random_obstacles, minimum=0),
        )
        put(
            self,
            "max_random_obstacles",
            whole_number("max_random_obstacles", self.max_random_obstacles, minimum=0),
        )
        if self.min_random_obstacles > self.max_random_obstacles:
            raise ValueError(
                f"min_random_obstacles={self.min_random_obstacles} exceeds "
                f"max_random_obstacles={self.max_random_obstacles}"
            )
        if self.max_random_obstacles > self.max_obstacles:
            raise ValueError(
                f"max_random_obstacles={self.max_random_obstacles} exceeds max_obstacles={self.max_obstacles}"
            )
        put(self, "enforce_assumption_1", boolean("enforce_assumption_1", self.enforce_assumption_1))
        put(self, "reward_weights", RewardWeights.coerce(self.reward_weights))
        if self.max_episode_steps is not None:
            put(
                self,
                "max_episode_steps",
                whole_number("max_episode_steps", self.max_episode_steps, minimum=1),
            )
        step_length = self.v_max * self.dt
        if not (math.isfinite(step_length) and step_length <= 2.0 * self.reach):
            raise ValueError(
                f"v_max * dt = {step_length:g} m must be finite and at most the workspace's diameter "
                f"2 (l1 + l2) = {2.0 * self.reach:g} m"
            )
        put(self, "scenario", self.resolve(self.scenario))

    @property
    def reach(self) -> float:
        """Outer radius ``l1 + l2`` of the reachable annulus, m."""
        return self.l1 + self.l2

    @cached_property
    def safe_radii(self) -> tuple[float, float]:
        """Radii of the annulus where ``R0 > singularity_margin``."""
        return singularity_free_radii(self.l1, self.l2, self.singularity_margin)

    @cached_property
    def constants(self) -> Array:
        """The numbers the compiled step kernels read, in one float64 array: :data:`~.layout.CONSTANT`."""
        return np.array([constant.value(self) for constant in CONSTANT])

    @cached_property
    def random_config(self) -> RandomScenarioConfig:
        """Rules of random scenarios, scaled to the arm (Table I's 12 m reach is scale 1)."""
        return RandomScenarioConfig.for_arm(
            self.l1, self.l2, min_obstacles=self.min_random_obstacles, max_obstacles=self.max_random_obstacles
        )

    @cached_property
    def observation_size(self) -> int:
        """Length of the observation vector."""
        return observation_size(self.max_obstacles)

    def observation_bounds(self) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """``(low, high)`` of the observation space."""
        return observation_bounds(self.l1, self.l2, self.max_obstacles)

    def resolve(self, spec: Any, where: str = "scenario") -> ScenarioSpec:
        """A preset name resolved, a mixture built and a :class:`Scenario` validated against the arm;
        ``"random"`` and family names pass (a family that lifts Assumption 1 needs
        ``enforce_assumption_1=False``)."""
        if isinstance(spec, Mapping | list | tuple):
            spec = ScenarioMixture.of(spec, where)
        if isinstance(spec, ScenarioMixture) or (isinstance(spec, str) and spec in FAMILIES):
            lifted = not (
                spec.assumption_1 if isinstance(spec, ScenarioMixture) else FAMILIES[spec].assumption_1
            )
            if lifted and self.enforce_assumption_1:
                raise ValueError(
                    f"{where}={spec!r} draws obstacles that break Assumption 1; "
                    "pass enforce_assumption_1=False to allow them"
                )
            for name in spec.names if isinstance(spec, ScenarioMixture) else (spec,):
                config = self.random_config if name == "random" else FAMILIES[name].config(self.l1, self.l2)
                config.start_radii(self.l1, self.l2, self.singularity_margin)
                if config.most_obstacles > self.max_obstacles:
                    raise ValueError(
                        f"{where}: family {name!r} draws up to {config.most_obstacles} obstacles, more than "
                        f"max_obstacles={self.max_obstacles} observation slots"
                    )
            return spec
        if isinstance(spec, str):
            if spec not in PRESETS:
                raise ValueError(
                    f"{where} must be 'random', a family name {sorted(FAMILIES)}, a mixture "
                    f"{{family: weight}}, a preset name {sorted(PRESETS)} or a Scenario, got {spec!r}"
                )
            spec = PRESETS[spec]
        if not isinstance(spec, Scenario):
            raise ValueError(
                f"{where} must be 'random', a family name, a mixture, a preset name or a Scenario, "
                f"got {type(spec).__name__}"
            )
        validate_scenario(
            spec,
            l1=self.l1,
            l2=self.l2,
            singularity_margin=self.singularity_margin,
            max_obstacles=self.max_obstacles,
            enforce_assumption_1=self.enforce_assumption_1,
            name=where,
        )
        bound = OBSTACLE_CENTRE_BOUND * self.reach
        for index, (ox, oy, r) in enumerate(spec.obstacles):
            if max(abs(ox), abs(oy)) > bound or r > self.reach:
                raise ValueError(
                    f"{where}.obstacles[{index}]=({ox}, {oy}, {r}) lies outside the observation bounds: "
                    f"|ox|, |oy| <= {bound} m and r <= {self.reach} m"
                )
        if spec.target_radius > self.reach:
            raise ValueError(f"{where}.target_radius={spec.target_radius} exceeds l1 + l2 = {self.reach} m")
        return spec

    def draw(self, specs: Sequence[ScenarioSpec], rng: np.random.Generator) -> list[Scenario]:
        """Concrete scenarios for resolved ``specs``; the random ones are drawn together from ``rng``,
        family by family (a mixture's rows first draw their family)."""
        scenarios: list[Any] = list(specs)
        names: dict[int, str] = {}
        mixtures: dict[ScenarioMixture, list[int]] = {}
        for row, spec in enumerate(specs):
            if isinstance(spec, ScenarioMixture):
                mixtures.setdefault(spec, []).append(row)
            elif not isinstance(spec, Scenario):
                names[row] = str(spec)
        for mixture, rows in mixtures.items():
            names.update(zip(rows, mixture.choose(rng, len(rows)), strict=True))
        families: dict[str, list[int]] = {}
        for row in sorted(names):
            families.setdefault(names[row], []).append(row)
        for name, rows in families.items():
            config = self.random_config if name == "random" else FAMILIES[name].config(self.l1, self.l2)
            drawn = random_scenarios(
                rng,
                len(rows),
                l1=self.l1,
                l2=self.l2,
                singularity_margin=self.singularity_margin,
                config=config,
            )
            for row, scenario in zip(rows, drawn, strict=True):
                scenarios[row] = scenario
        return scenarios
