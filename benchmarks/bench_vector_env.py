"""Total env-steps/s of the native vector env, its sync mode, and CartPoleVectorEnv; one batched evaluation.

    python benchmarks/bench_vector_env.py [--max-n 4096]

All in one run: N = 1, 16, 256, 4096 envs, random scenarios with 4 obstacles,
actions pre-sampled. Then the Lyapunov policy on 4096 scenarios to the end of
their episodes, batched, against a loop of single envs (timed on a subset and
scaled, printed as such).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import arm_nav_env  # noqa: F401
from arm_nav_env.core import EnvParams
from arm_nav_env.evaluation import run_episodes
from baselines import LyapunovPolicy

KWARGS = {"min_random_obstacles": 4, "max_random_obstacles": 4}


def throughput(env: gym.vector.VectorEnv, n: int, steps: int, discrete: bool = False) -> float:
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = (
        rng.integers(0, 2, (steps, n)) if discrete else rng.uniform(-1, 1, (steps, n, 2)).astype(np.float32)
    )
    start = time.perf_counter()
    for action in actions:
        env.step(action)
    return steps * n / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--max-n", type=int, default=4096)
    args = parser.parse_args()
    print("| N | native vector env | sync mode | CartPoleVectorEnv | native / sync | native / CartPole |")
    print("|---|---|---|---|---|---|")
    for n in (1, 16, 256, 4096):
        if n > args.max_n:
            break
        steps = max(20, min(2000, 400_000 // n))
        native = throughput(
            gym.make_vec(
                "TwoLinkArmObstacles-v0", num_envs=n, vectorization_mode="vector_entry_point", **KWARGS
            ),
            n,
            steps,
        )
        sync_steps = max(5, min(2000, 40_000 // n))
        sync = throughput(
            gym.make_vec("TwoLinkArmObstacles-v0", num_envs=n, vectorization_mode="sync", **KWARGS),
            n,
            sync_steps,
        )
        cartpole = throughput(
            gym.make_vec("CartPole-v1", num_envs=n, vectorization_mode="vector_entry_point"),
            n,
            steps,
            discrete=True,
        )
        print(
            f"| {n} | {native:,.0f} | {sync:,.0f} | {cartpole:,.0f} | {native / sync:.1f} | {native / cartpole:.3f} |"
        )

    count = min(4096, args.max_n)
    scenarios = EnvParams(**KWARGS).draw(["random"] * count, np.random.default_rng(0))
    policy = LyapunovPolicy()
    start = time.perf_counter()
    results = run_episodes(policy, scenarios, batch_size=count)
    batched = time.perf_counter() - start
    subset = scenarios[:64]
    start = time.perf_counter()
    env = gym.make("TwoLinkArmObstacles-v0")
    steps = 0
    for scenario in subset:
        obs, _ = env.reset(seed=0, options={"scenario": scenario})
        while True:
            obs, _, terminated, truncated, _ = env.step(policy.predict(obs)[0])
            steps += 1
            if terminated or truncated:
                break
    looped = (time.perf_counter() - start) * count / len(subset)
    print(
        f"\nLyapunov policy on {count} scenarios (4 obstacles) to the end of their episodes: "
        f"batched {batched:.1f} s ({sum(r.steps for r in results):,} steps); loop of single envs "
        f"{looped:.0f} s (timed on {len(subset)} scenarios, scaled); speed-up {looped / batched:.0f}x"
    )


if __name__ == "__main__":
    main()
