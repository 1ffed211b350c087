"""Which link a policy's collisions are made with, on scenarios the planner solves: link 1 against an obstacle
in its reach (only families that lift Assumption 1 have one), or link 2.

    python tools/collision_links.py --policy ppo-gated --family unassumed --family unassumed-wide

Each family's set is ``arm-nav compare``'s for the same ``--episodes`` and ``--seed`` (default 1,000 and
2026). The episodes are run again by the harness that ``arm-nav compare`` runs them with; the planner's verdicts come from a
compare run's ``episodes.csv`` (default ``docs/gated-1000/episodes.csv``, which has ``ppo`` and
``ppo-gated``), and each replayed outcome is checked against that file's. At the pose where an episode
ends in collision, the link whose clearance is smaller touched; the obstacle it touched is ``in link 1's
reach`` as Assumption 1 has it (``scenario.in_link1_reach``). A measurement of the shipped models, for the
research log: nothing here selects or trains anything.
"""

from __future__ import annotations

import argparse
import csv
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from arm_nav_app.compare import RANDOM_SET_SEED
from arm_nav_env import core
from arm_nav_env.geometry import link_gaps
from arm_nav_env.kinematics import elbow_position
from arm_nav_env.scenario import Scenario, family, family_rng, in_link1_reach
from arm_nav_harness.evaluation import run_episodes


def collided_links(
    policy: Any, scenarios: Sequence[Scenario], env_kwargs: dict[str, Any]
) -> list[tuple[str, str, bool]]:
    """Per scenario ``(outcome, link, in_reach)``: how its episode ended (as :func:`run_episodes` names it)
    and, for a collision, the link that touched (``"link 1"``/``"link 2"``) and whether that obstacle lies
    in link 1's reach."""
    params = core.EnvParams(**env_kwargs)
    touched: dict[int, tuple[str, bool]] = {}

    def measure(state: core.State, rows: np.ndarray, indices: np.ndarray) -> None:
        for row, index in zip(rows.tolist(), indices.tolist(), strict=True):
            if state.termination_reason(row) != "collision":
                continue
            x, y = state.arm[row, core.ARM.index.x], state.arm[row, core.ARM.index.y]
            elbow = elbow_position(state.arm[row, core.ARM.index.theta1], params.l1)
            obstacles = scenarios[index].obstacles
            ox, oy, r = np.array(obstacles, dtype=np.float64).T
            link1, link2, _, _ = link_gaps(*elbow, x, y, ox, oy, r, params.l1, params.l2)
            k = int(np.argmin(np.minimum(link1, link2)))
            touched[index] = (
                "link 1" if link1[k] <= link2[k] else "link 2",
                in_link1_reach(obstacles[k], params.l1),
            )

    results = run_episodes(
        policy, scenarios, env_kwargs=env_kwargs, batch_size=len(scenarios), on_end=measure
    )
    return [(result.outcome, *touched.get(i, ("", False))) for i, result in enumerate(results)]


def main() -> None:
    from arm_nav_app.policies import make_policy

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", action="append", default=None, help="repeatable (default: ppo-gated)")
    parser.add_argument("--family", action="append", default=None, help="repeatable (default: unassumed)")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=RANDOM_SET_SEED)
    parser.add_argument("--verdicts", type=Path, default=Path("docs/gated-1000/episodes.csv"))
    args = parser.parse_args()
    with args.verdicts.open(newline="") as handle:
        recorded = {(row["policy"], row["set"], int(row["index"])): row for row in csv.DictReader(handle)}
    print("| family | policy | solvable | collisions on them | link 1 | link 2 | of link 1's, in its reach |")
    print("|---|---|---|---|---|---|---|")
    for name in args.family or ["unassumed"]:
        env_kwargs = {} if family(name).assumption_1 else {"enforce_assumption_1": False}
        scenarios = core.EnvParams().draw([name] * args.episodes, family_rng(args.seed, name))
        env = gym.make("TwoLinkArmObstacles-v0", **env_kwargs)
        for spec in args.policy or ["ppo-gated"]:
            label, policy = make_policy(spec, env)
            rows = [recorded[(label, name, i)] for i in range(args.episodes)]
            solvable = [i for i, row in enumerate(rows) if row["verdict"] == "solvable"]
            ends = collided_links(policy, [scenarios[i] for i in solvable], env_kwargs)
            for i, (outcome, _, _) in zip(solvable, ends, strict=True):
                if outcome != rows[i]["outcome"]:
                    raise SystemExit(
                        f"{label} on {name}[{i}]: replayed {outcome}, recorded {rows[i]['outcome']}"
                    )
            links = Counter(link for outcome, link, _ in ends if outcome == "collision")
            reach = sum(
                1 for outcome, link, near in ends if outcome == "collision" and link == "link 1" and near
            )
            collisions = links["link 1"] + links["link 2"]
            print(
                f"| {name} | {label} | {len(solvable)} | {collisions} | {links['link 1']} | {links['link 2']} | {reach} |"
            )


if __name__ == "__main__":
    main()
