"""Single-env steps/s of TwoLinkArmObstacles-v0 through gym.make, beside Pendulum-v1 and Acrobot-v1.

    python benchmarks/bench_env.py [--steps 50000]

Random scenarios with 4 obstacles; actions are sampled before timing; episodes
that end are reset inside the timed loop, as in training. Each env runs a
short untimed warm-up first (our compiled kernels load from numba's cache on
their first call). The time per step is split into Gymnasium's default
wrappers (``gym.make``: order enforcing, passive checker, time limit) and the
unwrapped env.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym

import arm_nav_env  # noqa: F401


def seconds_per_step(env: gym.Env, steps: int) -> float:
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(steps)]
    for action in actions[:200]:  # warm-up
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    env.reset(seed=1)
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return (time.perf_counter() - start) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=50_000)
    args = parser.parse_args()
    kwargs = {"min_random_obstacles": 4, "max_random_obstacles": 4}
    ours = seconds_per_step(gym.make("TwoLinkArmObstacles-v0", **kwargs), args.steps)
    unwrapped = seconds_per_step(gym.make("TwoLinkArmObstacles-v0", **kwargs).unwrapped, args.steps)
    pendulum = seconds_per_step(gym.make("Pendulum-v1"), args.steps)
    acrobot = seconds_per_step(gym.make("Acrobot-v1"), args.steps)
    print("| env (through gym.make) | steps/s | µs per step |\n|---|---|---|")
    for name, value in (
        ("TwoLinkArmObstacles-v0 (4 obstacles)", ours),
        ("Pendulum-v1", pendulum),
        ("Acrobot-v1", acrobot),
    ):
        print(f"| {name} | {1 / value:,.0f} | {value * 1e6:.1f} |")
    print(
        f"\nours / Acrobot-v1 = {acrobot / ours:.2f} (target >= 3), ours / Pendulum-v1 = {pendulum / ours:.2f}"
        f"\nper step: {ours * 1e6:.1f} µs = {unwrapped * 1e6:.1f} µs in the env (unwrapped) "
        f"+ {(ours - unwrapped) * 1e6:.1f} µs in Gymnasium's wrappers"
    )


if __name__ == "__main__":
    main()
