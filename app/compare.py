"""``arm-nav compare``: the policies on the paper's presets and a random (or user) scenario set."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path
from typing import Any

import numpy as np

from app.outputs import check_output_folder, output_folder
from app.policies import make_policy
from app.reports import bar_chart, csv_text, json_default, markdown_table, summary_csv
from app.videos import write_videos

RANDOM_SET_SEED = 2026
"""Seed of the default random scenario set of ``arm-nav compare``."""


def compare(args: argparse.Namespace, argv: list[str]) -> dict[str, Any]:
    """Evaluate policies on the paper's presets and a random (or user) scenario set.

    ``argv`` is the command line after ``arm-nav`` (recorded so that the
    results say how to make them again). Policies, scenarios and the output
    folder are checked before any episode runs; the folder is built aside and
    moved into place complete (:func:`app.outputs.output_folder`).
    """
    import gymnasium as gym

    import arm_nav_env
    from arm_nav_env.scenario import read_scenario_file

    check_output_folder(args.out, args.force)  # before anything is loaded or run
    env = gym.make("TwoLinkArmObstacles-v0")
    policies: dict[str, Any] = {}
    for spec in args.policy:
        name, policy = make_policy(spec, env)
        if name in policies:
            raise SystemExit(
                f"arm-nav compare: two policies are named {name!r} (--policy {spec}); give each a distinct one"
            )
        policies[name] = policy
    if args.scenarios is not None:
        random_name = Path(args.scenarios).stem
        try:
            random_set = read_scenario_file(args.scenarios)
            for index, scenario in enumerate(random_set):
                env.unwrapped.params.resolve(
                    scenario, where=f"scenario file {args.scenarios}: scenarios[{index}]"
                )
        except ValueError as error:
            raise SystemExit(f"arm-nav compare: {error}") from None
    else:
        random_name = "random"
        random_set = env.unwrapped.params.draw(["random"] * args.episodes, np.random.default_rng(args.seed))
    sets = {name: [arm_nav_env.PRESETS[name]] for name in ("paper-sim1", "paper-ex1", "paper-ex2")}
    if random_name in sets:  # a file named like a preset must not replace the preset's row
        random_name = f"{random_name} (file)"
    sets[random_name] = random_set

    with output_folder(args.out, args.force) as out:
        results = _run_and_write(args, argv, env, policies, sets, random_name, random_set, out)
    print(
        f"\nwrote {args.out}/: results.json, results.csv, episodes.csv, table.md, outcomes.png"
        + (", videos" if args.videos else "")
    )
    return results


def _run_and_write(
    args: argparse.Namespace,
    argv: list[str],
    env: Any,
    policies: dict[str, Any],
    sets: dict[str, list[Any]],
    random_name: str,
    random_set: list[Any],
    out: Path,
) -> dict[str, Any]:
    from arm_nav_env.evaluation import results_as_dicts, run_episodes, summarize
    from arm_nav_env.files import write_text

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
        "command": shlex.join(["arm-nav", *argv]),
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
