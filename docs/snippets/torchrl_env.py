"""TorchRL's GymEnv. Its workers are spawned processes: the `arm_nav_env:` prefix imports the package in
each of them, and the `__main__` guard keeps them from running this script again."""

import logging

import torch
from torchrl.envs import GymEnv
from torchrl.envs.utils import check_env_specs

if __name__ == "__main__":
    logging.getLogger("torchrl").setLevel(logging.WARNING)  # its INFO lines go to stdout
    torch.manual_seed(0)
    env = GymEnv("arm_nav_env:TwoLinkArmObstacles-v0", num_envs=2)
    check_env_specs(env)
    rollout = env.rollout(10)
    print("rollout:", tuple(rollout.batch_size), tuple(rollout["observation"].shape))
    env.close()
