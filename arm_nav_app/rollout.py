"""``arm-nav rollout``: one episode, with a video and a trajectory figure."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from arm_nav_app.episodes import run_single_episode
from arm_nav_app.policies import make_policy


def rollout(args: argparse.Namespace) -> dict[str, Any]:
    """One episode with frames, a trajectory figure and a summary."""
    import gymnasium as gym

    import arm_nav_env  # noqa: F401
    from arm_nav_env.scenario import FAMILIES

    _check_outputs(args)
    _check_scenario(args.scenario)
    # A family that lifts Assumption 1 was asked for by name: the env allows its obstacles.
    lifted = args.scenario in FAMILIES and not FAMILIES[args.scenario].assumption_1
    env = gym.make(
        "TwoLinkArmObstacles-v0",
        scenario=args.scenario,
        render_mode="rgb_array" if args.video else None,
        enforce_assumption_1=not lifted,
    )
    name, policy = make_policy(args.policy, env)
    episode = run_single_episode(env, policy, seed=args.seed, record=args.video is not None)
    if args.video is not None:
        from arm_nav_harness.video import write_video

        write_video(args.video, episode["frames"], fps=env.unwrapped.metadata["render_fps"], force=args.force)
    if args.plot is not None:
        _write_figure(args, env.unwrapped.params, name, policy, episode)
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


def _check_outputs(args: argparse.Namespace) -> None:
    """The video and figure paths: their suffixes, their extras, distinct and writable."""
    from arm_nav_harness.outputs import check_writable

    for flag, target, suffixes in (
        ("--video", args.video, (".mp4",)),
        ("--plot", args.plot, (".png", ".pdf", ".svg")),
    ):
        if target is not None and target.suffix.lower() not in suffixes:
            raise SystemExit(f"arm-nav rollout: {flag} {target} must end in {' or '.join(suffixes)}")
    from arm_nav_env.extras import require

    for target, extras in ((args.video, ("render", "video")), (args.plot, ("plot",))):
        for extra in extras if target is not None else ():
            require(extra, f"arm-nav rollout --{'video' if target is args.video else 'plot'}")
    if args.video is not None and args.plot is not None and args.video.absolute() == args.plot.absolute():
        raise SystemExit(f"arm-nav rollout: --video and --plot are the same file {args.video}")
    for target in (args.video, args.plot):
        if target is not None:
            check_writable(target, args.force)


def _check_scenario(scenario: str) -> None:
    from arm_nav_env.scenario import FAMILIES, PRESETS

    choices = ["random", *sorted(set(FAMILIES) - {"random"}), *sorted(PRESETS)]
    if scenario not in choices:
        raise SystemExit(f"arm-nav rollout: --scenario must be one of {', '.join(choices)}, got {scenario!r}")


def _write_figure(
    args: argparse.Namespace, params: Any, name: str, policy: Any, episode: dict[str, Any]
) -> None:
    from arm_nav_harness.plotting import save_figure, trajectory_figure

    theta1, theta2 = np.array(episode["angles"]).T
    title = f"{name} on {args.scenario} (seed {args.seed}): {episode['outcome']}"
    fig = trajectory_figure(
        episode["scenario"],
        [(name, theta1, theta2)],
        l1=params.l1,
        l2=params.l2,
        d_max=getattr(policy, "d_max", None),
        title=title,
    )
    save_figure(fig, args.plot, force=args.force)
