"""What the tunnelling test sees: its random single steps, counted and timed against the oracle.

    python benchmarks/collision_oracle_counts.py

Uses the test's own trial generator and dense oracle (``tests/test_collision.py``,
``ARM_NAV_CCD_TRIALS`` steps, 2000 by default) and prints how many steps collide,
how many stay clear, the largest contact-time error against the oracle's
bisection (in metres of motion) and the smallest clearance reported at a contact.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
import test_collision as oracle


def main() -> None:
    rng = np.random.default_rng(2026)
    counts = {"collision": 0, "timed": 0, "clear": 0, "other_end": 0}
    worst_error, smallest_clearance, start_time = 0.0, np.inf, time.perf_counter()
    for _ in range(oracle.TRIALS):
        env, start, velocity, obstacles = oracle.random_trial(rng)
        env.reset(seed=0)
        _, _, _, _, info = env.step(velocity / np.linalg.norm(velocity))
        t_env, dt, speed = info["time"], env.params.dt, float(np.linalg.norm(velocity))
        if info.get("termination_reason") == "collision":
            counts["collision"] += 1
            smallest_clearance = min(smallest_clearance, info["clearance"])
            t_oracle, _ = oracle.dense_first_contact(start, velocity, min(dt, t_env + 0.01 * dt), obstacles)
            if t_oracle is not None and t_oracle <= t_env + 1e-3 * dt:
                counts["timed"] += 1
                worst_error = max(worst_error, abs(t_env - t_oracle) * speed)
        else:
            counts["clear" if "termination_reason" not in info else "other_end"] += 1
    print(counts)
    print(f"largest |t_env - t_oracle| * |u| = {worst_error:.2e} m")
    print(f"smallest clearance reported at a collision = {smallest_clearance:.2e} m")
    print(f"{time.perf_counter() - start_time:.1f} s")


if __name__ == "__main__":
    main()
