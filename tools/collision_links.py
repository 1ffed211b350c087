"""Which link a policy's collisions are made with, on scenarios the planner solves: link 1 against an obstacle
in its reach (only families that lift Assumption 1 have one), or link 2.

    python tools/collision_links.py --policy ppo-gated --family unassumed --family unassumed-wide

Each family's set is ``arm-nav compare``'s for the same ``--episodes`` and ``--seed`` (default 1,000 and
2026). The episodes are run again by the harness that ``arm-nav compare`` runs them with; the planner's verdicts come from a
compare run's ``episodes.csv`` (default ``docs/gated-1000/episodes.csv``, which has ``ppo`` and
``ppo-gated``), and each replayed outcome is checked against that file's. At the pose where an episode
ends in collision, the link whose clearance is smaller touched; the obstacle it touched is ``in link 1's
reach`` as Assumption 1 has it (``scenario.in_link1_reach``). The planner's own episodes are run too, to say
which way θ1 turns on the way through: a collision whose θ1 (unwrapped) has turned from the start the other
way than the planner's ends up turning is a wrong choice of way around, not a near miss on the right one. Last,
how far link 1's sweep alone (``open_way``) foretells the planner: its open way against the planner's turn,
and both ways shut against the planner's proofs. A measurement for the research log: nothing here selects
or trains anything.
"""

from __future__ import annotations

import argparse
import csv
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np

from arm_nav_app.compare import RANDOM_SET_SEED
from arm_nav_env import core
from arm_nav_env.geometry import link1_blocked_turns, link_gaps
from arm_nav_env.kinematics import elbow_position, inverse_kinematics
from arm_nav_env.scenario import Scenario, family, family_rng, in_link1_reach
from arm_nav_harness.evaluation import run_episodes


class End(NamedTuple):
    """How an episode ended: its outcome (as :func:`run_episodes` names it), θ1 (unwrapped, rad) at its final
    pose, and for a collision the link that touched (``"link 1"``/``"link 2"``, else ``""``) and whether that
    obstacle lies in link 1's reach."""

    outcome: str
    theta1: float
    link: str = ""
    in_reach: bool = False


def episode_ends(policy: Any, scenarios: Sequence[Scenario], env_kwargs: dict[str, Any]) -> list[End]:
    """Each scenario's :class:`End` under ``policy``, in order."""
    params = core.EnvParams(**env_kwargs)
    touched: dict[int, tuple[str, bool]] = {}
    theta1: dict[int, float] = {}

    def measure(state: core.State, rows: np.ndarray, indices: np.ndarray) -> None:
        for row, index in zip(rows.tolist(), indices.tolist(), strict=True):
            theta1[index] = float(state.arm[row, core.ARM.index.theta1])
            if state.termination_reason(row) != "collision":
                continue
            x, y = state.arm[row, core.ARM.index.x], state.arm[row, core.ARM.index.y]
            elbow = elbow_position(theta1[index], params.l1)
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
    return [End(result.outcome, theta1[i], *touched.get(i, ("", False))) for i, result in enumerate(results)]


def start_theta1(scenarios: Sequence[Scenario], env_kwargs: dict[str, Any]) -> np.ndarray:
    """θ1 at each scenario's start pose, rad."""
    env = gym.make("TwoLinkArmObstacles-v0", **env_kwargs)
    angles = []
    for scenario in scenarios:
        env.reset(options={"scenario": scenario})
        angles.append(env.unwrapped.joint_angles[0])
    return np.array(angles)


def open_way(scenario: Scenario, theta1: float, params: core.EnvParams) -> int:
    """The way round that link 1's sweep leaves open from ``theta1`` to the target's θ1
    (``geometry.link1_blocked_turns``): +1 counter-clockwise, −1 clockwise, the short one if both are open,
    0 if both are shut."""
    target = float(inverse_kinematics(*scenario.target, params.l1, params.l2)[0])
    ox, oy, r = np.array(scenario.obstacles, dtype=np.float64).reshape(-1, 3).T
    counter, clockwise = (
        bool(blocked.any()) for blocked in link1_blocked_turns(theta1, target, ox, oy, r, params.l1)
    )
    if counter and clockwise:
        return 0
    if counter or clockwise:
        return -1 if counter else 1
    return 1 if (target - theta1) % (2 * np.pi) < np.pi else -1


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
    print(
        "| family | policy | solvable | collisions on them | link 1 | link 2 | of link 1's, in its reach "
        "| θ1 turned against the planner's way | of those, the planner's θ1 turns > π |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    long_ways: list[str] = []
    sweeps: list[str] = []
    for name in args.family or ["unassumed"]:
        env_kwargs = {} if family(name).assumption_1 else {"enforce_assumption_1": False}
        scenarios = core.EnvParams().draw([name] * args.episodes, family_rng(args.seed, name))
        env = gym.make("TwoLinkArmObstacles-v0", **env_kwargs)
        verdicts = {i: row["verdict"] for (_, set_name, i), row in recorded.items() if set_name == name}
        solvable = [i for i in range(args.episodes) if verdicts[i] == "solvable"]
        unsolvable = [scenarios[i] for i in range(args.episodes) if verdicts[i] == "unsolvable"]
        scenarios = [scenarios[i] for i in solvable]
        turned_from = start_theta1(scenarios, env_kwargs)
        planned = np.array(
            [end.theta1 for end in episode_ends(make_policy("planner", env)[1], scenarios, env_kwargs)]
        )
        planner_turn = planned - turned_from
        params = core.EnvParams(**env_kwargs)
        agree = sum(
            open_way(scenario, start, params) == np.sign(turn)
            for scenario, start, turn in zip(scenarios, turned_from, planner_turn, strict=True)
        )
        starts = start_theta1(unsolvable, env_kwargs)
        shut = sum(
            open_way(scenario, start, params) == 0 for scenario, start in zip(unsolvable, starts, strict=True)
        )
        sweeps.append(f"| {name} | {len(scenarios)}: {agree} | {len(unsolvable)}: {shut} |")
        for spec in args.policy or ["ppo-gated"]:
            label, policy = make_policy(spec, env)
            ends = episode_ends(policy, scenarios, env_kwargs)
            for i, end in zip(solvable, ends, strict=True):
                if end.outcome != recorded[(label, name, i)]["outcome"]:
                    raise SystemExit(
                        f"{label} on {name}[{i}]: replayed {end.outcome}, recorded {recorded[(label, name, i)]['outcome']}"
                    )
            collided = [k for k, end in enumerate(ends) if end.outcome == "collision"]
            links = Counter(ends[k].link for k in collided)
            reach = sum(1 for k in collided if ends[k].link == "link 1" and ends[k].in_reach)
            against = [
                k for k in collided if np.sign(ends[k].theta1 - turned_from[k]) != np.sign(planner_turn[k])
            ]
            long_way = sum(1 for k in against if abs(planner_turn[k]) > np.pi)
            print(
                f"| {name} | {label} | {len(solvable)} | {len(collided)} | {links['link 1']} | {links['link 2']} "
                f"| {reach} | {len(against)} | {long_way} |"
            )
            around = np.abs(planner_turn) > np.pi
            reached = sum(1 for k in np.flatnonzero(around) if ends[k].outcome == "success")
            rest = sum(1 for k in np.flatnonzero(~around) if ends[k].outcome == "success")
            long_ways.append(
                f"| {name} | {label} | {around.sum()}: {100 * reached / max(around.sum(), 1):.1f} "
                f"| {(~around).sum()}: {100 * rest / max((~around).sum(), 1):.1f} |"
            )
    print(
        "\nSuccess on the solvable scenarios where the planner's θ1 turns by more than π, and on the others:\n"
    )
    print(
        "| family | policy | planner's θ1 turns > π: scenarios, success % | the others: scenarios, success % |"
    )
    print("|---|---|---|---|")
    print("\n".join(long_ways))
    print(
        "\nLink 1's sweep alone (`open_way`: the way round it leaves open from the start, the short one if both):\n"
    )
    print("| family | solvable: the open way is the planner's | proved unsolvable: both ways shut |")
    print("|---|---|---|")
    print("\n".join(sweeps))


if __name__ == "__main__":
    main()
