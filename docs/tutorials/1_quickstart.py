"""
Quickstart: make the env, step it, render a frame
=================================================

Make ``TwoLinkArmObstacles-v0`` on the paper's Example 1, drive it with the paper's controller until the
episode ends, and draw the frame it renders at the end.
"""

import gymnasium as gym
import matplotlib.pyplot as plt

import arm_nav_env  # registers the env ids
from arm_nav_baselines import LyapunovPolicy

env = gym.make("TwoLinkArmObstacles-v0", scenario="paper-ex1", render_mode="rgb_array")
print(env.action_space, env.observation_space.shape)

# %%
# The observation is a flat float32 vector; ``unpack_observation`` names its fields.
obs, info = env.reset(seed=0)
fields = arm_nav_env.unpack_observation(obs)
print("end-effector", fields.end_effector_x, fields.end_effector_y, "distance to the target", fields.distance)

# %%
# Step with the paper's law (SB3's ``predict`` signature) until the episode ends.
policy = LyapunovPolicy.from_env(env)
while True:
    action, _ = policy.predict(obs)
    obs, reward, terminated, truncated, info = env.step(action)
    if terminated or truncated:
        break
print(info["termination_reason"], f"after {info['time']:.2f} s, path {info['episode_path_length']:.2f} m")

# %%
# ``render()`` returns a ``(600, 600, 3)`` uint8 frame: the obstacles, the target disk, both links and the
# end-effector's trail.
frame = env.render()
print(frame.shape, frame.dtype)
plt.figure(figsize=(5, 5))
plt.imshow(frame)
plt.axis("off")
plt.show()
env.close()
