"""SB3 PPO on the native vector env through the SB3 adapter, then SAC on one env; a few thousand steps."""

import torch
from stable_baselines3 import PPO, SAC

import arm_nav_env  # noqa: F401  (registers the env ids)
from arm_nav_env.sb3 import make_sb3_vec_env

torch.set_num_threads(1)  # leave the cores to the env; also makes the run repeatable

vec_env = make_sb3_vec_env(8, seed=0)  # a VecEnv over TwoLinkArmObstaclesVectorEnv, SAME_STEP autoreset
ppo = PPO("MlpPolicy", vec_env, n_steps=256, batch_size=512, seed=0, verbose=0).learn(4096)
print("PPO:", ppo.num_timesteps, "steps on", vec_env.num_envs, "envs")

sac = SAC("MlpPolicy", "TwoLinkArmObstacles-v0", learning_starts=100, seed=0, verbose=0).learn(300)
action, _ = sac.predict(sac.env.reset(), deterministic=True)
print("SAC:", sac.num_timesteps, "steps; action", action.shape)
