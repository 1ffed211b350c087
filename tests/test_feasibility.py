"""The learned feasibility gate (arm_nav_train.feasibility) and ppo-gated, the shipped model behind it."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest
from extras import needs

needs("train")

import torch

import arm_nav_env  # noqa: F401
from arm_nav_app.cli import main as arm_nav
from arm_nav_app.policies import make_policy, shipped_gate
from arm_nav_env import Scenario, core
from arm_nav_env.core import EnvParams
from arm_nav_env.scenario import family_rng
from arm_nav_train.feasibility import (
    HELD_OUT,
    Gate,
    choose_threshold,
    feasibility_net,
    fixed_columns,
    gated_policy,
    load_gate,
    rates,
    stop_probability,
)

PARAMS = EnvParams(enforce_assumption_1=False)


def _first_observations(scenarios):
    return core.observation(PARAMS, core.initial_at(PARAMS, scenarios))


def _turned(scenario, angle):
    cos, sin = math.cos(angle), math.sin(angle)

    def turn(x, y):
        return cos * x - sin * y, sin * x + cos * y

    return Scenario(
        start=turn(*scenario.start), target=turn(*scenario.target), target_radius=scenario.target_radius,
        obstacles=tuple((*turn(ox, oy), r) for ox, oy, r in scenario.obstacles),
    )  # fmt: skip


def test_the_gate_reads_a_scenario_the_same_turned_about_the_base_and_with_its_obstacles_reordered():
    # The problem is unchanged by a turn about the base and by the obstacles' order; so is the gate, by
    # construction (the frame of link 1 at the start, pooled obstacles), trained or not.
    torch.manual_seed(3)
    net = feasibility_net(PARAMS.max_obstacles, PARAMS.l1, PARAMS.l2, hidden=32).eval()
    scenarios = PARAMS.draw(["unassumed"] * 40, family_rng(5, "unassumed"))
    rng = np.random.default_rng(0)
    turned = [
        _turned(s, float(a)) for s, a in zip(scenarios, rng.uniform(-math.pi, math.pi, 40), strict=True)
    ]
    reordered = [
        Scenario(s.start, s.target, s.target_radius, tuple(reversed(s.obstacles))) for s in scenarios
    ]
    with torch.no_grad():
        logits = [
            net(torch.as_tensor(_first_observations(batch))).numpy()
            for batch in (scenarios, turned, reordered)
        ]
    assert np.ptp(logits[0]) > 1e-3  # the scenarios differ to the gate
    np.testing.assert_allclose(logits[1], logits[0], atol=2e-4)  # float32 positions round differently
    np.testing.assert_allclose(logits[2], logits[0], atol=1e-5)


@pytest.mark.parametrize("features", ["frame", "raw"])
def test_the_gate_reads_only_the_columns_an_episode_fixes(features):
    # Its verdict is kept per episode by these columns (GatedPolicy), so nothing else may move it.
    torch.manual_seed(4)
    net = feasibility_net(PARAMS.max_obstacles, PARAMS.l1, PARAMS.l2, hidden=32, features=features).eval()
    obs = _first_observations(PARAMS.draw(["unassumed"] * 30, family_rng(7, "unassumed")))
    moving = np.setdiff1d(np.arange(obs.shape[1]), fixed_columns(PARAMS.max_obstacles))
    assert len(moving) == obs.shape[1] - 5 - 4 * PARAMS.max_obstacles
    shaken = obs.copy()
    shaken[:, moving] = np.random.default_rng(0).uniform(-20, 20, (len(obs), len(moving)))
    with torch.no_grad():
        np.testing.assert_array_equal(net(torch.as_tensor(shaken)).numpy(), net(torch.as_tensor(obs)).numpy())


def test_a_gated_policy_asks_the_gate_once_per_episode(shipped, verdicts):
    from arm_nav_baselines import LyapunovPolicy

    scenarios, _ = verdicts["unassumed-wide"]
    observations = _first_observations(scenarios[:60])
    law = LyapunovPolicy.from_env(gym.make("TwoLinkArmObstacles-v0", enforce_assumption_1=False))
    asked = []
    counting = Gate(shipped.net, shipped.threshold)
    object.__setattr__(counting, "stops", lambda batch: asked.append(len(batch)) or shipped.stops(batch))
    gated = gated_policy(law, counting)
    first, _ = gated.predict(observations)
    later = observations[::-1].copy()
    later[:, :4] = 0.5  # the arm has moved: the pose entries change, the episode's fixed ones do not
    again, _ = gated.predict(later)
    assert asked == [60]  # the second batch's verdicts were kept, not asked again
    stops = shipped.stops(observations)
    assert 0 < stops.sum() < len(stops)
    np.testing.assert_array_equal((first == 0.0).all(axis=1), stops)
    np.testing.assert_array_equal((again == 0.0).all(axis=1), stops[::-1])


def test_rates_and_the_threshold_count_both_kinds_of_mistake():
    stop = np.array([True, False, False, True, False])
    no_path = np.array([0.0, 0.0, 1.0, 1.0, 1.0])
    assert rates(stop, no_path) == {
        "stops_on_solvable": 0.5,
        "passes_unsolvable": 2 / 3,
        "solvable": 2,
        "unsolvable": 3,
    }
    assert math.isnan(rates(stop[:2], no_path[:2])["passes_unsolvable"])
    # Separable probabilities: every threshold in (0.2, 0.7) makes no mistake; the middle of that run is taken.
    probability = np.array([0.1, 0.2, 0.7, 0.9])
    assert choose_threshold(probability, np.array([0.0, 0.0, 1.0, 1.0])) == pytest.approx(0.45)
    # Overlapping: one solvable at 0.6 above one unsolvable at 0.5; each kind weighs its share, so stopping
    # 1 of 4 solvable (any threshold in [0.3, 0.5)) beats also letting 1 of 2 unsolvable through ([0.5, 0.6)).
    probability = np.array([0.1, 0.2, 0.3, 0.6, 0.5, 0.9])
    assert choose_threshold(probability, np.array([0.0, 0.0, 0.0, 0.0, 1.0, 1.0])) == pytest.approx(0.4)


@pytest.fixture(scope="module")
def shipped():
    return load_gate(shipped_gate())


@pytest.fixture(scope="module")
def verdicts():
    """Held-out scenarios (families and a seed the gate never saw) with the planner's verdicts."""
    from arm_nav_baselines import Planner

    out = {}
    for name in HELD_OUT:
        scenarios = PARAMS.draw([name] * 300, family_rng(4, name))
        out[name] = scenarios, np.array([not plan.solvable for plan in Planner().plan_all(scenarios)])
    return out


def test_the_shipped_gate_stops_where_the_planner_finds_no_way_and_goes_where_it_finds_one(shipped, verdicts):
    # unassumed-wide: obstacles up to 1.4 m, none of its scenarios in training; tiny: all solvable.
    scenarios, no_path = verdicts["unassumed-wide"]
    assert 80 <= no_path.sum() <= 220  # both kinds well represented
    measured = rates(shipped.stops(_first_observations(scenarios)), no_path)
    assert measured["stops_on_solvable"] <= 0.03 and measured["passes_unsolvable"] <= 0.05, measured
    scenarios, no_path = verdicts["tiny"]
    assert not no_path.any()
    assert shipped.stops(_first_observations(scenarios)).mean() <= 0.01


def test_a_gated_policy_stands_still_where_the_gate_stops_and_is_its_policy_elsewhere(shipped, verdicts):
    from arm_nav_baselines import LyapunovPolicy

    scenarios, no_path = verdicts["unassumed-wide"]
    observations = _first_observations(scenarios)
    stops = shipped.stops(observations)
    law = LyapunovPolicy.from_env(gym.make("TwoLinkArmObstacles-v0", enforce_assumption_1=False))
    gated = gated_policy(law, shipped)
    actions, _ = gated.predict(observations)
    own, _ = law.predict(observations)
    assert 0 < stops.sum() < len(stops)
    np.testing.assert_array_equal(actions[stops], 0.0)
    np.testing.assert_array_equal(actions[~stops], own[~stops])
    # An episode the gate stops on ends at the time limit without moving and without contact.
    blocked = scenarios[int(np.flatnonzero(stops & no_path)[0])]
    env = gym.make(
        "TwoLinkArmObstacles-v0", scenario=blocked, enforce_assumption_1=False, max_episode_steps=50
    )
    obs, info = env.reset(seed=0)
    start = env.unwrapped.end_effector
    for _ in range(50):
        obs, _, terminated, truncated, info = env.step(gated.predict(obs)[0])
        if terminated or truncated:
            break
    assert truncated and not terminated and info["episode_min_clearance"] > 0
    assert env.unwrapped.end_effector == start


def test_a_gate_for_other_slots_is_refused(shipped):
    from arm_nav_baselines import LyapunovPolicy

    law = LyapunovPolicy.from_env(gym.make("TwoLinkArmObstacles-v0", max_obstacles=4))
    with pytest.raises(
        ValueError, match="the gate reads observations of 75 entries \\(8 obstacle slots\\), the policy 47"
    ):
        gated_policy(law, shipped)


def test_ppo_gated_is_the_shipped_model_where_the_gate_goes():
    env = gym.make("TwoLinkArmObstacles-v0", enforce_assumption_1=False)
    name, gated = make_policy("ppo-gated", env)
    _, ppo = make_policy("ppo", env)
    assert name == "ppo-gated"
    scenarios = PARAMS.draw(["random"] * 20, family_rng(6, "random"))
    observations = _first_observations(scenarios)
    np.testing.assert_array_equal(gated.predict(observations)[0], ppo.predict(observations)[0])


def test_ppo_gated_refuses_an_arm_its_gate_was_not_trained_for():
    env = gym.make("TwoLinkArmObstacles-v0", l1=7.0, l2=5.0)
    with pytest.raises(
        SystemExit, match=r"its gate was trained for the arm l1=6\.0, l2=6\.0; the env's has l1=7\.0"
    ):
        make_policy("ppo-gated", env)


def test_the_gate_command_writes_a_gate_folder_and_refuses_bad_options(tmp_path, capsys):
    out = tmp_path / "gate"
    small = ["--train-scenarios", "40", "--train-solvable-scenarios", "8", "--validation-scenarios", "20",
             "--validation-solvable-scenarios", "4", "--epochs", "2", "--hidden", "16", "--torch-threads", "1"]  # fmt: skip
    arm_nav(["gate", "--out", str(out), *small])
    assert {path.name for path in out.iterdir()} == {
        "gate.pt",
        "config.json",
        "evaluations.csv",
        "command.txt",
    }
    config = json.loads((out / "config.json").read_text())
    assert config["resolved"]["held_out"] == list(HELD_OUT)
    assert config["network"] == {"max_obstacles": 8, "l1": 6.0, "l2": 6.0, "hidden": 16, "features": "frame"}
    gate = load_gate(out)
    assert gate.threshold == config["threshold"]
    assert stop_probability(
        gate.net, _first_observations(PARAMS.draw(["random"], family_rng(1, "random")))
    ).shape == (1,)
    before = (out / "gate.pt").read_bytes()
    for argv, message in (
        (["--out", str(out)], "already exists and is not empty; pass --force"),
        (["--family", "tiny"], "--family tiny: held out of the gate's training"),
        (["--family", "random", "--family", "random"], "a family is given twice"),
        (["--epochs", "0"], "--epochs must be >= 1, got 0"),
        (["--learning-rate", "nan"], "--learning-rate must be finite and > 0"),
        (["--features", "polar"], "--features must be frame or raw, got 'polar'"),
    ):
        with pytest.raises(SystemExit):
            arm_nav(["gate", *(argv if "--out" in argv else ["--out", str(tmp_path / "other"), *argv])])
        assert message in capsys.readouterr().err
    assert (out / "gate.pt").read_bytes() == before  # nothing was overwritten
    assert not (tmp_path / "other").exists()


def test_a_missing_or_broken_gate_is_named(tmp_path):
    with pytest.raises(ValueError, match=r"no feasibility gate at .*config\.json is missing"):
        load_gate(tmp_path)
    (tmp_path / "config.json").write_text(json.dumps({"network": {"max_obstacles": 8}, "threshold": 0.5}))
    (tmp_path / "gate.pt").write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match=r"config.json is not a gate's record \(KeyError"):
        load_gate(tmp_path)
    (tmp_path / "config.json").write_text((shipped_gate() / "config.json").read_text())
    with pytest.raises(ValueError, match=r"gate\.pt is not this gate's weights"):
        load_gate(tmp_path)
    (tmp_path / "gate.pt").write_bytes((shipped_gate() / "gate.pt").read_bytes())
    assert isinstance(load_gate(tmp_path), Gate)
