"""The SB3 VecEnv adapter: SB3's semantics, and PPO learning on it as on DummyVecEnv."""

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

import arm_nav_env
from arm_nav_env.sb3 import ArmNavVecEnv, make_sb3_vec_env


def test_adapter_has_sb3_semantics():
    env = make_sb3_vec_env(3, seed=4, scenario="paper-sim1", max_episode_steps=5)
    assert isinstance(env, VecEnv) and env.num_envs == 3
    obs = env.reset()
    assert obs.shape == (3, 75)
    for step in range(5):
        obs, rewards, dones, infos = env.step(np.zeros((3, 2), dtype=np.float32))
        assert rewards.dtype == np.float32 and dones.dtype == bool
        if step < 4:
            assert not dones.any() and infos == [{}, {}, {}]
    assert dones.all()
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"].shape == (75,)
        assert info["is_success"] is False and info["termination_reason"] is None
    assert env.get_attr("max_obstacles") == [8, 8, 8]
    assert env.get_attr("scenarios", indices=[1]) == [arm_nav_env.PRESETS["paper-sim1"]]
    assert env.env_method("render") == [None, None, None]
    assert env.env_is_wrapped(gym.Wrapper) == [False] * 3
    with pytest.raises(ValueError, match="all indices"):
        env.set_attr("d_max", 2.0, indices=[0])


def test_adapter_seed_and_full_infos():
    a, b = make_sb3_vec_env(2, full_infos=True), make_sb3_vec_env(2, full_infos=True)
    a.seed(11)
    b.seed(11)
    np.testing.assert_array_equal(a.reset(), b.reset())
    _, _, _, infos = a.step(np.zeros((2, 2), dtype=np.float32))
    assert set(infos[0]) >= {"distance", "clearance", "cost", "reward_progress"}


def test_terminal_observation_of_a_success():
    env = ArmNavVecEnv(arm_nav_env.TwoLinkArmObstaclesVectorEnv(num_envs=1, scenario="paper-sim1"))
    obs = env.reset()
    for _ in range(500):
        f = arm_nav_env.unpack_observation(obs)
        direction = np.stack([f.to_target_x, f.to_target_y], axis=-1)
        obs, _, dones, infos = env.step(direction / np.linalg.norm(direction, axis=-1, keepdims=True))
        if dones[0]:
            break
    assert infos[0]["is_success"] is True and infos[0]["TimeLimit.truncated"] is False
    assert arm_nav_env.unpack_observation(infos[0]["terminal_observation"]).distance <= 0.2 + 1e-5


def evaluate(model, **kwargs):
    env = gym.make("TwoLinkArmObstacles-v0", **kwargs)
    obs, info = env.reset(seed=0)
    total = 0.0
    for _ in range(1000):
        obs, reward, terminated, truncated, info = env.step(model.predict(obs, deterministic=True)[0])
        total += reward
        if terminated or truncated:
            break
    return total, info["distance"]


@pytest.mark.parametrize("kind", ["native", "dummy"])
def test_ppo_learns_on_the_adapter_and_on_dummy_vec_env(kind):
    # Mild penalties keep this 16k-step run about the adapter, not about reward tuning.
    kwargs = {"scenario": "paper-sim1", "reward_weights": {"singularity": 10.0, "proximity": 0.1}}
    if kind == "native":
        venv = VecMonitor(make_sb3_vec_env(8, seed=0, **kwargs))
    else:
        venv = make_vec_env("TwoLinkArmObstacles-v0", n_envs=8, seed=0, env_kwargs=kwargs)
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=256, learning_rate=1e-3, seed=0, device="cpu")
    before, before_distance = evaluate(model, **kwargs)
    model.learn(16_384)
    after, after_distance = evaluate(model, **kwargs)
    assert after > before + 3.0
    assert after_distance < 0.6 * before_distance
