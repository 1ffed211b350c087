"""Plot success and collision rate against timesteps for a run's checkpoints, beside the Lyapunov policy.

Every checkpoint (``ppo_<N>_steps.zip`` with its VecNormalize statistics) is
evaluated on the same fixed scenario set as training's callback (seed
``EVAL_SEED``); the Lyapunov policy on that set is the reference line::

    python -m train.curve runs/ppo-v4/checkpoints runs/ppo-v5/checkpoints --out docs/training-curve.png
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(prog="python -m train.curve", description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoints", type=Path, nargs="+", help="folders of ppo_<N>_steps.zip checkpoints")
    parser.add_argument(
        "--out", type=Path, required=True, help="PNG to write; the rates go to a CSV beside it"
    )
    parser.add_argument("--episodes", type=int, default=200, help="size of the evaluation set (default: 200)")
    parser.add_argument("--force", action="store_true", help="overwrite existing files")
    args = parser.parse_args(argv)

    from arm_nav_env.evaluation import run_episodes, summarize
    from arm_nav_env.files import check_writable, write_text
    from arm_nav_env.plotting import plt, save_figure
    from baselines import LyapunovPolicy
    from train.policy import load_policy
    from train.ppo import eval_scenarios

    check_writable(args.out, args.force)
    scenarios = eval_scenarios(args.episodes, {})
    found = sorted(
        (int(m.group(1)), path)
        for folder in args.checkpoints
        for path in folder.glob("ppo_*_steps.zip")
        if (m := re.fullmatch(r"ppo_(\d+)_steps\.zip", path.name))
    )
    rows = []
    for steps, path in found:
        summary = summarize(run_episodes(load_policy(path), scenarios))
        rows.append((steps, summary["success_rate"]["value"], summary["collision_rate"]["value"]))
        print(f"{steps:>9,d} steps: success {rows[-1][1]:.3f}, collision {rows[-1][2]:.3f}")
    reference = summarize(run_episodes(LyapunovPolicy(), scenarios))
    table = "timesteps,success_rate,collision_rate\n" + "".join(f"{s},{a},{b}\n" for s, a, b in rows)
    write_text(args.out.with_suffix(".csv"), table, force=args.force)

    steps = np.array([r[0] for r in rows]) / 1e6
    fig, ax = plt.subplots(figsize=(7, 3.6), dpi=110)
    for index, (name, colour) in enumerate((("success", "#3a78cc"), ("collision", "#d6584a"))):
        ax.plot(
            steps, [100 * r[1 + index] for r in rows], color=colour, marker="o", ms=3, label=f"PPO {name}"
        )
        ax.axhline(
            100 * reference[f"{name}_rate"]["value"], color=colour, ls="--", lw=1, label=f"Lyapunov {name}"
        )
    ax.set_xlabel("timesteps (millions)")
    ax.set_ylabel(f"% of {args.episodes} evaluation scenarios")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    ax.set_title("PPO checkpoints on the fixed evaluation set (deterministic policy)", fontsize=10)
    fig.tight_layout()
    save_figure(fig, args.out, force=args.force)
    print(f"wrote {args.out} and {args.out.with_suffix('.csv')}")


if __name__ == "__main__":
    main()
