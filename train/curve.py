"""Plot a run's evaluation curve (success and collision rate against timesteps), with the Lyapunov policy's rates on the same scenarios.

python -m train.curve train/models/ppo --out docs/training-curve.png
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> None:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(prog="python -m train.curve", description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path, help="run folder with evaluations.csv and config.json")
    parser.add_argument("--out", type=Path, required=True, help="PNG to write")
    parser.add_argument("--force", action="store_true", help="overwrite an existing file")
    args = parser.parse_args(argv)

    from arm_nav_env.evaluation import run_episodes, summarize
    from arm_nav_env.plotting import plt, save_figure
    from baselines import LyapunovPolicy
    from train.ppo import eval_scenarios

    with (args.run / "evaluations.csv").open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    config = json.loads((args.run / "config.json").read_text(encoding="utf-8"))
    env_kwargs = config["args"]["env_kwargs"]
    episodes = int(config["args"]["eval_episodes"])
    reference = summarize(
        run_episodes(LyapunovPolicy(), eval_scenarios(episodes, env_kwargs), env_kwargs=env_kwargs)
    )
    steps = np.array([float(r["timesteps"]) for r in rows]) / 1e6
    fig, ax = plt.subplots(figsize=(7, 3.6), dpi=110)
    for name, colour in (("success", "#3a78cc"), ("collision", "#d6584a")):
        ax.plot(
            steps,
            [100 * float(r[f"{name}_rate"]) for r in rows],
            color=colour,
            marker="o",
            ms=3,
            label=f"PPO {name}",
        )
        ax.axhline(
            100 * reference[f"{name}_rate"]["value"], color=colour, ls="--", lw=1, label=f"Lyapunov {name}"
        )
    ax.set_xlabel("timesteps (millions)")
    ax.set_ylabel(f"% of {episodes} evaluation scenarios")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    ax.set_title("PPO evaluation during training (deterministic policy, fixed scenario set)", fontsize=10)
    fig.tight_layout()
    save_figure(fig, args.out, force=args.force)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
