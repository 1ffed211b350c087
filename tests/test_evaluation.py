"""The evaluation harness: identical scenarios for every policy, counts, and interval arithmetic."""

import math

import numpy as np
import pytest

from arm_nav_baselines import LyapunovPolicy
from arm_nav_env import PRESETS
from arm_nav_env.core import ARM, EnvParams
from arm_nav_harness.evaluation import (
    OUTCOMES,
    EpisodeResult,
    RandomPolicy,
    quantile_interval,
    run_episodes,
    summarize,
    wilson_interval,
)


class RecordingPolicy:
    """Wraps a policy and keeps the first observation of every env it is shown."""

    def __init__(self, inner):
        self.inner = inner
        self.first = None

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        if self.first is None:
            self.first = np.array(observation)
        return self.inner.predict(observation, state, episode_start, deterministic)


def test_every_policy_sees_the_same_scenarios():
    scenarios = [*PRESETS.values(), *EnvParams().draw(["random"] * 9, np.random.default_rng(3))]
    seen = []
    for inner in (LyapunovPolicy(), RandomPolicy(seed=1)):
        policy = RecordingPolicy(inner)
        results = run_episodes(policy, scenarios, batch_size=5)
        assert len(results) == len(scenarios)
        seen.append(policy.first)
    np.testing.assert_array_equal(seen[0], seen[1])  # same starts, targets and obstacles


def test_results_follow_the_scenarios_and_counts_add_up():
    scenarios = [
        PRESETS["paper-sim1"],
        PRESETS["paper-ex1"],
        *EnvParams().draw(["random"] * 20, np.random.default_rng(0)),
    ]
    results = run_episodes(LyapunovPolicy(), scenarios, batch_size=7)
    assert results[0].outcome == "success" and results[0].time == pytest.approx(54.85, abs=0.01)
    assert results[1].outcome == "success" and results[1].min_clearance == pytest.approx(0.411, abs=1e-3)
    assert results[0].path_length == pytest.approx(12.95, abs=0.01)
    summary = summarize(results)
    assert sum(summary[f"{name}_count"] for name in OUTCOMES) == 22
    assert summary["episodes"] == 22
    assert math.isinf(results[0].min_clearance)  # no obstacles in Simulation 1


def test_timeouts_are_counted_as_timeouts():
    results = run_episodes(RandomPolicy(seed=0), [PRESETS["paper-ex2"]] * 3, max_episode_steps=5)
    assert [r.outcome for r in results] == ["timeout"] * 3
    assert all(r.steps == 5 and r.time == pytest.approx(0.5) for r in results)


def test_on_end_sees_each_episode_once_at_its_final_state_across_batches():
    scenarios = [*PRESETS.values(), *EnvParams().draw(["random"] * 9, np.random.default_rng(3))]
    seen = {}

    def on_end(state, rows, indices):
        for row, index in zip(rows.tolist(), indices.tolist(), strict=True):
            assert index not in seen
            arm = state.arm[row]
            seen[index] = (
                state.termination_reason(row),
                int(arm[ARM.index.steps]),
                arm[ARM.index.min_clearance],
            )

    results = run_episodes(LyapunovPolicy(), scenarios, batch_size=5, max_episode_steps=400, on_end=on_end)
    assert sorted(seen) == list(range(len(scenarios)))  # indices of the scenarios, not of a batch's rows
    for index, result in enumerate(results):
        reason, steps, smallest = seen[index]  # the row of this episode, not another's
        assert (
            steps == result.steps
            and smallest == result.min_clearance
            and (reason or result.outcome) == result.outcome
        )
    assert len({result.outcome for result in results}) > 1, results  # episodes end in more than one way


def test_wilson_interval_known_cases():
    # 8 of 10: the textbook interval (0.4902, 0.9433).
    assert wilson_interval(8, 10) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_a_batch_gives_each_scenario_the_result_it_gets_alone():
    # Rows that finish early leave the batch; the others must run on exactly as they would alone.
    scenarios = [*PRESETS.values(), *EnvParams().draw(["random"] * 21, np.random.default_rng(1))]
    batched = run_episodes(LyapunovPolicy(), scenarios, batch_size=len(scenarios))
    alone = [run_episodes(LyapunovPolicy(), [scenario])[0] for scenario in scenarios]
    assert [r.outcome for r in batched] == [r.outcome for r in alone]
    assert [r.time for r in batched] == pytest.approx([r.time for r in alone])
    assert [r.min_clearance for r in batched] == pytest.approx([r.min_clearance for r in alone])
    assert {r.outcome for r in batched} >= {"success", "collision", "stalled"}


def test_each_episode_is_the_one_the_gymnasium_env_gives():
    # The harness steps the functional core itself (no autoreset); a user stepping the registered env
    # with the same policy must see the same episode, to the last bit.
    import gymnasium as gym

    scenarios = [*PRESETS.values(), *EnvParams().draw(["random"] * 21, np.random.default_rng(1))]
    policy = LyapunovPolicy()
    results = run_episodes(policy, scenarios, batch_size=len(scenarios))
    for scenario, result in zip(scenarios, results, strict=True):
        env = gym.make("TwoLinkArmObstacles-v0", scenario=scenario)
        obs, info = env.reset(seed=0)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy.predict(obs)[0])
            total, done = total + reward, terminated or truncated
        assert info.get("termination_reason", result.outcome) == result.outcome
        assert (info["time"], info["episode_steps"], info["episode_min_clearance"]) == (
            result.time, result.steps, result.min_clearance
        )  # fmt: skip
        assert info["episode_return"] == result.episode_return == pytest.approx(total)
    assert {r.outcome for r in results} >= {"success", "collision", "stalled"}


class Constant:
    """The same action everywhere."""

    def __init__(self, action):
        self.action = np.asarray(action, dtype=np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.broadcast_to(self.action, (*np.shape(observation)[:-1], 2)).copy(), None


def test_a_timeout_at_rest_is_stalled_and_one_still_moving_is_not():
    # Standing still for the whole 6 s: stalled (moved 0 m in the last 5 s). Creeping at 0.05 m/s
    # towards paper-sim1's target from 13 m away: still a timeout (0.25 m in the last 5 s). Five
    # steps are too few to tell: a timeout.
    still = run_episodes(Constant([0.0, 0.0]), [PRESETS["paper-sim1"]], max_episode_steps=60)
    creeping = run_episodes(
        Constant([0.05 * 2 / 13.15, -0.05 * 13 / 13.15]), [PRESETS["paper-sim1"]], max_episode_steps=60
    )
    short = run_episodes(Constant([0.0, 0.0]), [PRESETS["paper-sim1"]], max_episode_steps=5)
    assert [still[0].outcome, creeping[0].outcome, short[0].outcome] == ["stalled", "timeout", "timeout"]
    assert creeping[0].path_length == pytest.approx(0.3, abs=1e-3)


def test_quantile_interval_known_case():
    # 1..100: median 50.5; ranks 50 ∓ 1.96·5 → the 41st and 60th values.
    assert quantile_interval(np.arange(1, 101), 0.5) == pytest.approx(
        {"value": 50.5, "low": 41.0, "high": 60.0}
    )
    assert math.isnan(quantile_interval([], 0.9)["value"])


def test_summaries_against_the_ceiling_count_only_solvable_scenarios():
    def episode(outcome, time):
        return EpisodeResult(outcome, time, 10, 1.0, 0.5, 0.0, 1.0, 0.0, interventions=2, correction=0.5)

    results = [episode("success", 2.0), episode("collision", 1.0), episode("success", 3.0)]
    summary = summarize(results, [1.0, 1.0, math.inf])
    assert summary["solvable_count"] == 2 and summary["success_on_unsolvable_count"] == 1
    assert summary["success_among_solvable_rate"]["value"] == 0.5
    assert summary["time_ratio_median"]["value"] == 2.0
    assert summary["interventions"] == 6 and summary["mean_correction"] == pytest.approx(0.25)
    assert summary["intervention_rate"]["value"] == pytest.approx(0.2)
    with pytest.raises(ValueError, match="optimal_times has 2 entries for 3 episodes"):
        summarize(results, [1.0, 1.0])


def test_collisions_are_counted_apart_on_solvable_scenarios_and_on_those_without_a_planned_path():
    def episode(outcome):
        return EpisodeResult(outcome, 1.0, 10, 1.0, 0.5, 0.0, 1.0, 0.0)

    outcomes = ["success", "collision", "collision", "stalled", "success", "collision"]
    optimal = [1.0, 1.0, math.inf, math.inf, math.inf, 2.0]
    summary = summarize([episode(o) for o in outcomes], optimal)
    assert summary["collision_on_solvable_count"] == 2  # of 3 solvable
    assert summary["collision_on_unsolvable_count"] == 1  # of 3 without a path
    assert summary["collision_on_solvable_rate"]["value"] == pytest.approx(2 / 3)
    assert summary["collision_on_unsolvable_rate"]["value"] == pytest.approx(1 / 3)
    low, high = (
        summary["collision_on_unsolvable_rate"]["low"],
        summary["collision_on_unsolvable_rate"]["high"],
    )
    assert 0.0 < low < 1 / 3 < high < 1.0
    alone = summarize([episode("collision")], [1.0])
    assert math.isnan(alone["collision_on_unsolvable_rate"]["value"])  # no such scenario: no rate


def test_the_policy_sees_only_the_rows_whose_first_episode_runs():
    # After its first episode a row runs autoreset episodes that are never counted; the policy is shown
    # only the rows still in their first episode, so a planner plans each scenario of the set once and
    # a network's cost falls as the episodes end.
    from arm_nav_baselines import PlannerPolicy
    from arm_nav_env import TwoLinkArmObstaclesEnv

    scenarios = EnvParams(max_random_obstacles=4).draw(["random"] * 6, np.random.default_rng(4))
    policy = PlannerPolicy.from_env(TwoLinkArmObstaclesEnv())
    planned, shown = [], []
    plan, predict = policy.planner.plan, policy.predict
    policy.planner.plan = lambda scenario: planned.append(scenario) or plan(scenario)
    policy.predict = lambda observation, **kw: shown.append(len(observation)) or predict(observation, **kw)
    results = run_episodes(policy, scenarios, batch_size=6)
    assert len({r.steps for r in results}) > 1  # rows ended at different steps: some ran on after
    assert len(planned) == len(scenarios)
    assert shown[0] == 6 and shown == sorted(shown, reverse=True)
    assert sum(shown) == sum(r.steps for r in results)  # each row shown exactly its episode's steps
    alone = [
        run_episodes(PlannerPolicy.from_env(TwoLinkArmObstaclesEnv()), [scenario], batch_size=1)[0]
        for scenario in scenarios
    ]
    assert [(r.outcome, r.steps, r.time) for r in results] == [(r.outcome, r.steps, r.time) for r in alone]
