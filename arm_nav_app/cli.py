"""``arm-nav``: compare policies (here or on a Ray cluster), roll out one episode, record Minari datasets,
reproduce the paper, train PPO.

This module only parses the command line and dispatches to the commands in
:mod:`arm_nav_app`; the env package (``arm_nav_env``) knows nothing of them.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from arm_nav_app.compare import RANDOM_SET_SEED
from arm_nav_app.policies import policy_names_help
from arm_nav_env.scenario import FAMILIES, PRESETS


def _count(minimum: int, maximum: int | None = None) -> Callable[[str], int]:
    """An argparse type: a whole number in ``[minimum, maximum]``, else a message naming the rule."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{value} is below the smallest allowed, {minimum}")
        if maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"{value} is above the largest allowed, {maximum:,}")
        return value

    return parse


MAX_EPISODES = 1_000_000
SCENARIO_BYTES = 1_500
"""About what one random scenario holds in memory (its Python objects and results), bytes."""


def _episodes(text: str) -> int:
    """``--episodes``: at least 1, and refused with the memory it would need above :data:`MAX_EPISODES`."""
    value = _count(1)(text)
    if value > MAX_EPISODES:
        raise argparse.ArgumentTypeError(
            f"{value:,} episodes would need about {value * SCENARIO_BYTES / 2**30:,.1f} GiB of memory for the "
            f"scenarios and results; at most {MAX_EPISODES:,}"
        )
    return value


def _dataset_id(text: str) -> str:
    """``--dataset-id``: Minari's ``(namespace/)(env/)name-vN``."""
    from arm_nav_harness.dataset import DATASET_ID

    if not DATASET_ID.match(text):
        raise argparse.ArgumentTypeError(f"{text!r} is not a Minari dataset id: (namespace/)(env/)name-vN")
    return text


def build_parser() -> argparse.ArgumentParser:
    """The ``arm-nav`` argument parser."""
    parser = argparse.ArgumentParser(prog="arm-nav", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    _add_compare(commands)
    _add_rollout(commands)
    _add_scenarios(commands)
    _add_dataset(commands)
    for name, (module, what) in DELEGATED.items():
        commands.add_parser(name, help=f"{what} (python -m {module})", add_help=False)
    return parser


DELEGATED = {
    "reproduce": ("arm_nav_baselines.reproduce", "reproduce the paper's simulations"),
    "train": ("arm_nav_train.ppo", "train PPO"),
    "imitate": ("arm_nav_train.imitate", "behaviour cloning from the planner with DAgger, PPO's first stage"),
    "curve": ("arm_nav_train.curve", "plot a run's checkpoints against timesteps"),
    "gate": (
        "arm_nav_train.feasibility",
        "train the feasibility gate of ppo-gated on the planner's verdicts",
    ),
    "her": ("arm_nav_train.her", "train SAC + HER on the goal env, measured on held-out targets"),
    "zoo": ("arm_nav_train.zoo", "run an rl-zoo3 script with the env registered"),
    "rllib": ("arm_nav_train.rllib_ppo", "train Ray RLlib PPO"),
}
"""Commands that are another module's command line, by name: the module and what it does."""


def _delegate(name: str, argv: list[str]) -> None:
    """Run ``DELEGATED[name]``'s ``main`` on ``argv``, its usage lines naming ``arm-nav NAME``."""
    import importlib

    importlib.import_module(DELEGATED[name][0]).main(argv, prog=f"arm-nav {name}")


def _add_compare(commands: Any) -> None:
    c = commands.add_parser("compare", help="evaluate policies on the same scenarios (the main job)")
    c.add_argument(
        "--policy",
        action="append",
        default=None,
        help=f"policy to evaluate: {policy_names_help()}; repeat for several (default: "
        f"{', '.join(DEFAULT_POLICIES)}, less those whose extra is not installed)",
    )
    c.add_argument(
        "--family",
        action="append",
        default=None,
        choices=sorted(FAMILIES),
        help="scenario family to draw a set from; repeat for several (default: all of them, or none with --scenarios)",
    )
    c.add_argument(
        "--episodes",
        type=_episodes,
        default=500,
        help="scenarios drawn per family (default: 500)",
    )
    c.add_argument(
        "--seed",
        type=_count(0),
        default=RANDOM_SET_SEED,
        help=f"seed of the families' scenario sets (default: {RANDOM_SET_SEED})",
    )
    c.add_argument(
        "--scenarios",
        type=Path,
        default=None,
        help="JSON scenario file to evaluate (see arm-nav scenarios); replaces the default families",
    )
    c.add_argument(
        "--out", type=Path, default=Path("results/compare"), help="output folder (default: results/compare)"
    )
    c.add_argument("--force", action="store_true", help="overwrite an existing, non-empty output folder")
    c.add_argument(
        "--videos",
        type=_count(0),
        default=2,
        help="side-by-side videos of the first two policies: paper-ex2, then scenarios of the first family (default: 2; 0 for none)",
    )
    c.add_argument(
        "--batch-size", type=_count(1), default=4096,
        help="envs stepped together: the sets with the same env arguments, one after another (default: %(default)s)",
    )  # fmt: skip
    c.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    c.add_argument(
        "--address", default=None,
        help="run the episodes as Ray tasks on this cluster (HOST:PORT, or auto for RAY_ADDRESS or a running "
        "local one); needs the 'rllib' extra; the results are the local run's",
    )  # fmt: skip


def _add_rollout(commands: Any) -> None:
    r = commands.add_parser("rollout", help="run one episode; write a video and a trajectory figure")
    r.add_argument(
        "--policy",
        default="lyapunov",
        help=f"the policy: {policy_names_help()} (default: lyapunov)",
    )
    r.add_argument(
        "--scenario",
        default="paper-ex1",
        help=f"a preset ({', '.join(sorted(PRESETS))}) or a scenario family ({', '.join(FAMILIES)}) (default: paper-ex1)",
    )
    r.add_argument("--seed", type=_count(0), default=0, help="reset seed (default: 0)")
    r.add_argument("--video", type=Path, default=None, help="mp4 file to write")
    r.add_argument("--plot", type=Path, default=None, help="PNG trajectory figure to write")
    r.add_argument("--force", action="store_true", help="overwrite existing files")


def _add_scenarios(commands: Any) -> None:
    s = commands.add_parser("scenarios", help="write a seeded scenario set of a family as JSON")
    s.add_argument(
        "--family",
        default="random",
        choices=sorted(FAMILIES),
        help="scenario family (default: random)",
    )
    s.add_argument(
        "--count", type=_count(1, 1_000_000), default=100, help="number of scenarios (default: 100)"
    )
    s.add_argument("--seed", type=_count(0), default=0, help="seed (default: 0)")
    s.add_argument("--out", type=Path, required=True, help="JSON file to write")
    s.add_argument("--force", action="store_true", help="overwrite an existing file")


def _add_dataset(commands: Any) -> None:
    d = commands.add_parser(
        "dataset", help="a policy's episodes on a family's seeded set as a Minari dataset"
    )
    d.add_argument(
        "--policy", default="planner", help=f"the policy to record (default: planner): {policy_names_help()}"
    )
    d.add_argument(
        "--family", default="random", choices=sorted(FAMILIES), help="scenario family (default: random)"
    )
    d.add_argument("--episodes", type=_episodes, default=1000, help="episodes to record (default: 1000)")
    d.add_argument(
        "--seed", type=_count(0), default=RANDOM_SET_SEED,
        help=f"seed of the scenario set, as arm-nav compare's (default: {RANDOM_SET_SEED})",
    )  # fmt: skip
    d.add_argument(
        "--out", type=Path, default=None,
        help="the root of local Minari datasets to write into (default: $MINARI_DATASETS_PATH, else ~/.minari/datasets)",
    )  # fmt: skip
    d.add_argument(
        "--dataset-id", type=_dataset_id, default=None, help="Minari id (default: arm-nav/FAMILY/POLICY-v0)"
    )
    d.add_argument(
        "--batch-size", type=_count(1), default=1024, help="episodes per vector env (default: 1024)"
    )
    d.add_argument("--force", action="store_true", help="replace a dataset of the same id")


DEFAULT_POLICIES = ("lyapunov", "ppo", "ppo-gated", "planner", "lyapunov+filter", "ppo+filter")
"""What ``arm-nav compare`` evaluates without ``--policy``."""


def _installed_defaults() -> list[str]:
    """:data:`DEFAULT_POLICIES` less those whose extra is missing, which one line names."""
    from arm_nav_app.policies import policy_extra
    from arm_nav_env.extras import install_command, missing

    left_out: dict[str, list[str]] = {}
    for spec in DEFAULT_POLICIES:
        extra = policy_extra(spec)
        if extra is not None and missing(extra):
            left_out.setdefault(extra, []).append(spec)
    for extra, specs in left_out.items():
        print(
            f"arm-nav compare: left out {', '.join(specs)}: they need the '{extra}' extra ({install_command(extra)})",
            file=sys.stderr,
        )
    return [spec for spec in DEFAULT_POLICIES if not any(spec in specs for specs in left_out.values())]


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``arm-nav`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] and argv[0] in DELEGATED:
        return _delegate(argv[0], argv[1:])
    args = build_parser().parse_args(argv)
    from arm_nav_harness.outputs import OutputBusyError, OutputExistsError

    try:
        if args.command == "compare":
            from arm_nav_app.compare import compare

            args.policy = args.policy or _installed_defaults()
            args.family = args.family or ([] if args.scenarios is not None else list(FAMILIES))
            compare(args, argv)
        elif args.command == "rollout":
            from arm_nav_app.rollout import rollout

            rollout(args)
        elif args.command == "scenarios":
            from arm_nav_app.scenarios import scenarios_command

            scenarios_command(args)
        elif args.command == "dataset":
            from arm_nav_app.dataset import dataset_command

            dataset_command(args)
    except (OutputExistsError, OutputBusyError, ValueError) as error:  # our errors name the field and rule
        raise SystemExit(f"arm-nav {args.command}: {error}") from None
    return None


if __name__ == "__main__":
    main()
