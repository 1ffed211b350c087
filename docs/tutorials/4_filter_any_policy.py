"""
Filtering any policy
====================

``SafetyFilter`` wraps anything with SB3's ``predict``: here a policy written in a few lines that drives
straight at the target, through whatever is in the way. Unfiltered it collides; filtered, every step it
takes is certified collision-free, and where it keeps pushing into an obstacle it is held (a stall).
"""

import gymnasium as gym
import numpy as np

from arm_nav_baselines import SafetyFilter
from arm_nav_baselines.policy import BatchedPolicy
from arm_nav_env import EnvParams, unpack_observation
from arm_nav_env.scenario import FAMILIES
from arm_nav_harness.evaluation import run_episodes


class StraightAtTheTarget(BatchedPolicy):
    """Full speed along the straight line to the target."""

    def __init__(self, params: EnvParams) -> None:
        self.max_obstacles = params.max_obstacles

    def predict_batch(self, batch, state, episode_start, deterministic):
        fields = unpack_observation(batch)
        return np.stack([fields.target_direction_x, fields.target_direction_y], axis=-1), state


env = gym.make("TwoLinkArmObstacles-v0")
params = env.unwrapped.params
scenarios = FAMILIES["random"].draw(
    np.random.default_rng(2), 40, l1=params.l1, l2=params.l2, singularity_margin=params.singularity_margin
)
for name, policy in {
    "straight": StraightAtTheTarget(params),
    "straight+filter": SafetyFilter.from_env(StraightAtTheTarget(params), env),
}.items():
    results = run_episodes(policy, scenarios)
    outcomes = [r.outcome for r in results]
    print(
        f"{name:16s}",
        {o: outcomes.count(o) for o in sorted(set(outcomes))},
        f"smallest clearance {min(r.min_clearance for r in results):.3f} m",
    )
