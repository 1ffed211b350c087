"""Single-env steps/s of TwoLinkArmObstacles-v0 through gym.make, beside Pendulum-v1 and Acrobot-v1.

    python benchmarks/bench_env.py [--steps 50000] [--rounds 5]

Random scenarios with 4 obstacles; actions are sampled before timing; episodes
that end are reset inside the timed loop, as in training. Each env runs a
short untimed warm-up first (our compiled kernels load from numba's cache on
their first call). The envs take turns, round after round, so that a busy
machine slows all of them alike; each figure is the median over the rounds.
The time per step is split into the wrappers ``gym.make`` adds (passive checker
and time limit: our envs enforce reset order themselves) and the unwrapped env.
"""

from __future__ import annotations

import argparse
import statistics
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
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    kwargs = {"min_random_obstacles": 4, "max_random_obstacles": 4}
    envs = {
        "TwoLinkArmObstacles-v0 (4 obstacles)": gym.make("TwoLinkArmObstacles-v0", **kwargs),
        "unwrapped": gym.make("TwoLinkArmObstacles-v0", **kwargs).unwrapped,
        "Pendulum-v1": gym.make("Pendulum-v1"),
        "Acrobot-v1": gym.make("Acrobot-v1"),
    }
    times: dict[str, list[float]] = {name: [] for name in envs}
    for _ in range(args.rounds):
        for name, env in envs.items():
            times[name].append(seconds_per_step(env, args.steps))
    median = {name: statistics.median(values) for name, values in times.items()}
    print(
        f"| env (through gym.make) | steps/s, median of {args.rounds} rounds | µs per step | rounds (k steps/s) |"
    )
    print("|---|---|---|---|")
    for name in ("TwoLinkArmObstacles-v0 (4 obstacles)", "Pendulum-v1", "Acrobot-v1"):
        rounds = ", ".join(f"{1e-3 / value:.0f}" for value in times[name])
        print(f"| {name} | {1 / median[name]:,.0f} | {median[name] * 1e6:.2f} | {rounds} |")
    ours, unwrapped = median["TwoLinkArmObstacles-v0 (4 obstacles)"], median["unwrapped"]
    ratios = [
        a / o for a, o in zip(times["Acrobot-v1"], times["TwoLinkArmObstacles-v0 (4 obstacles)"], strict=True)
    ]
    print(
        f"\nours / Acrobot-v1 = {median['Acrobot-v1'] / ours:.2f} (per round {min(ratios):.2f}-{max(ratios):.2f}; "
        f"target >= 10), ours / Pendulum-v1 = {median['Pendulum-v1'] / ours:.2f} (target >= 3)"
        f"\nper step: {ours * 1e6:.2f} µs = {unwrapped * 1e6:.2f} µs in the env (unwrapped) "
        f"+ {(ours - unwrapped) * 1e6:.2f} µs in Gymnasium's wrappers"
    )


if __name__ == "__main__":
    main()
