"""Total env-steps/s of the native vector env, its sync mode, and CartPoleVectorEnv; one batched evaluation.

    python benchmarks/bench_vector_env.py [--max-n 65536] [--threads 1 2]

All in one run: N = 1, 16, 256, 4096, 65536 envs, random scenarios with 4
obstacles, actions pre-sampled, the native env once per thread count
(batches under 1024 envs never use threads). The sync mode is timed up to
N = 4096. Then where a step of 4096 envs goes (the compiled kernel alone
against the whole step), the native env where episodes end often
(autoresets' cost), and the Lyapunov policy on 4096 scenarios to the end of
their episodes, batched, against a loop of single envs (timed on a subset
and scaled, printed as such).
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numba
import numpy as np

import arm_nav_env  # noqa: F401
from arm_nav_baselines import LyapunovPolicy
from arm_nav_env import core
from arm_nav_env.compiled import run_rows
from arm_nav_env.core import EnvParams, kernels
from arm_nav_harness.evaluation import run_episodes

KWARGS = {"min_random_obstacles": 4, "max_random_obstacles": 4}


def throughput(env: gym.vector.VectorEnv, n: int, steps: int, discrete: bool = False) -> float:
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = (
        rng.integers(0, 2, (steps, n)) if discrete else rng.uniform(-1, 1, (steps, n, 2)).astype(np.float32)
    )
    env.step(actions[0])  # compiled kernels load on the first call
    start = time.perf_counter()
    for action in actions:
        env.step(action)
    return steps * n / (time.perf_counter() - start)


def native(n: int, steps: int, threads: int) -> float:
    env = gym.make_vec(
        "TwoLinkArmObstacles-v0",
        num_envs=n,
        vectorization_mode="vector_entry_point",
        num_threads=threads,
        **KWARGS,
    )
    return throughput(env, n, steps)


def step_split(n: int, steps: int, threads: int, rounds: int = 3) -> tuple[float, float]:
    """Seconds per step of the native env, and of its compiled step kernel alone on the same kind of batch
    (random scenarios, the same actions and threads, into arrays allocated once): the difference is the
    Python around the kernel (restarts, info, masks, checks). The two take turns for ``rounds`` rounds, so
    that a machine whose speed wanders slows both alike; medians."""
    env = gym.make_vec(
        "TwoLinkArmObstacles-v0",
        num_envs=n,
        vectorization_mode="vector_entry_point",
        num_threads=threads,
        **KWARGS,
    )
    params = EnvParams(**KWARGS)
    state, obs, measured = core.initial_observed(params, ["random"] * n, np.random.default_rng(0))
    out, rewards = np.empty_like(state.arm), np.empty((core.REWARD_ROWS.size, n))
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, n, 2))
    inputs = (params.constants, state.batch.table, state.arm)
    run_rows(kernels.step_rows, n, *inputs, actions[0], out, rewards, obs, measured, threads=threads)
    wholes, kernel_times = [], []
    for _ in range(rounds):
        wholes.append(n / throughput(env, n, steps))
        start = time.perf_counter()
        for action in actions:
            run_rows(kernels.step_rows, n, *inputs, action, out, rewards, obs, measured, threads=threads)
        kernel_times.append((time.perf_counter() - start) / steps)
    return statistics.median(wholes), statistics.median(kernel_times)


def autoresetting(n: int, steps: int) -> tuple[float, float]:
    """Steps/s of the native env (one thread) where episodes end often, as under a trained policy (random
    actions end one in about 1,500 steps), and the episodes ended per step: autoresets' cost."""
    env = gym.make_vec(
        "TwoLinkArmObstacles-v0", num_envs=n, vectorization_mode="vector_entry_point", num_threads=1, **KWARGS
    )
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    heading = rng.uniform(-1.5, 1.5, (1, n, 2))  # kept, so that each env goes somewhere and ends
    actions = (heading + rng.uniform(-0.3, 0.3, (steps, n, 2))).astype(np.float32)
    env.step(actions[0])
    ended = 0
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        ended += int(np.count_nonzero(terminated | truncated))
    return steps * n / (time.perf_counter() - start), ended / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--max-n", type=int, default=65536)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, numba.config.NUMBA_NUM_THREADS])
    args = parser.parse_args()
    threads = sorted(set(args.threads))
    native_heads = " | ".join(f"native, {t} thread{'s' * (t > 1)}" for t in threads)
    print(f"| N | {native_heads} | sync mode | CartPoleVectorEnv | native / sync | native / CartPole |")
    print("|---" * (len(threads) + 5) + "|")
    for n in (1, 16, 256, 4096, 65536):
        if n > args.max_n:
            break
        steps = max(20, min(2000, 400_000 // n))
        natives = [native(n, steps, t) for t in threads]
        best = max(natives)
        cartpole = throughput(
            gym.make_vec("CartPole-v1", num_envs=n, vectorization_mode="vector_entry_point"),
            n,
            steps,
            discrete=True,
        )
        if n <= 4096:
            sync_steps = max(5, min(2000, 40_000 // n))
            sync = throughput(
                gym.make_vec("TwoLinkArmObstacles-v0", num_envs=n, vectorization_mode="sync", **KWARGS),
                n,
                sync_steps,
            )
            sync_text, ratio_text = f"{sync:,.0f}", f"{best / sync:.0f}"
        else:
            sync_text = ratio_text = "—"
        cells = " | ".join(f"{value:,.0f}" for value in natives)
        print(f"| {n} | {cells} | {sync_text} | {cartpole:,.0f} | {ratio_text} | {best / cartpole:.3f} |")

    if args.max_n >= 4096:
        print(
            "\nWhere a step of N = 4096 goes (ms per step, medians of 3 alternating rounds: the whole step, the "
            "compiled kernel alone, the rest):"
        )
        for t in threads:
            whole, kernel = step_split(4096, 300, t)
            print(
                f"- {t} thread{'s' * (t > 1)}: {whole * 1e3:.3f} = kernel {kernel * 1e3:.3f} "
                f"({kernel / 4096 * 1e9 * t:.0f} ns per row and thread) + rest {(whole - kernel) * 1e3:.3f}"
            )

    for n in (256, 4096):
        if n <= args.max_n:
            rate, ended = autoresetting(n, max(50, min(1000, 200_000 // n)))
            print(
                f"\nAutoresets, N = {n}, one thread: a steady heading per env ends {ended:.1f} episodes per "
                f"step (random actions: about {n / 1500:.1f}); {rate:,.0f} steps/s"
            )

    count = min(4096, args.max_n)
    scenarios = EnvParams(**KWARGS).draw(["random"] * count, np.random.default_rng(0))
    policy = LyapunovPolicy()
    run_episodes(policy, scenarios[:8], batch_size=8)  # load the kernels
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
