"""Cold and warm start of the compiled kernels: fresh interpreters, an empty and then a filled numba cache.

    python benchmarks/bench_compile.py

Each run is a new Python process that imports the package, makes the single
env with ``gym.make``, resets and steps it, then does the same for a vector
env of 512 (whose batched kernels use threads). The first run compiles every
kernel into an empty ``NUMBA_CACHE_DIR``; the second loads them from there.
"""

from __future__ import annotations

import os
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


def main() -> None:
    print("| run | import | first gym.make + reset + step | first vector env (512) step | total |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as cache:
        floor = os.path.join(cache, "floor.py")  # numba caches only functions defined in a file
        with open(floor, "w") as file:
            file.write(FLOOR)
        for run, probe in PROBES.items():
            if probe is None:
                subprocess.run(  # fills the cache
                    [sys.executable, floor],
                    env={**os.environ, "NUMBA_CACHE_DIR": cache},
                    capture_output=True,
                    check=True,
                )
            command = ["-c", PROBE.format(module=probe[0], env_id=probe[1])] if probe else [floor]
            result = subprocess.run(
                [sys.executable, *command],
                env={**os.environ, "NUMBA_CACHE_DIR": cache},
                capture_output=True,
                text=True,
                check=True,
            )
            imported, single, vector = (float(v) for v in result.stdout.split())
            total = imported + single + vector
            print(f"| {run} | {imported:.2f} s | {single:.2f} s | {vector:.2f} s | {total:.2f} s |")


if __name__ == "__main__":
    main()
