"""Single-env steps/s of TwoLinkArmObstacles-v0 through gym.make, beside Pendulum-v1 and Acrobot-v1.

    python benchmarks/bench_env.py [--steps 50000]

Random scenarios with 4 obstacles; actions are sampled before timing; episodes
that end are reset inside the timed loop, as in training.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym

import arm_nav_env  # noqa: F401


def steps_per_second(env_id: str, steps: int, **kwargs: object) -> float:
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(steps)]
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=50_000)
    args = parser.parse_args()
    ours = steps_per_second(
        "TwoLinkArmObstacles-v0", args.steps, min_random_obstacles=4, max_random_obstacles=4
    )
    pendulum = steps_per_second("Pendulum-v1", args.steps)
    acrobot = steps_per_second("Acrobot-v1", args.steps)
    print("| env | steps/s | ratio to ours |\n|---|---|---|")
    print(f"| TwoLinkArmObstacles-v0 (4 obstacles) | {ours:,.0f} | 1.00 |")
    print(f"| Pendulum-v1 | {pendulum:,.0f} | {pendulum / ours:.2f} |")
    print(f"| Acrobot-v1 | {acrobot:,.0f} | {acrobot / ours:.2f} |")
    print(
        f"\nours / Acrobot-v1 = {ours / acrobot:.2f} (target >= 3), ours / Pendulum-v1 = {ours / pendulum:.2f}"
    )


if __name__ == "__main__":
    main()
