"""Plot success and collision rate against timesteps for a run's checkpoints, family by family.

Every checkpoint (``ppo_<N>_steps.zip`` with its VecNormalize statistics, if
any) is evaluated on the fixed evaluation set of each ``--family`` (seed
``EVAL_SEED``, the sets of training's callback and of ``arm_nav_train.imitate``); the
Lyapunov policy on the same sets is the reference::

    python -m arm_nav_train.curve runs/imitate/checkpoints runs/finetune/checkpoints \\
        --family random --family tiny --family unassumed --out docs/training-curve.png
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np


def checkpoints_in(folders: list[Path]) -> list[tuple[int, Path]]:
    """``(timesteps, path)`` of every ``ppo_<N>_steps.zip`` in ``folders``, by timesteps."""
    return sorted(
        (int(m.group(1)), path)
        for folder in folders
        for path in folder.glob("ppo_*_steps.zip")
        if (m := re.fullmatch(r"ppo_(\d+)_steps\.zip", path.name))
    )


def main(argv: list[str] | None = None, prog: str = "python -m arm_nav_train.curve") -> None:
    """Command-line entry point (``arm-nav curve`` passes its own ``prog``)."""
    from arm_nav_env.extras import require

    require("train", prog)
    parser, args = _parse(argv, prog)
    from arm_nav_baselines import LyapunovPolicy
    from arm_nav_harness.outputs import check_writable, write_text
    from arm_nav_train.policy import load_policy
    from arm_nav_train.ppo import eval_scenarios, family_rates

    families = args.family or ["random"]
    try:
        check_writable(args.out, args.force)
        check_writable(args.out.with_suffix(".csv"), args.force)
    except (FileExistsError, ValueError) as error:
        parser.error(str(error))
    found = checkpoints_in(args.checkpoints)
    if not found:
        parser.error(f"no ppo_<N>_steps.zip checkpoints in {', '.join(map(str, args.checkpoints))}")
    sets = {name: eval_scenarios(args.episodes, {}, name) for name in families}

    def rates(policy: object, name: str) -> tuple[float, float]:
        found = family_rates(policy, sets[name], {}, name)
        return found["success"], found["collision"]

    rows = []
    for steps, path in found:
        policy = load_policy(path)
        for name in families:
            rows.append((steps, name, *rates(policy, name)))
            print(f"{steps:>9,d} steps, {name}: success {rows[-1][2]:.3f}, collision {rows[-1][3]:.3f}")
    reference = {name: rates(LyapunovPolicy(), name) for name in families}
    table = "timesteps,family,success_rate,collision_rate\n" + "".join(
        f"{s},{n},{a},{b}\n" for s, n, a, b in rows
    )
    write_text(args.out.with_suffix(".csv"), table, force=args.force)
    _plot(rows, reference, families, args.episodes, args.out, args.force)
    print(f"wrote {args.out} and {args.out.with_suffix('.csv')}")


def _parse(argv: list[str] | None, prog: str) -> tuple[argparse.ArgumentParser, argparse.Namespace]:
    from arm_nav_env.scenario import FAMILIES

    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoints", type=Path, nargs="+", help="folders of ppo_<N>_steps.zip checkpoints")
    parser.add_argument(
        "--out", type=Path, required=True, help="PNG to write; the rates go to a CSV beside it"
    )
    parser.add_argument(
        "--episodes", type=int, default=200, help="size of each evaluation set (default: 200)"
    )
    parser.add_argument(
        "--family", action="append", choices=sorted(FAMILIES), default=None,
        help="scenario family to evaluate on (repeatable; default: random)",
    )  # fmt: skip
    parser.add_argument("--force", action="store_true", help="overwrite existing files")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    return parser, args


def _plot(
    rows: list[tuple[int, str, float, float]], reference: dict[str, tuple[float, float]], families: list[str],
    episodes: int, out: Path, force: bool,
) -> None:  # fmt: skip
    """The success and collision rates against timesteps, the law's as dotted lines."""
    from arm_nav_harness.plotting import plt, save_figure

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), dpi=110, sharex=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for index, (ax, label) in enumerate(zip(axes, ("success", "collision"), strict=True)):
        for colour, name in zip(colours, families, strict=False):
            mine = [r for r in rows if r[1] == name]
            ax.plot(
                np.array([r[0] for r in mine]) / 1e6, [100 * r[2 + index] for r in mine],
                color=colour, marker="o", ms=3, label=name,
            )  # fmt: skip
            ax.axhline(100 * reference[name][index], color=colour, ls=":", lw=1)
        ax.set_xlabel("timesteps (millions)")
        ax.set_ylabel(f"{label} % of {episodes} scenarios")
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
        ax.set_title(f"{label} (dotted: the Lyapunov law)", fontsize=10)
    axes[0].legend(fontsize=8)
    fig.suptitle("checkpoints on the fixed evaluation sets (deterministic policy)", fontsize=10)
    fig.tight_layout()
    save_figure(fig, out, force=force)


if __name__ == "__main__":
    main()
