"""The evaluation harness: identical scenarios for every policy, counts, and interval arithmetic."""

import math

import numpy as np
import pytest

from arm_nav_env import PRESETS
from arm_nav_env.core import EnvParams
from arm_nav_env.evaluation import RandomPolicy, run_episodes, summarize, wilson_interval
from baselines import LyapunovPolicy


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
    assert sum(summary[f"{name}_count"] for name in ("success", "collision", "singularity", "timeout")) == 22
    assert summary["episodes"] == 22
    assert math.isinf(results[0].min_clearance)  # no obstacles in Simulation 1


def test_timeouts_are_counted_as_timeouts():
    results = run_episodes(RandomPolicy(seed=0), [PRESETS["paper-ex2"]] * 3, max_episode_steps=5)
    assert [r.outcome for r in results] == ["timeout"] * 3
    assert all(r.steps == 5 and r.time == pytest.approx(0.5) for r in results)


def test_wilson_interval_known_cases():
    # 8 of 10: the textbook interval (0.4902, 0.9433).
    assert wilson_interval(8, 10) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_a_batch_gives_each_scenario_the_result_it_gets_alone():
    # Rows that finish early keep running autoreset episodes; those must not overwrite them.
    scenarios = [*PRESETS.values(), *EnvParams().draw(["random"] * 21, np.random.default_rng(1))]
    batched = run_episodes(LyapunovPolicy(), scenarios, batch_size=len(scenarios))
    alone = [run_episodes(LyapunovPolicy(), [scenario])[0] for scenario in scenarios]
    assert [r.outcome for r in batched] == [r.outcome for r in alone]
    assert [r.time for r in batched] == pytest.approx([r.time for r in alone])
    assert [r.min_clearance for r in batched] == pytest.approx([r.min_clearance for r in alone])
    assert {r.outcome for r in batched} >= {"success", "collision", "timeout"}
