"""Planning time per scenario (the proof and the lower bound included), the verdicts and the bracket of the
optimal time, per family; and the filter's cost.

python benchmarks/bench_planner.py [--count 1000] [--finer 200]

Planning runs one scenario at a time (the time of each) and then the whole
set on numba's threads (time per scenario). The bracket's gap is the planner's
time over the lower bound, minus one, over solvable scenarios. The filter's cost is
``SafetyFilter.predict`` over ``LyapunovPolicy.predict`` on the first 1,000
scenarios' start observations of each family. ``--finer N`` also plans N
scenarios per family (seed 2) with a finer planner (h = 0.025 m, margins
0.005 m) and prints how the default's answers differ from it.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import arm_nav_env  # noqa: F401
from arm_nav_baselines import LyapunovPolicy, Planner, SafetyFilter
from arm_nav_baselines.certificate import VERDICTS
from arm_nav_env.scenario import FAMILIES


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=1000, help="scenarios per family (default: 1000)")
    parser.add_argument("--finer", type=int, default=0, help="scenarios per family against a finer planner")
    args = parser.parse_args()
    planner = Planner()
    planner.plan_all(
        FAMILIES["random"].draw(np.random.default_rng(0), 4, l1=6.0, l2=6.0, singularity_margin=0.25)
    )
    print(
        "| family | scenarios | solvable / unsolvable / undecided | refined h | median ms | p90 ms | p99 ms | "
        "max ms | threaded ms/scenario | bracket gap median % | p90 % | filter µs/row over the law's |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|"
    )
    for name, family in FAMILIES.items():
        scenarios = family.draw(np.random.default_rng(1), args.count, l1=6.0, l2=6.0, singularity_margin=0.25)
        serial = planner.plan_all(scenarios, threads=False)
        began = time.perf_counter()
        planner.plan_all(scenarios)
        threaded = (time.perf_counter() - began) / len(scenarios)
        seconds = np.array([plan.seconds for plan in serial]) * 1e3
        verdicts = " / ".join(str(sum(plan.verdict == v for plan in serial)) for v in VERDICTS)
        refined = sum(plan.solvable and plan.resolution < planner.resolution for plan in serial)
        gaps = [
            100 * (p.optimal_time / p.lower_bound - 1) for p in serial if p.solvable and p.lower_bound > 0
        ]
        env = gym.make_vec(
            "TwoLinkArmObstacles-v0",
            num_envs=min(1024, len(scenarios)),
            vectorization_mode="vector_entry_point",
            enforce_assumption_1=family.assumption_1,
        )
        observations, _ = env.reset(seed=0, options={"scenario": scenarios[:1024]})  # at their starts
        law = LyapunovPolicy.from_env(env)
        filtered = SafetyFilter.from_env(law, env)
        filtered.predict(observations)
        timings = []
        for policy in (law, filtered):
            began = time.perf_counter()
            for _ in range(20):
                policy.predict(observations)
            timings.append((time.perf_counter() - began) / 20 / len(observations) * 1e6)
        print(
            f"| {name} | {len(scenarios)} | {verdicts} | {refined} | {np.median(seconds):.2f} | "
            f"{np.quantile(seconds, 0.9):.2f} | {np.quantile(seconds, 0.99):.2f} | {seconds.max():.1f} | "
            f"{threaded * 1e3:.2f} | {np.median(gaps):.2f} | {np.quantile(gaps, 0.9):.2f} | "
            f"{timings[1] - timings[0]:.2f} |"
        )

    if args.finer:
        against_finer(planner, args.finer)


def against_finer(planner: Planner, count: int) -> None:
    """Solvable shares and path lengths of ``planner`` against h = 0.025 m, margins 0.005 m."""
    finer = Planner(resolution=0.025, margin=0.005, singularity_spare=0.005)
    print(
        "\n| family | solvable % (default / finer) | length / finer's: median | p99 | max |\n"
        "|---|---|---|---|---|"
    )
    for name, family in FAMILIES.items():
        scenarios = family.draw(np.random.default_rng(2), count, l1=6.0, l2=6.0, singularity_margin=0.25)
        ours, theirs = planner.plan_all(scenarios), finer.plan_all(scenarios)
        ratios = np.array(
            [a.length / b.length for a, b in zip(ours, theirs, strict=True) if a.solvable and b.solvable]
        )
        shares = [100 * np.mean([p.solvable for p in plans]) for plans in (ours, theirs)]
        print(
            f"| {name} | {shares[0]:.1f} / {shares[1]:.1f} | {np.median(ratios):.4f} | "
            f"{np.quantile(ratios, 0.99):.4f} | {ratios.max():.4f} |"
        )


if __name__ == "__main__":
    main()
