"""Constructor arguments shared by the single and the vector env, validated once."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from arm_nav_env.dynamics import ArmModel, RewardWeights
from arm_nav_env.observation import OBSTACLE_CENTRE_BOUND, observation_bounds
from arm_nav_env.scenario import (
    PRESETS,
    RandomScenarioConfig,
    Scenario,
    random_scenarios,
    validate_scenario,
)

ScenarioSpec = str | Scenario
RENDER_MODES = ("human", "rgb_array")


@dataclass(frozen=True)
class EnvSettings:
    """Everything an env needs besides its state; build it with :meth:`create`."""

    model: ArmModel
    max_obstacles: int
    d_max: float
    enforce_assumption_1: bool
    random_config: RandomScenarioConfig
    reward_weights: RewardWeights
    scenario: ScenarioSpec
    render_mode: str | None

    @classmethod
    def create(
        cls,
        scenario: ScenarioSpec = "random",
        *,
        l1: float = 6.0,
        l2: float = 6.0,
        dt: float = 0.1,
        v_max: float = 1.0,
        max_obstacles: int = 8,
        min_random_obstacles: int = 1,
        max_random_obstacles: int = 4,
        d_max: float = 1.0,
        singularity_margin: float = 0.25,
        safety_margin: float = 0.25,
        collision_resolution: float = 0.05,
        enforce_assumption_1: bool = True,
        reward_weights: RewardWeights | dict[str, float] | None = None,
        render_mode: str | None = None,
    ) -> EnvSettings:
        """Validate the env's keyword arguments (see the env's docstring)."""
        model = ArmModel(
            l1=float(l1),
            l2=float(l2),
            dt=float(dt),
            v_max=float(v_max),
            singularity_margin=float(singularity_margin),
            safety_margin=float(safety_margin),
            collision_resolution=float(collision_resolution),
        )
        if not (isinstance(max_obstacles, int | np.integer) and max_obstacles >= 1):
            raise ValueError(f"max_obstacles must be an int >= 1, got {max_obstacles!r}")
        if not (math.isfinite(d_max) and d_max > 0.0):
            raise ValueError(f"d_max must be finite and > 0, got {d_max}")
        if max_random_obstacles > max_obstacles:
            raise ValueError(
                f"max_random_obstacles={max_random_obstacles} exceeds max_obstacles={max_obstacles}"
            )
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {RENDER_MODES} or None, got {render_mode!r}")
        if isinstance(reward_weights, dict):
            reward_weights = RewardWeights(**reward_weights)
        settings = cls(
            model=model,
            max_obstacles=int(max_obstacles),
            d_max=float(d_max),
            enforce_assumption_1=bool(enforce_assumption_1),
            random_config=RandomScenarioConfig(
                min_obstacles=int(min_random_obstacles), max_obstacles=int(max_random_obstacles)
            ),
            reward_weights=reward_weights or RewardWeights(),
            scenario="random",
            render_mode=render_mode,
        )
        return cls(**{**settings.__dict__, "scenario": settings.checked(scenario)})

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(low, high)`` of the observation space."""
        return observation_bounds(self.model, self.max_obstacles)

    def checked(self, spec: ScenarioSpec) -> ScenarioSpec:
        """Resolve a preset name and validate a :class:`Scenario` against the arm; ``"random"`` passes."""
        if isinstance(spec, str):
            if spec == "random":
                return spec
            if spec not in PRESETS:
                raise ValueError(
                    f"scenario must be 'random', a preset name {sorted(PRESETS)} or a Scenario, got {spec!r}"
                )
            spec = PRESETS[spec]
        if not isinstance(spec, Scenario):
            raise ValueError(
                f"scenario must be 'random', a preset name or a Scenario, got {type(spec).__name__}"
            )
        model = self.model
        validate_scenario(
            spec,
            l1=model.l1,
            l2=model.l2,
            singularity_margin=model.singularity_margin,
            max_obstacles=self.max_obstacles,
            enforce_assumption_1=self.enforce_assumption_1,
        )
        bound = OBSTACLE_CENTRE_BOUND * model.reach
        for index, (ox, oy, r) in enumerate(spec.obstacles):
            if max(abs(ox), abs(oy)) > bound or r > model.reach:
                raise ValueError(
                    f"scenario.obstacles[{index}]=({ox}, {oy}, {r}) lies outside the observation bounds: "
                    f"|ox|, |oy| <= {bound} m and r <= {model.reach} m"
                )
        if spec.target_radius > model.reach:
            raise ValueError(f"scenario.target_radius={spec.target_radius} exceeds l1 + l2 = {model.reach} m")
        return spec

    def draw(self, specs: Sequence[ScenarioSpec], rng: np.random.Generator) -> list[Scenario]:
        """Concrete scenarios for checked ``specs``; the random ones are drawn together from ``rng``."""
        random_rows = [i for i, spec in enumerate(specs) if not isinstance(spec, Scenario)]
        drawn = random_scenarios(
            rng,
            len(random_rows),
            l1=self.model.l1,
            l2=self.model.l2,
            singularity_margin=self.model.singularity_margin,
            config=self.random_config,
        )
        scenarios: list[Any] = list(specs)
        for row, scenario in zip(random_rows, drawn, strict=True):
            scenarios[row] = scenario
        return scenarios
