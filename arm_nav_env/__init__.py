"""arm_nav_env: the 2-link revolute arm of Prasad, Sharma and Vanualailai as a Gymnasium env.

Importing the package registers :data:`ENV_IDS`.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

import arm_nav_env.compiled  # noqa: F401  (first: a writable cache for the compiled kernels)
from arm_nav_env.core import MAX_EPISODE_STEPS, TERMINATION_REASONS, EnvParams, RewardWeights
from arm_nav_env.env import TwoLinkArmObstaclesEnv
from arm_nav_env.observation import ObservationFields, observation_size, unpack_observation
from arm_nav_env.scenario import (
    PRESETS,
    RandomScenarioConfig,
    Scenario,
    random_scenario,
    scenarios_from_json,
    scenarios_to_json,
    validate_scenario,
)
from arm_nav_env.vector_env import TwoLinkArmObstaclesVectorEnv

__version__ = "0.1.0"

ENV_IDS = ("TwoLinkArmObstacles-v0", "TwoLinkArmObstaclesGoal-v0")

# Both envs refuse a step or a frame before reset() and a step after the episode ended (ResetNeeded)
# themselves, so gym.make adds no OrderEnforcing: it repeated that check at every step (docs/benchmarks.md).

if ENV_IDS[0] not in registry:
    register(
        id=ENV_IDS[0],
        entry_point="arm_nav_env.env:TwoLinkArmObstaclesEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
        order_enforce=False,
        vector_entry_point="arm_nav_env.vector_env:TwoLinkArmObstaclesVectorEnv",
    )
if ENV_IDS[1] not in registry:
    register(
        id=ENV_IDS[1],
        entry_point="arm_nav_env.goal_env:TwoLinkArmObstaclesGoalEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
        order_enforce=False,
        vector_entry_point="arm_nav_env.goal_env:TwoLinkArmObstaclesGoalVectorEnv",
    )

__all__ = [
    "ENV_IDS",
    "MAX_EPISODE_STEPS",
    "PRESETS",
    "TERMINATION_REASONS",
    "EnvParams",
    "ObservationFields",
    "RandomScenarioConfig",
    "RewardWeights",
    "Scenario",
    "TwoLinkArmObstaclesEnv",
    "TwoLinkArmObstaclesVectorEnv",
    "observation_size",
    "random_scenario",
    "scenarios_from_json",
    "scenarios_to_json",
    "unpack_observation",
    "validate_scenario",
]
