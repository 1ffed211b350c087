"""``arm-nav compare``: the policies on the paper's presets and a random (or user) scenario set."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from app.policies import make_policy
from app.reports import bar_chart, csv_text, json_default, markdown_table, summary_csv
from app.videos import write_videos

RANDOM_SET_SEED = 2026
"""Seed of the default random scenario set of ``arm-nav compare``."""


def compare(args: argparse.Namespace) -> dict[str, Any]:
    """Evaluate policies on the paper's presets and a random (or user) scenario set."""
    import gymnasium as gym

    import arm_nav_env
    from arm_nav_env.evaluation import results_as_dicts, run_episodes, summarize
    from arm_nav_env.files import prepare_output_dir, write_text
    from arm_nav_env.scenario import scenarios_from_json

    out = prepare_output_dir(args.out, args.force)
    env = gym.make("TwoLinkArmObstacles-v0")
    policies = dict(make_policy(spec, env) for spec in args.policy)
    if args.scenarios is not None:
        random_name = Path(args.scenarios).stem
        random_set = scenarios_from_json(Path(args.scenarios).read_text(encoding="utf-8"))
        for scenario in random_set:
            env.unwrapped.params.resolve(scenario)
    else:
        random_name = "random"
        random_set = env.unwrapped.params.draw(["random"] * args.episodes, np.random.default_rng(args.seed))
    sets = {name: [arm_nav_env.PRESETS[name]] for name in ("paper-sim1", "paper-ex1", "paper-ex2")}
    sets[random_name] = random_set

    total = len(policies) * sum(len(s) for s in sets.values())
    progress = _progress_bar(total, enabled=not args.no_progress)
    results: dict[str, dict[str, Any]] = {}
    episodes: list[dict[str, Any]] = []
    for policy_name, policy in policies.items():
        results[policy_name] = {}
        for set_name, scenarios in sets.items():
            runs = run_episodes(policy, scenarios, batch_size=args.batch_size, progress=progress.update)
            results[policy_name][set_name] = summarize(runs)
            for index, row in enumerate(results_as_dicts(runs)):
                episodes.append({"policy": policy_name, "set": set_name, "index": index, **row})
    progress.close()

    table = markdown_table(results)
    print(table)
    meta = {
        "random_set": {
            "name": random_name,
            "episodes": len(random_set),
            "seed": None if args.scenarios else args.seed,
        },
        "policies": {
            name: repr(policy) if name.startswith("lyapunov") else str(spec)
            for (name, policy), spec in zip(policies.items(), args.policy, strict=True)
        },
        "command": " ".join(["arm-nav", *sys.argv[2:]])
        if sys.argv[1:2] == ["compare"]
        else "arm-nav compare",
    }
    write_text(
        out / "results.json",
        json.dumps({"meta": meta, "results": results}, indent=1, default=json_default) + "\n",
        force=True,
    )
    write_text(out / "results.csv", summary_csv(results), force=True)
    write_text(out / "episodes.csv", csv_text(episodes), force=True)
    write_text(out / "table.md", table + "\n", force=True)
    bar_chart(results, random_name, out / "outcomes.png")
    if args.videos > 0:
        write_videos(policies, random_set, args.videos, out, sets)
    print(
        f"\nwrote {out}/: results.json, results.csv, episodes.csv, table.md, outcomes.png"
        + (", videos" if args.videos else "")
    )
    return results


class _NoProgress:
    def update(self, _n: int = 1) -> None: ...

    def close(self) -> None: ...


def _progress_bar(total: int, enabled: bool) -> Any:
    if not enabled:
        return _NoProgress()
    try:
        from tqdm import tqdm
    except ImportError:
        return _NoProgress()
    return tqdm(total=total, unit="episode", desc="compare", file=sys.stderr)
