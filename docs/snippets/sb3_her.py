"""SB3 SAC with HerReplayBuffer on the goal env. HER samples only from episodes that have ended, so the
time limit must end one before learning starts: here 100 steps and learning_starts=200."""

import gymnasium as gym
import torch
from stable_baselines3 import SAC, HerReplayBuffer

import arm_nav_env  # noqa: F401  (registers TwoLinkArmObstaclesGoal-v0)

torch.set_num_threads(1)

env = gym.make("TwoLinkArmObstaclesGoal-v0", max_episode_steps=100)  # a TimeLimit of 100 steps (10 s)
model = SAC(
    "MultiInputPolicy",
    env,
    replay_buffer_class=HerReplayBuffer,
    replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
    learning_starts=200,
    seed=0,
    verbose=0,
)
model.learn(400)
print("HER:", model.num_timesteps, "steps,", model.replay_buffer.size(), "transitions stored")
reached = env.unwrapped.compute_reward([[5.0, 8.0], [5.0, 9.0]], [[5.0, 8.0], [5.0, 8.0]], [{}, {}])
print("reward at the goal and 1 m off:", reached.tolist())
