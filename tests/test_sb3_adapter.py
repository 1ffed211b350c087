"""The SB3 VecEnv adapter: SB3's semantics, and PPO learning on it as on DummyVecEnv."""

import gymnasium as gym
import numpy as np
import pytest
from extras import needs

needs("train")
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
        assert (
            info["is_success"] is False and info["termination_code"] == 0 and "termination_reason" not in info
        )
    assert env.get_attr("max_obstacles") == [8, 8, 8]
    assert env.get_attr("scenarios", indices=[1]) == [arm_nav_env.PRESETS["paper-sim1"]]
    assert env.env_method("render") == [None, None, None]
    assert env.env_is_wrapped(gym.Wrapper) == [False] * 3
    with pytest.raises(ValueError, match="all indices"):
        env.set_attr("render_mode", None, indices=[0])


def test_adapter_seed_and_full_infos():
    a, b = make_sb3_vec_env(2, full_infos=True), make_sb3_vec_env(2, full_infos=True)
    a.seed(11)
    b.seed(11)
    np.testing.assert_array_equal(a.reset(), b.reset())
    _, _, _, infos = a.step(np.zeros((2, 2), dtype=np.float32))
    assert set(infos[0]) >= {"distance", "clearance", "cost", "reward_progress"}


def test_terminal_observation_of_a_success():
    vector = arm_nav_env.TwoLinkArmObstaclesVectorEnv(
        num_envs=1, scenario="paper-sim1", autoreset_mode="same_step"
    )
    env = ArmNavVecEnv(vector)
    obs = env.reset()
    for _ in range(500):
        f = arm_nav_env.unpack_observation(obs)
        direction = np.stack([f.to_target_x, f.to_target_y], axis=-1)
        obs, _, dones, infos = env.step(direction / np.linalg.norm(direction, axis=-1, keepdims=True))
        if dones[0]:
            break
    assert infos[0]["is_success"] is True and infos[0]["TimeLimit.truncated"] is False
    assert arm_nav_env.unpack_observation(infos[0]["terminal_observation"]).distance <= 0.2 + 1e-5


# Learning is measured on obstacle-free random tasks, where the best action is
# the unit direction to the target: the probe is how well the deterministic
# action points there over 128 fixed scenarios (cosine, 0 for an untrained net)
# and how much of the distance 30 steps cover. Measured over seeds 0-9, torch
# threads 1, 2 and 4, both VecEnvs: cosine 0.94-0.99 and covered fraction
# 0.22-0.28 after 16k steps, about 0 before; with the progress reward's sign
# flipped, cosine about -0.86. The thresholds leave 0.15 and 0.07 of margin.
LEARNING_TASK = {"scenario": "random", "min_random_obstacles": 0, "max_random_obstacles": 0}
LEARNING_WEIGHTS = {"singularity": 10.0, "proximity": 0.1}


def probe(model):
    """(mean cosine of action and target direction, mean fraction of the distance covered in 30 steps)."""
    env = arm_nav_env.TwoLinkArmObstaclesVectorEnv(num_envs=128, **LEARNING_TASK)
    obs, info = env.reset(seed=12345)
    targets = np.array([scenario.target for scenario in env.scenarios])
    direction = targets - env.end_effector
    action = model.predict(obs, deterministic=True)[0]
    cosine = (action * direction).sum(-1) / (
        np.linalg.norm(action, axis=-1) * np.linalg.norm(direction, axis=-1) + 1e-12
    )
    start_distance = info["distance"].copy()
    final_distance, ended = start_distance.copy(), np.zeros(128, dtype=bool)
    for _ in range(30):
        obs, _, terminated, truncated, info = env.step(model.predict(obs, deterministic=True)[0])
        final_distance = np.where(ended, final_distance, info["distance"])
        ended |= terminated | truncated
    return float(cosine.mean()), float(((start_distance - final_distance) / start_distance).mean())


def train_briefly(kind, progress=1.0, seed=0):
    kwargs = {**LEARNING_TASK, "reward_weights": {**LEARNING_WEIGHTS, "progress": progress}}
    if kind == "native":
        venv = VecMonitor(make_sb3_vec_env(8, seed=seed, max_episode_steps=200, **kwargs))
    else:
        venv = make_vec_env(
            "TwoLinkArmObstacles-v0", n_envs=8, seed=seed, env_kwargs={**kwargs, "max_episode_steps": 200}
        )
    model = PPO("MlpPolicy", venv, n_steps=256, batch_size=256, learning_rate=1e-3, seed=seed, device="cpu")
    before = probe(model)
    model.learn(16_384)
    return before, probe(model)


@pytest.mark.parametrize("kind", ["native", "dummy"])
def test_ppo_learns_on_the_adapter_and_on_dummy_vec_env(kind, one_torch_thread):
    (cosine_before, covered_before), (cosine_after, covered_after) = train_briefly(kind)
    assert abs(cosine_before) < 0.3 and abs(covered_before) < 0.02
    assert cosine_after > 0.8
    assert covered_after > 0.15


def test_ppo_learns_the_opposite_when_progress_is_penalised(one_torch_thread):
    # The negative control: the probe follows the reward, it does not pass by itself.
    _, (cosine_after, covered_after) = train_briefly("native", progress=-1.0)
    assert cosine_after < -0.5 and covered_after < 0.0


def test_unknown_reset_options_are_refused_as_by_the_env():
    from arm_nav_env.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(2, seed=0)
    with pytest.raises(ValueError, match=r"unknown keys \['scnario'\]; only 'scenario' is accepted"):
        venv.set_options({"scnario": "paper-ex1"})
    venv.set_options({"scenario": "paper-ex1"})
    venv.reset()
    assert [s.start for s in venv.venv.scenarios] == [(8.0, -5.0)] * 2
