"""Imitation of the planner (arm_nav_train.imitate) and the set-of-obstacles extractor the shipped model uses."""

from __future__ import annotations

import csv
import json

import gymnasium as gym
import numpy as np
import pytest
from extras import needs

needs("train")

import torch

import arm_nav_env  # noqa: F401
from arm_nav_env import Scenario
from arm_nav_env.core import EnvParams
from arm_nav_env.observation import HEAD_FIELDS, HEAD_SIZE, SLOT_FIELDS
from arm_nav_train import imitate
from arm_nav_train.features import LINK1_FEATURES, OBSTACLE_FEATURES, TURN_FEATURES, ObstacleSetExtractor

SMOKE = ["--demo-scenarios", "16", "--rounds", "1", "--round-scenarios", "8", "--eval-episodes", "3",
         "--epochs", "1", "--rollout-steps", "60", "--batch-size", "256", "--torch-threads", "1"]  # fmt: skip


def test_discounted_sums_restart_at_each_episode():
    rewards = np.array([1.0, 1.0, 1.0, 2.0, 2.0])
    episode = np.array([0, 0, 0, 1, 1])
    np.testing.assert_allclose(imitate.discounted(rewards, episode, 0.5, forward=False), [1.75, 1.5, 1, 3, 2])
    np.testing.assert_allclose(imitate.discounted(rewards, episode, 0.5, forward=True), [1, 1.5, 1.75, 2, 3])


def test_the_expert_heads_straight_for_a_clear_target_and_replanning_each_step_reaches_a_blocked_one():
    params = EnvParams()
    expert = imitate.Expert(params, margin=0.1)
    clear = Scenario(start=(10.0, 0.0), target=(0.0, 10.0), obstacles=())
    env = gym.make("TwoLinkArmObstacles-v0", scenario=clear)
    obs, _ = env.reset(seed=0)
    label = expert.label(obs[None])[0]
    np.testing.assert_allclose(label, np.array([-1.0, 1.0]) / np.sqrt(2.0), atol=1e-9)
    # An obstacle on the straight line: the expert, asked afresh at every pose, goes round it.
    blocked = Scenario(start=(10.0, 0.0), target=(0.0, 10.0), obstacles=((5.2, 5.2, 0.8),))
    env = gym.make("TwoLinkArmObstacles-v0", scenario=blocked)
    obs, _ = env.reset(seed=0)
    first = expert.label(obs[None])[0]
    assert abs(np.dot(first, np.array([-1.0, 1.0]) / np.sqrt(2.0))) < 0.999  # not straight at it
    for _ in range(300):
        obs, _, terminated, truncated, info = env.step(expert.label(obs[None])[0].astype(np.float32))
        assert info["clearance"] > 0.05  # it keeps (about) its margin all the way
        if terminated or truncated:
            break
    assert info["termination_reason"] == "success"
    # The straight path is 14.1 m less the 0.2 m disk; the detour adds little at 1 m/s and 0.1 s.
    assert info["time"] < 15.5


def _observation(obstacles):
    env = gym.make("TwoLinkArmObstacles-v0", scenario=Scenario(start=(10.0, 0.0), target=(0.0, 10.0),
                                                              obstacles=tuple(obstacles)))  # fmt: skip
    obs, _ = env.reset(seed=0)
    return obs


def test_the_extractor_ignores_the_order_of_the_obstacles_and_the_empty_slots():
    extractor = ObstacleSetExtractor(gym.make("TwoLinkArmObstacles-v0").observation_space)
    obstacles = [(0.0, 9.0, 0.5), (-8.0, 4.0, 0.7), (6.0, 8.0, 0.4)]
    a = _observation(obstacles)
    b = _observation(obstacles[::-1])
    assert not np.array_equal(a, b)
    with torch.no_grad():
        fa, fb = extractor(torch.as_tensor(a[None])), extractor(torch.as_tensor(b[None]))
    torch.testing.assert_close(fa, fb, atol=1e-6, rtol=1e-6)
    # Slots and their presence flag: a present slot changes the output, an empty one never counts.
    c = a.copy()
    c[HEAD_SIZE + 3 * len(SLOT_FIELDS) : HEAD_SIZE + 4 * len(SLOT_FIELDS)] = [4.0, 4.0, 0.3, 0.0, 48.0, 0, 0]
    with torch.no_grad():
        torch.testing.assert_close(extractor(torch.as_tensor(c[None])), fa, atol=1e-6, rtol=1e-6)


def test_the_extractor_measures_link_1_by_hand():
    extractor = ObstacleSetExtractor(gym.make("TwoLinkArmObstacles-v0").observation_space)
    obs = _observation([(-8.0, 4.0, 0.7)])
    features, present = extractor.obstacle_features(torch.as_tensor(obs[None]))
    assert present[0].tolist() == [True] + [False] * 7
    # At the start (10, 0) the elbow is at (l1 cos θ1, l1 sin θ1); link 1 runs from the base to it.
    elbow = obs[12:14].astype(np.float64)
    centre = np.array([-8.0, 4.0])
    along = np.clip(centre @ elbow / (elbow @ elbow), 0, 1)
    expected = (np.linalg.norm(centre - along * elbow) - 0.7) / 12.0
    assert features[0, 0, 10].item() == pytest.approx(expected, abs=1e-6)
    assert features[0, 0, 2].item() == pytest.approx(0.7 / 12.0, abs=1e-7)


def test_link_1_frame_features_by_hand():
    """θ1 = 90°: link 1 points along +y; an obstacle of radius 0.5 at (1, 3) lies 1 m to its right."""
    space = gym.make("TwoLinkArmObstacles-v0").observation_space
    plain, widened = ObstacleSetExtractor(space), ObstacleSetExtractor(space, link1_frame=True)
    obs = _observation([(-8.0, 4.0, 0.7)])
    obs[HEAD_FIELDS.index("elbow_x") : HEAD_FIELDS.index("elbow_y") + 1] = [0.0, 6.0]
    obs[HEAD_SIZE : HEAD_SIZE + 3] = [1.0, 3.0, 0.5]
    features, _ = widened.obstacle_features(torch.as_tensor(obs[None]))
    base, _ = plain.obstacle_features(torch.as_tensor(obs[None]))
    assert features.shape == (1, 8, OBSTACLE_FEATURES + LINK1_FEATURES)
    torch.testing.assert_close(features[..., :OBSTACLE_FEATURES], base)
    assert features[0, 0, 10].item() == pytest.approx(0.5 / 12.0, abs=1e-7)  # link 1's clearance
    # Near field exp(−0.5 / 0.25); away from the centre to (0, 3); 3 m along link 1, 1 m to its right.
    np.testing.assert_allclose(
        features[0, 0, OBSTACLE_FEATURES:].numpy(), [np.exp(-2.0), -1.0, 0.0, 0.25, -1.0 / 12.0], atol=1e-6
    )


def test_link_1_turn_features_are_the_geometrys_on_the_envs_observations():
    """On 60 `unassumed` starts: the extractor's blocked ways round (from the float32 observation, the target's
    θ1 computed in torch) equal `link1_blocked_turns` on the scenario itself, with the env's own θ1 and the
    target's from `inverse_kinematics`."""
    from arm_nav_env.geometry import link1_blocked_turns
    from arm_nav_env.kinematics import inverse_kinematics
    from arm_nav_env.scenario import family_rng

    env = gym.make("TwoLinkArmObstacles-v0", enforce_assumption_1=False)
    extractor = ObstacleSetExtractor(env.observation_space, link1_turns=True)
    scenarios = EnvParams().draw(["unassumed"] * 60, family_rng(5, "unassumed"))
    observations, theta1 = [], []
    for scenario in scenarios:
        observations.append(env.reset(options={"scenario": scenario})[0])
        theta1.append(env.unwrapped.joint_angles[0])
    features, _ = extractor.obstacle_features(torch.as_tensor(np.stack(observations)))
    turns = features[..., OBSTACLE_FEATURES + LINK1_FEATURES :].numpy()
    assert turns.shape == (60, 8, TURN_FEATURES)
    short_blocked = 0
    for row, scenario in enumerate(scenarios):
        ox, oy, r = np.array(scenario.obstacles).T
        target = float(inverse_kinematics(*scenario.target, 6.0, 6.0)[0])
        counter, clockwise = link1_blocked_turns(theta1[row], target, ox, oy, r, 6.0)
        counter_is_short = (target - theta1[row]) % (2 * np.pi) < np.pi
        short, long = (counter, clockwise) if counter_is_short else (clockwise, counter)
        k = len(scenario.obstacles)
        np.testing.assert_array_equal(turns[row, :k, 0], short)
        np.testing.assert_array_equal(turns[row, :k, 1], long)
        np.testing.assert_array_equal(turns[row, :, 2], 1.0 if counter_is_short else -1.0)
        assert not turns[row, k:, :2].any()  # empty slots block nothing
        short_blocked += bool(short.any())
    assert 10 < short_blocked < 50


@pytest.mark.parametrize("turns", [False, True])
def test_a_model_widened_to_link_1_frame_acts_as_before_and_trains_its_new_inputs(tmp_path, turns):
    from stable_baselines3 import PPO

    from arm_nav_train.features import with_link1_frame

    env = gym.make("TwoLinkArmObstacles-v0")
    kwargs = {"features_extractor_class": ObstacleSetExtractor, "features_extractor_kwargs": {"hidden": 16},
              "share_features_extractor": False, "net_arch": {"pi": [16], "vf": [16]}}  # fmt: skip
    model = PPO(
        "MlpPolicy", env, policy_kwargs=kwargs, n_steps=64, batch_size=64, n_epochs=1, seed=3, device="cpu"
    )
    model.learn(64)  # gives the optimiser moments to widen
    obs = np.stack([env.reset(seed=seed)[0] for seed in range(40)])
    before, _ = model.predict(obs, deterministic=True)
    values = model.policy.predict_values(torch.as_tensor(obs)).detach()
    model.save(tmp_path / "plain.zip")
    widened = with_link1_frame(PPO.load(tmp_path / "plain.zip", device="cpu"), turns=turns)
    np.testing.assert_array_equal(widened.predict(obs, deterministic=True)[0], before)
    torch.testing.assert_close(widened.policy.predict_values(torch.as_tensor(obs)).detach(), values)
    widened.save(tmp_path / "widened.zip")
    loaded = PPO.load(tmp_path / "widened.zip", device="cpu")
    for extractor in (loaded.policy.pi_features_extractor, loaded.policy.vf_features_extractor):
        assert extractor.link1_frame and extractor.link1_turns == turns
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], before)
    first = loaded.policy.pi_features_extractor.obstacle_net[0].weight
    assert first.shape == (16, OBSTACLE_FEATURES + LINK1_FEATURES + (TURN_FEATURES if turns else 0))
    assert not first[:, OBSTACLE_FEATURES:].any()
    # One optimiser step on the loaded model: its moments fit the new columns, and those columns learn.
    actions = torch.as_tensor(np.random.default_rng(0).uniform(-1, 1, before.shape), dtype=torch.float32)
    loss = loaded.policy.evaluate_actions(torch.as_tensor(obs), actions)[1].sum()
    loss.backward()
    loaded.policy.optimizer.step()
    assert first[:, OBSTACLE_FEATURES:].abs().sum() > 0 and torch.isfinite(first).all()
    with pytest.raises(ValueError, match="already reads link 1's frame"):
        with_link1_frame(loaded)


def test_smoke_imitation_writes_a_model_that_ppo_loads_alone_and_train_ppo_resumes(tmp_path):
    from stable_baselines3 import PPO

    from arm_nav_train.policy import load_policy
    from arm_nav_train.ppo import main as ppo_main

    out = tmp_path / "imitate"
    imitate.main([*SMOKE, "--out", str(out), "--seed", "2", "--log-std", "-1.2"])
    for name in ("model.zip", "vecnormalize.pkl", "config.json", "command.txt", "evaluations.csv"):
        assert (out / name).exists(), name
    with (out / "evaluations.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [row["round"] for row in rows] == ["0", "1"]
    assert {f"{name}/success_rate" for name in ("random", "tiny", "unassumed")} <= set(rows[0])
    assert int(rows[1]["samples"]) > int(rows[0]["samples"])  # the DAgger round added labelled states
    assert len(list((out / "checkpoints").glob("ppo_*_steps.zip"))) == 2
    config = json.loads((out / "config.json").read_text())
    assert config["resolved"]["held_out"] == ["tiny", "unassumed"]
    assert config["resolved"]["env_kwargs"]["scenario"] == {"random": 1.0, "clutter": 1.0, "near-start": 1.0}

    model = PPO.load(out / "model.zip")  # no statistics needed: the extractor scales by the reach
    assert model.num_timesteps == int(rows[-1]["timesteps"])
    assert model.policy.log_std.detach().numpy() == pytest.approx([-1.2, -1.2])
    obs, _ = gym.make("TwoLinkArmObstacles-v0").reset(seed=1)
    raw, _ = model.predict(obs, deterministic=True)
    loaded, _ = load_policy(out).predict(obs)
    np.testing.assert_array_equal(raw, loaded)

    finetuned = tmp_path / "finetune"
    ppo_main(["--resume", str(out / "model.zip"), "--out", str(finetuned), "--n-envs", "4",
              "--total-timesteps", str(model.num_timesteps + 1024), "--eval-freq", "1000000",
              "--eval-episodes", "4", "--checkpoint-freq", "0", "--no-progress-bar"])  # fmt: skip
    assert PPO.load(finetuned / "model.zip").num_timesteps == model.num_timesteps + 1024


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--rounds", "-1"], "--rounds must be >= 0"),
        (["--demo-scenarios", "0"], "--demo-scenarios must be >= 1"),
        (["--family", "nope"], "--family nope: not a scenario family"),
        (["--demo-margin", "-0.1"], "--demo-margin must be finite and >= 0"),
        (["--env-kwarg", "scenario=tiny"], "set by --family"),
        (["--demo-solvable-only", "--demonstrations", "x"], "--demo-solvable-only: round 0 reads"),
    ],
)
def test_bad_imitation_options_exit_with_a_message(tmp_path, capsys, args, message):
    with pytest.raises(SystemExit):
        imitate.main([*args, "--out", str(tmp_path / "x")])
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_round_0_demonstrates_only_the_scenarios_with_a_path_when_asked():
    # unassumed, seed 3: 5 of the first 10 scenarios have no path, where the expert stands still (zero
    # actions) for the whole 50-step rollout; --demo-solvable-only leaves exactly those episodes out.
    labels, unsolvable = {}, {}
    for flag in ([], ["--demo-solvable-only"]):
        args = imitate.parse_args(["--family", "unassumed", "--demo-scenarios", "10", "--rollout-steps", "50",
                                   "--seed", "3", *flag])  # fmt: skip
        env_kwargs = imitate.training_env_kwargs(args)
        params = EnvParams(**env_kwargs)
        expert = imitate.Expert(params, args.demo_margin)
        plans = expert.plans(params.draw([params.scenario] * 10, np.random.default_rng(3)))
        unsolvable[bool(flag)] = sum(not plan.solvable for plan in plans)
        labels[bool(flag)] = imitate._demonstrations(
            args, params, expert, env_kwargs, np.random.default_rng(3)
        ).labels
    assert unsolvable == {False: 5, True: 5}
    standing = (labels[False] == 0).all(axis=1)
    assert (len(labels[False]), int(standing.sum())) == (500, 250)
    np.testing.assert_array_equal(labels[True], labels[False][~standing])


def test_round_0_with_no_scenario_that_has_a_path_exits_with_a_message(monkeypatch):
    from types import SimpleNamespace

    args = imitate.parse_args(["--family", "unassumed", "--demo-scenarios", "3", "--demo-solvable-only"])
    env_kwargs = imitate.training_env_kwargs(args)
    params = EnvParams(**env_kwargs)
    expert = imitate.Expert(params, args.demo_margin)
    monkeypatch.setattr(expert, "plans", lambda scenarios: [SimpleNamespace(solvable=False)] * len(scenarios))
    with pytest.raises(SystemExit, match="none of round 0's 3 scenarios has a path"):
        imitate._demonstrations(args, params, expert, env_kwargs, np.random.default_rng(0))


@pytest.mark.slow
def test_a_short_imitation_stage_lifts_held_out_success_far_above_its_start(tmp_path):
    """A short stage (400 expert episodes, one DAgger round, 1.5 min on 2 cores) from an untrained
    network: success on the held-out ``tiny`` family rises from its start (an untrained policy: 0 of
    100, it stalls or times out) to at least 60 of 100 (measured here: 79 of 100, 21 collisions)."""
    from arm_nav_harness.evaluation import run_episodes, summarize
    from arm_nav_train.policy import load_policy
    from arm_nav_train.ppo import eval_scenarios, family_env_kwargs

    out = tmp_path / "short"
    imitate.main(["--out", str(out), "--demo-scenarios", "400", "--rounds", "1", "--round-scenarios", "200",
                  "--epochs", "6", "--eval-episodes", "20", "--torch-threads", "1", "--seed", "0"])  # fmt: skip
    first = sorted((out / "checkpoints").glob("ppo_*_steps.zip"))
    scenarios = eval_scenarios(100, {}, "tiny")
    kwargs = family_env_kwargs({}, "tiny")
    from stable_baselines3 import PPO

    untrained = PPO("MlpPolicy", gym.make("TwoLinkArmObstacles-v0"), seed=0)
    start = summarize(run_episodes(untrained, scenarios, env_kwargs=kwargs))["success_rate"]["value"]
    end = summarize(run_episodes(load_policy(out), scenarios, env_kwargs=kwargs))["success_rate"]["value"]
    assert first and start <= 0.05 and end >= 0.6
