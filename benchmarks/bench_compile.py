"""Cold and warm start of the compiled kernels: fresh interpreters, an empty and then a filled numba cache.

    python benchmarks/bench_compile.py [--rounds 3]

Each run is a new Python process that imports the package, makes the single
env with ``gym.make``, resets and steps it, then does the same for a vector
env of 512 (whose batched kernels use threads). The first run compiles every
kernel into an empty ``NUMBA_CACHE_DIR``; the second loads them from there.
Every round starts from a new empty cache and runs the four probes in turn, so
that a busy machine slows them alike; the figures are medians over the rounds,
with each round's total and the process's CPU time (user + system, steadier
than the wall clock where other work shares the cores).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile

PROBE = """
import time
start = time.perf_counter()
import gymnasium as gym
import numpy as np
import {module}
imported = time.perf_counter()
env = gym.make("{env_id}")
env.reset(seed=0)
env.step(env.action_space.sample())
single = time.perf_counter()
vector = gym.make_vec("{env_id}", num_envs=512, vectorization_mode="vector_entry_point")
vector.reset(seed=0)
vector.step(vector.action_space.sample())
done = time.perf_counter()
print(imported - start, single - imported, done - single)
"""
FLOOR = """
import time
start = time.perf_counter()
import gymnasium as gym
import numba
imported = time.perf_counter()


@numba.njit(cache=True)
def one(x):
    return x + 1.0


one(1.0)
print(imported - start, time.perf_counter() - imported, 0.0)
"""
PROBES = {
    "cold (empty cache)": ("arm_nav_env", "TwoLinkArmObstacles-v0"),
    "warm (cached)": ("arm_nav_env", "TwoLinkArmObstacles-v0"),
    "floor: gymnasium + numba, one cached call": None,
    "peer: CartPole-v1": ("gymnasium", "CartPole-v1"),
}


def timed(command: list[str], cache: str) -> tuple[float, float, float, float]:
    """``(import, single, vector, cpu)`` seconds of one fresh interpreter running ``command``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    result = subprocess.run(
        [sys.executable, *command],
        env={**os.environ, "NUMBA_CACHE_DIR": cache},
        capture_output=True,
        text=True,
        check=True,
    )
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    imported, single, vector = (float(v) for v in result.stdout.split())
    return imported, single, vector, cpu


def one_round() -> dict[str, tuple[float, float, float, float]]:
    """Each probe once, from a new empty cache."""
    figures = {}
    with tempfile.TemporaryDirectory() as cache:
        floor = os.path.join(cache, "floor.py")  # numba caches only functions defined in a file
        with open(floor, "w") as file:
            file.write(FLOOR)
        for run, probe in PROBES.items():
            if probe is None:
                timed([floor], cache)  # fills the cache
            command = ["-c", PROBE.format(module=probe[0], env_id=probe[1])] if probe else [floor]
            figures[run] = timed(command, cache)
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    if args.rounds < 1:
        parser.error(f"--rounds must be at least 1, got {args.rounds}")
    rounds = [one_round() for _ in range(args.rounds)]
    print(
        f"| run (median of {args.rounds} rounds) | import | first gym.make + reset + step "
        "| first vector env (512) step | total | CPU time | rounds (total) |"
    )
    print("|---|---|---|---|---|---|---|")
    for run in PROBES:
        figures = [figure[run] for figure in rounds]
        imported, single, vector, cpu = (statistics.median(column) for column in zip(*figures, strict=True))
        total = statistics.median(i + s + v for i, s, v, _ in figures)
        each = ", ".join(f"{i + s + v:.2f}" for i, s, v, _ in figures)
        print(
            f"| {run} | {imported:.2f} s | {single:.2f} s | {vector:.2f} s | {total:.2f} s "
            f"| {cpu:.2f} s | {each} |"
        )


if __name__ == "__main__":
    main()
