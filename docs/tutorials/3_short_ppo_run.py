"""
A short PPO run, compared with the shipped model
================================================

Train Stable-Baselines3 PPO for a few thousand steps on the native vector env, then measure it beside the
shipped model on the same held-out scenarios. A real run is ``python -m arm_nav_train.ppo`` (the training page);
this one is only long enough to show the loop.
"""

import numpy as np
import torch
from stable_baselines3 import PPO

from arm_nav_app.policies import shipped_model
from arm_nav_env import EnvParams
from arm_nav_env.sb3 import make_sb3_vec_env
from arm_nav_env.scenario import FAMILIES
from arm_nav_harness.evaluation import run_episodes
from arm_nav_train.policy import load_policy

torch.set_num_threads(1)
model = PPO("MlpPolicy", make_sb3_vec_env(8, seed=0), n_steps=256, batch_size=512, seed=0, verbose=0)
model.learn(8192)
print("trained", model.num_timesteps, "steps")

# %%
# The held-out set: 50 ``tiny`` scenarios, a family the shipped model never trained on.
params = EnvParams()
scenarios = FAMILIES["tiny"].draw(
    np.random.default_rng(1), 50, l1=params.l1, l2=params.l2, singularity_margin=params.singularity_margin
)
shipped = load_policy(shipped_model("ppo"))  # train/models/ppo/TwoLinkArmObstacles-v0_2
for name, policy in {"short run": model, "shipped ppo": shipped}.items():
    outcomes = [r.outcome for r in run_episodes(policy, scenarios)]
    print(f"{name:12s}", {o: outcomes.count(o) for o in sorted(set(outcomes))})
