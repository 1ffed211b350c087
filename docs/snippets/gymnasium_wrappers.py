"""Gymnasium's wrappers on the single env, and its vector wrappers on the native vector env (NEXT_STEP)."""

import gymnasium as gym
import numpy as np

import arm_nav_env  # noqa: F401

env = gym.wrappers.RecordEpisodeStatistics(gym.make("TwoLinkArmObstacles-v0", scenario="paper-ex1"))
env = gym.wrappers.NormalizeObservation(gym.wrappers.ClipAction(env))
obs, info = env.reset(seed=0)
for _ in range(700):
    obs, reward, terminated, truncated, info = env.step(np.array([10.0, 0.0]))  # clipped to the box
    if terminated or truncated:
        break
print("single:", obs.shape, info["termination_reason"], "after", info["episode"]["l"], "steps")

# Gymnasium's vector wrappers expect the NEXT_STEP autoreset mode, the vector env's default.
envs = gym.make_vec("TwoLinkArmObstacles-v0", num_envs=4, vectorization_mode="vector_entry_point")
print("autoreset:", envs.metadata["autoreset_mode"])
envs = gym.wrappers.vector.RecordEpisodeStatistics(gym.wrappers.vector.NormalizeObservation(envs))
obs, info = envs.reset(seed=0)
envs.action_space.seed(0)
for _ in range(300):
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
print("vector:", obs.shape, "episodes ended:", len(envs.return_queue))
