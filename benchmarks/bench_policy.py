"""Batched throughput of LyapunovPolicy.predict (actions/s) for N = 1, 256 and 4096.

python benchmarks/bench_policy.py
"""

from __future__ import annotations

import time

import gymnasium as gym

import arm_nav_env  # noqa: F401
from arm_nav_baselines import LyapunovPolicy


def main() -> None:
    env = gym.make_vec(
        "TwoLinkArmObstacles-v0",
        num_envs=4096,
        vectorization_mode="vector_entry_point",
        min_random_obstacles=4,
        max_random_obstacles=4,
    )
    observations, _ = env.reset(seed=0)
    policy = LyapunovPolicy.from_env(env)
    print("| N | actions/s | µs per call |\n|---|---|---|")
    for n in (1, 256, 4096):
        batch = observations[:n] if n > 1 else observations[0]
        calls = max(20, 200_000 // n)
        policy.predict(batch)
        start = time.perf_counter()
        for _ in range(calls):
            policy.predict(batch)
        elapsed = time.perf_counter() - start
        print(f"| {n} | {calls * n / elapsed:,.0f} | {elapsed / calls * 1e6:,.1f} |")


if __name__ == "__main__":
    main()
