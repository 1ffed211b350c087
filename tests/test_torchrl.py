"""TorchRL: its Gym wrappers over the single env, Gymnasium's vector env of it, and the native vector env.

TorchRL turns each ``info`` entry into a tensor spec; an object array of names
that is all ``None`` while nothing has ended broke that (``IndexError`` in its
``replace_none``). ``info`` now carries ``termination_code``.
"""

import pytest
from extras import needs

needs("torchrl")

from gymnasium.vector import AutoresetMode
from torchrl.envs import GymEnv, GymWrapper
from torchrl.envs.utils import check_env_specs

import arm_nav_env  # noqa: F401
from arm_nav_env import TwoLinkArmObstaclesVectorEnv


@pytest.mark.parametrize("kwargs", [{}, {"num_envs": 4}], ids=["single", "gymnasium-vector"])
def test_gymenv_by_id_passes_torchrls_spec_check(kwargs):
    # The prefixed id imports the package in TorchRL's spawned workers too.
    env = GymEnv("arm_nav_env:TwoLinkArmObstacles-v0", **kwargs)
    check_env_specs(env)
    rollout = env.rollout(20)
    batch = kwargs.get("num_envs")
    assert rollout["observation"].shape == ((batch, 20, 75) if batch else (20, 75))
    env.close()


def test_gymwrapper_over_the_native_vector_env():
    env = GymWrapper(TwoLinkArmObstaclesVectorEnv(num_envs=4, autoreset_mode=AutoresetMode.SAME_STEP))
    check_env_specs(env)
    rollout = env.rollout(20)
    assert rollout["observation"].shape == (4, 20, 75)
    assert rollout["next", "reward"].shape == (4, 20, 1)
    env.close()
