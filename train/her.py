"""Train SAC + HER on ``TwoLinkArmObstaclesGoal-v0``, measured on held-out targets as it learns.

The recipe is ``train/hyperparams/sac-her.yml`` (rl-baselines3-zoo format, keyed by env id; rl-zoo3's own
``train`` reads the same file). Before training and every ``--eval-freq`` steps the deterministic policy runs the fixed
evaluation set (seed ``EVAL_SEED``, drawn by the training env's random rules, never a training scenario)
under the env's own time limit, not training's shorter one; the rates go to ``evaluations.csv``, the
best model to ``best/``, the last to ``model.zip``::

    python -m arm_nav_train.her --out runs/her
    python -m arm_nav_train.her --env-kwarg min_random_obstacles=1 --env-kwarg max_random_obstacles=4 \\
        --out runs/her-random
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

DEFAULT_HYPERPARAMS = Path(__file__).with_name("hyperparams") / "sac-her.yml"
ENV_ID = "TwoLinkArmObstaclesGoal-v0"
GOAL_REWARD_KEYS = ("failure_penalty", "target_radius")
"""Env arguments of the goal env's reward (:class:`arm_nav_env.goal_env.TwoLinkArmObstaclesGoalEnv`), not of
:class:`arm_nav_env.EnvParams`."""
TRAINING_ONLY = ("max_episode_steps", *GOAL_REWARD_KEYS)
"""Keys of the recipe's ``env_kwargs`` that shape training alone: evaluation keeps the env's own time limit
and runs the flat env."""


@dataclass
class Args:
    """Command-line options of ``python -m arm_nav_train.her``."""

    total_timesteps: int | None = None
    """Environment steps to train for; default: ``n_timesteps`` of the hyperparameter file."""
    seed: int = 0
    """Seed of the env, the networks and the replay sampling."""
    torch_threads: int = 1
    """Torch CPU threads; the trained weights depend on it (one is also the fastest for these small networks)."""
    out: Path = Path("runs/her")
    """Run folder: config, evaluations, the best and the last model."""
    force: bool = False
    """Reuse a run folder that is not empty."""
    hyperparams: Path = DEFAULT_HYPERPARAMS
    """YAML hyperparameter file keyed by env id (its ``env_kwargs`` are the training env's)."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Env arguments over the file's ``env_kwargs``, given as ``--env-kwarg key=value`` (YAML values)."""
    eval_freq: int = 5_000
    """Evaluate every this many timesteps, and at the end."""
    eval_episodes: int = 200
    """Size of the fixed evaluation scenario set."""
    progress_bar: bool = False
    """Show a progress bar (tqdm and rich)."""


def parse_args(argv: list[str] | None = None, prog: str = "python -m arm_nav_train.her") -> Args:
    """Build :class:`Args` from the command line and check it; a bad value exits with a one-line message."""
    from arm_nav_train.options import parse_options

    return parse_options(
        Args,
        argv,
        prog=prog,
        description=__doc__.split("\n\n")[0].replace("``", ""),
        kinds={"total_timesteps": int},
        problem=_problem,
    )


def _problem(args: Args) -> str | None:
    """What is wrong with ``args``, if anything, as a message naming the option."""
    from arm_nav_train.options import (
        env_kwargs_problem,
        first_problem,
        hyperparams_problem,
        minimum_problem,
        output_problem,
        seed_problem,
    )

    return first_problem(
        lambda: minimum_problem(
            ("--total-timesteps", args.total_timesteps, 1),
            ("--eval-freq", args.eval_freq, 1),
            ("--eval-episodes", args.eval_episodes, 1),
            ("--torch-threads", args.torch_threads, 1),
        ),
        lambda: seed_problem(args.seed),
        lambda: hyperparams_problem(args.hyperparams, ENV_ID),
        lambda: env_kwargs_problem(args.env_kwargs, GOAL_REWARD_KEYS),
        lambda: _goal_reward_problem(args.env_kwargs),
        lambda: _learning_starts_problem(args),
        lambda: output_problem(args.out, args.force),
    )


def _learning_starts_problem(args: Args) -> str | None:
    """The refusal of a recipe whose learning starts before its first episode surely ended: HER samples
    only from ended episodes, so SB3 would fail there with a traceback."""
    params, env_kwargs, _ = recipe(args)
    limit = env_kwargs.get("max_episode_steps")
    starts = params.get("learning_starts", 100)  # SAC's default
    if limit is None:
        return (
            f"--hyperparams {args.hyperparams}: env_kwargs must set max_episode_steps (training's time limit)"
        )
    if starts < limit:
        return (
            f"--hyperparams {args.hyperparams}: learning_starts ({starts}) must be >= the training episodes' "
            f"max_episode_steps ({limit}): HER samples only from episodes that have ended"
        )
    return None


def _goal_reward_problem(env_kwargs: dict[str, Any]) -> str | None:
    """The refusal of a goal-reward ``--env-kwarg`` (``failure_penalty``, ``target_radius``) the goal env
    would refuse."""
    from arm_nav_env.goal_env import TwoLinkArmObstaclesGoalEnv

    try:
        TwoLinkArmObstaclesGoalEnv(**{key: env_kwargs[key] for key in GOAL_REWARD_KEYS if key in env_kwargs})
    except (TypeError, ValueError) as error:
        return f"--env-kwarg: {error}"
    return None


def recipe(args: Args) -> tuple[dict[str, Any], dict[str, Any], int]:
    """The file's SAC keywords, the training env's keywords (the file's, then ``--env-kwarg``) and the
    timesteps to train for."""
    from arm_nav_train.ppo import load_hyperparams

    params = load_hyperparams(args.hyperparams, ENV_ID)
    total = int(args.total_timesteps or params.pop("n_timesteps"))
    params.pop("n_timesteps", None)
    env_kwargs = {**params.pop("env_kwargs", {}), **args.env_kwargs}
    return params, env_kwargs, total


def train(args: Args) -> Path:
    """Run training; returns the path of the last model."""
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    import arm_nav_env  # noqa: F401  (registers the goal env)
    from arm_nav_harness.outputs import prepare_output_dir, write_text
    from arm_nav_train.callbacks import SuccessRateCallback
    from arm_nav_train.policy import mark_normalization
    from arm_nav_train.ppo import eval_scenarios, normalize_options, package_versions, save_final

    params, env_kwargs, total = recipe(args)
    normalize = normalize_options(params.pop("normalize", False))
    policy = params.pop("policy", "MultiInputPolicy")
    torch.set_num_threads(args.torch_threads)
    out = prepare_output_dir(args.out, args.force)
    env: Any = make_vec_env(ENV_ID, n_envs=1, seed=args.seed, env_kwargs=env_kwargs)
    if normalize:
        env = VecNormalize(env, gamma=params.get("gamma", 0.99), **normalize)
    model = SAC(policy, env, seed=args.seed, verbose=0, **params)
    mark_normalization(model, bool(normalize.get("norm_obs", False)))
    config = {
        "args": {**vars(args), "out": str(args.out), "hyperparams": str(args.hyperparams)},
        "resolved": {
            "total_timesteps": total,
            "env_kwargs": env_kwargs,
            "normalize": normalize,
            "policy": policy,
        },
        "versions": package_versions(),
    }
    write_text(out / "config.json", json.dumps(config, indent=2, default=str) + "\n", force=True)
    evaluation_kwargs = {k: v for k, v in env_kwargs.items() if k not in TRAINING_ONLY}
    scenarios = eval_scenarios(args.eval_episodes, evaluation_kwargs)
    evaluation = SuccessRateCallback(env, scenarios, evaluation_kwargs, args.eval_freq, out, 0, at_start=True)
    model.learn(total, callback=evaluation, progress_bar=args.progress_bar)
    if model.num_timesteps % args.eval_freq:
        evaluation.evaluate()
    return save_final(out, model, env)


def main(argv: list[str] | None = None, prog: str = "python -m arm_nav_train.her") -> None:
    """Command-line entry point (``arm-nav her`` passes its own ``prog``)."""
    from arm_nav_env.extras import require

    require("train", prog)
    train(parse_args(argv, prog))


if __name__ == "__main__":
    main()
