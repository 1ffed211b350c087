"""``arm-nav``: compare policies, roll out one episode, reproduce the paper, train PPO.

Run ``arm-nav <command> --help`` for each command's options.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

SHIPPED_MODEL = Path(__file__).resolve().parent.parent / "train" / "models" / "ppo"
RANDOM_SET_SEED = 2026
"""Seed of the default random scenario set of ``arm-nav compare``."""


# -- policies ------------------------------------------------------------------


def make_policy(spec: str, env: Any) -> tuple[str, Any]:
    """``(name, policy)`` for ``lyapunov``, ``lyapunov-as-printed``, ``random`` or a saved SB3 model's path."""
    from arm_nav_env.evaluation import RandomPolicy
    from baselines import LyapunovPolicy

    if spec == "lyapunov":
        return "lyapunov", LyapunovPolicy.from_env(env)
    if spec == "lyapunov-as-printed":
        return "lyapunov-as-printed", LyapunovPolicy.from_env(env, variant="as-printed")
    if spec == "random":
        return "random", RandomPolicy(seed=0)
    path = Path(spec)
    if not path.exists():
        raise SystemExit(
            f"--policy {spec!r}: not 'lyapunov', 'lyapunov-as-printed', 'random' or an existing model path"
        )
    from train.policy import load_policy

    policy = load_policy(path)
    expected = env.observation_space.shape[-1:]
    if policy.observation_shape != expected:
        raise SystemExit(
            f"model {path} expects observations of shape {policy.observation_shape}, the env gives {expected}"
        )
    return (
        "ppo" if path.resolve() == SHIPPED_MODEL.resolve() else path.stem if path.is_file() else path.name,
        policy,
    )


# -- rollout -------------------------------------------------------------------


def rollout(args: argparse.Namespace) -> dict[str, Any]:
    """One episode with frames, a trajectory figure and a summary."""
    import gymnasium as gym

    import arm_nav_env  # noqa: F401
    from arm_nav_env.files import check_writable

    for target in (args.video, args.plot):
        if target is not None:
            check_writable(target, args.force)
    env = gym.make(
        "TwoLinkArmObstacles-v0", scenario=args.scenario, render_mode="rgb_array" if args.video else None
    )
    name, policy = make_policy(args.policy, env)
    episode = run_single_episode(env, policy, seed=args.seed, record=args.video is not None)
    base = env.unwrapped
    if args.video is not None:
        from arm_nav_env.video import write_video

        write_video(args.video, episode["frames"], fps=base.metadata["render_fps"], force=args.force)
    if args.plot is not None:
        from arm_nav_env.plotting import save_figure, trajectory_figure

        theta1, theta2 = np.array(episode["angles"]).T
        title = f"{name} on {args.scenario} (seed {args.seed}): {episode['outcome']}"
        fig = trajectory_figure(
            episode["scenario"],
            [(name, theta1, theta2)],
            l1=base.params.l1,
            l2=base.params.l2,
            d_max=getattr(policy, "d_max", None),
            title=title,
        )
        save_figure(fig, args.plot, force=args.force)
    summary = {key: episode[key] for key in ("outcome", "time", "path_length", "min_clearance", "steps")}
    print(
        f"{name} on {args.scenario} (seed {args.seed}): {summary['outcome']} after {summary['time']:.2f} s "
        f"({summary['steps']} steps), path {summary['path_length']:.2f} m, "
        f"smallest clearance {summary['min_clearance']:.3f} m"
    )
    for label, target in (("video", args.video), ("plot", args.plot)):
        if target is not None:
            print(f"{label}: {target}")
    env.close()
    return summary


def run_single_episode(
    env: Any, policy: Any, seed: int, record: bool, options: dict | None = None
) -> dict[str, Any]:
    """Step ``env`` with ``policy`` to the end of one episode; frames if ``record``."""
    obs, info = env.reset(seed=seed, options=options)
    base = env.unwrapped
    frames = [env.render()] if record else []
    angles = [base.joint_angles]
    while True:
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        angles.append(base.joint_angles)
        if record:
            frames.append(env.render())
        if terminated or truncated:
            break
    return {
        "scenario": base.scenario,
        "outcome": info["termination_reason"] or "timeout",
        "time": info["time"],
        "steps": info["episode_steps"],
        "path_length": info["episode_path_length"],
        "min_clearance": info["episode_min_clearance"],
        "angles": angles,
        "frames": frames,
    }


# -- compare -------------------------------------------------------------------

RATE_KEYS = ("success", "collision", "singularity", "timeout")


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
        json.dumps({"meta": meta, "results": results}, indent=1, default=_json_default) + "\n",
        force=True,
    )
    write_text(out / "results.csv", summary_csv(results), force=True)
    write_text(out / "episodes.csv", _csv(episodes), force=True)
    write_text(out / "table.md", table + "\n", force=True)
    _bar_chart(results, random_name, out / "outcomes.png")
    if args.videos > 0:
        _videos(policies, random_set, args.videos, out, sets)
    print(
        f"\nwrote {out}/: results.json, results.csv, episodes.csv, table.md, outcomes.png"
        + (", videos" if args.videos else "")
    )
    return results


def _json_default(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(type(value))


def _fmt_rate(metric: dict[str, float]) -> str:
    return f"{100 * metric['value']:.1f} [{100 * metric['low']:.1f}, {100 * metric['high']:.1f}]"


def _fmt_mean(metric: dict[str, float], digits: int = 1) -> str:
    if not math.isfinite(metric["value"]):
        return "—"
    if not math.isfinite(metric["low"]):
        return f"{metric['value']:.{digits}f}"
    return f"{metric['value']:.{digits}f} ± {(metric['high'] - metric['low']) / 2:.{digits}f}"


def markdown_table(results: dict[str, dict[str, Any]]) -> str:
    """One row per scenario set and policy; rates in % with 95% Wilson intervals."""
    header = (
        "| scenarios | policy | episodes | success % | collision % | singularity % | timeout % | "
        "time to target (s) | path length (m) | smallest clearance (m) | cost (steps) | mean ‖a‖ |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|"
    )
    rows = [header]
    set_names = list(next(iter(results.values())))
    for set_name in set_names:
        for policy_name, per_set in results.items():
            s = per_set[set_name]
            smallest = s["smallest_clearance"]
            rows.append(
                f"| {set_name} | {policy_name} | {s['episodes']} | "
                + " | ".join(_fmt_rate(s[f"{k}_rate"]) for k in RATE_KEYS)
                + f" | {_fmt_mean(s['time_to_target'])} | {_fmt_mean(s['path_length'])} | "
                f"{'—' if not math.isfinite(smallest) else f'{smallest:.3f}'} | {s['total_cost']:.0f} | "
                f"{_fmt_mean(s['mean_action_norm'], 2)} |"
            )
    return "\n".join(rows)


def summary_csv(results: dict[str, dict[str, Any]]) -> str:
    """One row per (policy, set, metric) with value and interval."""
    rows = []
    for policy_name, per_set in results.items():
        for set_name, summary in per_set.items():
            for metric, value in summary.items():
                if isinstance(value, dict):
                    rows.append({"policy": policy_name, "set": set_name, "metric": metric, **value})
                else:
                    rows.append(
                        {
                            "policy": policy_name,
                            "set": set_name,
                            "metric": metric,
                            "value": value,
                            "low": "",
                            "high": "",
                        }
                    )
    return _csv(rows)


def _csv(rows: Sequence[dict[str, Any]]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]) if rows else [])
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def _bar_chart(results: dict[str, dict[str, Any]], set_name: str, path: Path) -> None:
    from arm_nav_env.plotting import plt, save_figure

    fig, ax = plt.subplots(figsize=(7, 3.6), dpi=110)
    width = 0.8 / len(results)
    x = np.arange(len(RATE_KEYS))
    for index, (policy_name, per_set) in enumerate(results.items()):
        s = per_set[set_name]
        values = np.array([s[f"{k}_rate"]["value"] for k in RATE_KEYS]) * 100
        low = np.array([s[f"{k}_rate"]["low"] for k in RATE_KEYS]) * 100
        high = np.array([s[f"{k}_rate"]["high"] for k in RATE_KEYS]) * 100
        ax.bar(
            x + index * width - 0.4 + width / 2,
            values,
            width,
            yerr=[np.maximum(values - low, 0.0), np.maximum(high - values, 0.0)],
            capsize=3,
            label=policy_name,
        )
    ax.set_xticks(x, RATE_KEYS)
    ax.set_ylabel("% of episodes (95% Wilson CI)")
    ax.set_title(f"Outcomes on {set_name} ({s['episodes']} scenarios)", fontsize=10)
    ax.set_ylim(0, 100)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, force=True)


def _videos(policies: dict[str, Any], random_set: Sequence[Any], count: int, out: Path, sets: dict) -> None:
    """Side-by-side videos of the first two policies on paper-ex2 and the first ``count − 1`` random scenarios."""
    import gymnasium as gym

    from arm_nav_env.rendering import caption_frame
    from arm_nav_env.video import side_by_side, write_video

    names = list(policies)[:2]
    chosen = [
        ("paper-ex2", sets["paper-ex2"][0]),
        *((f"random-{i}", s) for i, s in enumerate(random_set[: count - 1])),
    ]
    for label, scenario in chosen:
        clips = []
        for name in names:
            env = gym.make("TwoLinkArmObstacles-v0", scenario=scenario, render_mode="rgb_array")
            episode = run_single_episode(env, policies[name], seed=0, record=True)
            clips.append([caption_frame(f, f"{name}: {episode['outcome']}") for f in episode["frames"]])
            fps = env.unwrapped.metadata["render_fps"]
            env.close()
        frames = side_by_side(*clips) if len(clips) == 2 else clips[0]
        write_video(out / f"{label}.mp4", frames, fps=fps, force=True)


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


# -- scenarios -----------------------------------------------------------------


def scenarios_command(args: argparse.Namespace) -> None:
    """Write a seeded random scenario set as JSON."""
    from arm_nav_env.core import EnvParams
    from arm_nav_env.files import write_text
    from arm_nav_env.scenario import scenarios_to_json

    scenarios = EnvParams().draw(["random"] * args.count, np.random.default_rng(args.seed))
    write_text(args.out, scenarios_to_json(scenarios) + "\n", force=args.force)
    print(f"wrote {args.count} scenarios to {args.out}")


# -- entry point -----------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    """The ``arm-nav`` argument parser."""
    parser = argparse.ArgumentParser(prog="arm-nav", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)

    c = commands.add_parser("compare", help="evaluate policies on the same scenarios (the main job)")
    c.add_argument(
        "--policy",
        action="append",
        default=None,
        help="policy to evaluate: lyapunov, lyapunov-as-printed, random, or a model path; repeat for several (default: lyapunov and the shipped PPO model)",
    )
    c.add_argument("--episodes", type=int, default=500, help="size of the random scenario set (default: 500)")
    c.add_argument(
        "--seed",
        type=int,
        default=RANDOM_SET_SEED,
        help=f"seed of the random scenario set (default: {RANDOM_SET_SEED})",
    )
    c.add_argument(
        "--scenarios",
        type=Path,
        default=None,
        help="JSON scenario file to use instead of the random set (see `arm-nav scenarios`)",
    )
    c.add_argument(
        "--out", type=Path, default=Path("results/compare"), help="output folder (default: results/compare)"
    )
    c.add_argument("--force", action="store_true", help="overwrite an existing, non-empty output folder")
    c.add_argument(
        "--videos",
        type=int,
        default=2,
        help="side-by-side videos to write: paper-ex2, then random scenarios (default: 2; 0 for none)",
    )
    c.add_argument("--batch-size", type=int, default=1024, help="envs stepped together (default: 1024)")
    c.add_argument("--no-progress", action="store_true", help="hide the progress bar")

    r = commands.add_parser("rollout", help="run one episode; write a video and a trajectory figure")
    r.add_argument(
        "--policy",
        default="lyapunov",
        help="lyapunov, lyapunov-as-printed, random, or a saved SB3 model (.zip or run folder) (default: lyapunov)",
    )
    r.add_argument(
        "--scenario",
        default="paper-ex1",
        help="random, paper-sim1, paper-ex1 or paper-ex2 (default: paper-ex1)",
    )
    r.add_argument("--seed", type=int, default=0, help="reset seed (default: 0)")
    r.add_argument("--video", type=Path, default=None, help="mp4 file to write")
    r.add_argument("--plot", type=Path, default=None, help="PNG trajectory figure to write")
    r.add_argument("--force", action="store_true", help="overwrite existing files")

    s = commands.add_parser("scenarios", help="write a seeded random scenario set as JSON")
    s.add_argument("--count", type=int, default=100, help="number of scenarios (default: 100)")
    s.add_argument("--seed", type=int, default=0, help="seed (default: 0)")
    s.add_argument("--out", type=Path, required=True, help="JSON file to write")
    s.add_argument("--force", action="store_true", help="overwrite an existing file")

    commands.add_parser(
        "reproduce", help="reproduce the paper's simulations (python -m baselines.reproduce)", add_help=False
    )
    commands.add_parser("train", help="train PPO (python -m train.ppo)", add_help=False)
    return parser


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``arm-nav`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["reproduce"]:
        from baselines.reproduce import main as reproduce_main

        return reproduce_main(argv[1:])
    if argv[:1] == ["train"]:
        from train.ppo import main as train_main

        return train_main(argv[1:])
    args = build_parser().parse_args(argv)
    from arm_nav_env.files import OutputExistsError

    try:
        if args.command == "compare":
            args.policy = args.policy or ["lyapunov", str(SHIPPED_MODEL)]
            compare(args)
        elif args.command == "rollout":
            rollout(args)
        elif args.command == "scenarios":
            scenarios_command(args)
    except OutputExistsError as error:
        raise SystemExit(f"arm-nav {args.command}: {error}") from None
    return None


if __name__ == "__main__":
    main()
