"""Cost per row of the safety filter (``SafetyFilter.predict`` over the wrapped policy's own), N = 1, 256, 4096.

python benchmarks/bench_filter.py

Observations from ``clutter`` scenarios (5–8 obstacles), one step into each episode; the wrapped policy is
the Lyapunov law (few of its actions need a correction) or random actions (many do). Prints µs per row for
the policy alone and with the filter, and their difference: the filter's cost. Medians of 5 rounds.
"""

from __future__ import annotations

import statistics
import time

import gymnasium as gym
import numpy as np

import arm_nav_env  # noqa: F401
from arm_nav_baselines import LyapunovPolicy, SafetyFilter
from arm_nav_harness.evaluation import RandomPolicy


def per_row(predict, batch: np.ndarray, rows: int) -> float:
    """Median µs per row of ``predict(batch)`` over 5 rounds."""
    calls = max(5, 20_000 // rows)
    predict(batch)
    rounds = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(calls):
            predict(batch)
        rounds.append((time.perf_counter() - start) / (calls * rows) * 1e6)
    return statistics.median(rounds)


def main() -> None:
    env = gym.make_vec(
        "TwoLinkArmObstacles-v0", num_envs=4096, vectorization_mode="vector_entry_point", scenario="clutter"
    )
    observations, _ = env.reset(seed=0)
    law = LyapunovPolicy.from_env(env)
    observations, *_ = env.step(law.predict(observations)[0])
    print(
        "| wanted actions | N | policy µs/row | + filter µs/row | filter's cost µs/row |\n|---|---|---|---|---|"
    )
    for name, policy in (("lyapunov", law), ("random", RandomPolicy(seed=0))):
        filtered = SafetyFilter.from_env(policy, env)
        for n in (1, 256, 4096):
            batch = observations[:n] if n > 1 else observations[0]
            alone = per_row(lambda b, p=policy: p.predict(b, deterministic=True), batch, n)
            both = per_row(lambda b, p=filtered: p.predict(b, deterministic=True), batch, n)
            print(f"| {name} | {n} | {alone:.2f} | {both:.2f} | {both - alone:.2f} |")


if __name__ == "__main__":
    main()
