"""
Every policy against the ceiling on a small set
===============================================

``arm_nav_harness.evaluation.run_episodes`` runs any ``predict`` policy on a fixed list of scenarios
through the vector env. The planner plans every scenario once: whether it is solvable, and its optimal
time, the ceiling every other policy is measured against. ``arm-nav compare`` does this at scale; here
30 scenarios of the ``clutter`` family.
"""

import gymnasium as gym
import numpy as np

import arm_nav_env  # noqa: F401
from arm_nav_baselines import LyapunovPolicy, Planner, PlannerPolicy, SafetyFilter
from arm_nav_env.scenario import FAMILIES
from arm_nav_harness.evaluation import run_episodes

env = gym.make("TwoLinkArmObstacles-v0")  # the policies take their parameters from it
params = env.unwrapped.params
scenarios = FAMILIES["clutter"].draw(
    np.random.default_rng(0), 30, l1=params.l1, l2=params.l2, singularity_margin=params.singularity_margin
)
plans = Planner.from_env(env).plan_all(scenarios)
optimal = {i: plan.optimal_time for i, plan in enumerate(plans) if plan.solvable}
print(f"solvable: {len(optimal)} of {len(scenarios)}")

# %%
# Three policies on exactly the same scenarios: the paper's law, the law through the safety filter, and
# the planner itself.
policies = {
    "lyapunov": LyapunovPolicy.from_env(env),
    "lyapunov+filter": SafetyFilter.from_env(LyapunovPolicy.from_env(env), env),
    "planner": PlannerPolicy.from_env(env),
}
for name, policy in policies.items():
    results = run_episodes(policy, scenarios)
    reached = [i for i, r in enumerate(results) if r.outcome == "success" and i in optimal]
    ratios = [results[i].time / optimal[i] for i in reached]
    collisions = sum(r.outcome == "collision" for r in results)
    print(
        f"{name:16s} success among solvable {len(reached)}/{len(optimal)}, collisions {collisions}, "
        f"time / optimal (median) {np.median(ratios):.2f}"
    )
