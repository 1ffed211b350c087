"""``arm-nav dataset``: a policy's episodes on a family's seeded set as a local Minari dataset."""

from __future__ import annotations

import argparse
import math
import time
from typing import Any

import numpy as np


def default_dataset_id(family: str, policy_name: str) -> str:
    """``arm-nav/FAMILY/POLICY-v0``, the policy's name made a valid Minari name (``+`` becomes ``-``)."""
    return f"arm-nav/{family}/{policy_name.replace('+', '-').replace('/', '-')}-v0"


def dataset_command(args: argparse.Namespace) -> None:
    """Record ``args.policy`` on the ``args.family`` set ``arm-nav compare`` draws (same seed, same
    scenarios) through the vector env and write it as a Minari dataset, with reference scores: the mean
    return of the Lyapunov law (``ref_min_score``) and of the planner (``ref_max_score``) on those scenarios."""
    import gymnasium as gym

    from arm_nav_app.policies import make_policy
    from arm_nav_baselines import LyapunovPolicy, PlannerPolicy
    from arm_nav_env.extras import require
    from arm_nav_env.scenario import family, family_rng
    from arm_nav_harness.dataset import dataset_problem, write_dataset
    from arm_nav_harness.evaluation import run_episodes
    from arm_nav_harness.recording import record_episodes

    require("dataset", "arm-nav dataset")
    env_kwargs: dict[str, Any] = {"scenario": args.family}
    if not family(args.family).assumption_1:
        env_kwargs["enforce_assumption_1"] = False
    env = gym.make("TwoLinkArmObstacles-v0", **env_kwargs)
    name, policy = make_policy(args.policy, env)
    dataset_id = args.dataset_id or default_dataset_id(args.family, name)
    problem = dataset_problem(dataset_id, exists=False, root=args.out, force=args.force)
    if problem is not None:  # before any episode runs
        raise SystemExit(f"arm-nav dataset: {problem}")
    scenarios = env.unwrapped.params.draw([args.family] * args.episodes, family_rng(args.seed, args.family))
    began = time.perf_counter()
    recording = record_episodes(policy, scenarios, env_kwargs=env_kwargs, batch_size=args.batch_size)
    recorded = time.perf_counter() - began
    returns = np.bincount(recording.episode, weights=recording.rewards, minlength=len(scenarios))
    references = {
        # The recorded policy's own returns where it is the reference (no second run of the planner).
        which: math.fsum(returns) / len(returns) if name == reference_name else _mean_return(
            run_episodes(reference, scenarios, env_kwargs=env_kwargs, batch_size=args.batch_size))
        for which, reference_name, reference in (("ref_min_score", "lyapunov", LyapunovPolicy.from_env(env)),
                                                 ("ref_max_score", "planner", PlannerPolicy.from_env(env)))
    }  # fmt: skip
    folder = write_dataset(
        recording, dataset_id, env_kwargs=env_kwargs, root=args.out, force=args.force,
        algorithm_name=name, **references,
        description=f"{name} on {args.episodes} scenarios of the {args.family} family (seed {args.seed}, the set "
        f"arm-nav compare --family {args.family} --seed {args.seed} draws), arm-nav dataset.",
    )  # fmt: skip
    size = sum(path.stat().st_size for path in folder.rglob("*") if path.is_file())
    print(
        f"wrote Minari dataset {dataset_id} to {folder}: {args.episodes:,d} episodes, {recording.steps:,d} steps, "
        f"{size / 2**20:.1f} MiB; recorded in {recorded:.1f} s; ref_min_score {references['ref_min_score']:.3f} "
        f"(lyapunov), ref_max_score {references['ref_max_score']:.3f} (planner)"
    )


def _mean_return(results: list[Any]) -> float:
    return math.fsum(result.episode_return for result in results) / len(results)
