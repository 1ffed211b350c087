"""Train Stable-Baselines3 PPO on ``TwoLinkArmObstacles-v0``.

One readable script: hyperparameters from ``train/hyperparams/ppo.yml`` (keyed by
env id, rl-baselines3-zoo format), the native vector env through the SB3
adapter, VecNormalize, an evaluation callback on a fixed seeded scenario set,
checkpoints, TensorBoard and a progress bar. The run folder keeps its config,
command, evaluations and the final model::

    python -m arm_nav_train.ppo --total-timesteps 3000000 --out runs/ppo
    python -m arm_nav_train.ppo --resume runs/ppo/checkpoints/ppo_1000000_steps.zip --out runs/ppo --force
"""

from __future__ import annotations

import json
import shlex
import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

DEFAULT_HYPERPARAMS = Path(__file__).with_name("hyperparams") / "ppo.yml"
EVAL_SEED = 20261213
"""Seed of the fixed evaluation scenario set, shared by training runs."""


@dataclass
class Args:
    """Command-line options of ``python -m arm_nav_train.ppo``."""

    env_id: str = "TwoLinkArmObstacles-v0"
    """Gymnasium id; the key into the hyperparameter file."""
    total_timesteps: int | None = None
    """Environment steps to train for in all; default: ``n_timesteps`` of the hyperparameter file."""
    n_envs: int | None = None
    """Parallel envs in the native vector env; default: the hyperparameter file's."""
    seed: int = 0
    """Seed of the env, the policy and the sampling."""
    device: str = "cpu"
    """Torch device; an MLP policy trains fastest on the CPU."""
    torch_threads: int = 0
    """Torch CPU threads (0: torch's default); the trained weights depend on it, so pin it to reproduce a run."""
    out: Path = Path("runs/ppo")
    """Run folder: config, command, checkpoints, TensorBoard logs, the final model."""
    force: bool = False
    """Reuse a run folder that is not empty (needed to resume into it)."""
    hyperparams: Path = DEFAULT_HYPERPARAMS
    """YAML hyperparameter file keyed by env id."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments of the env, given as ``--env-kwarg key=value`` (YAML values)."""
    eval_freq: int = 100_000
    """Evaluate every this many timesteps, and once more at the end if no evaluation ran."""
    eval_episodes: int = 200
    """Size of the fixed evaluation scenario set."""
    checkpoint_freq: int = 500_000
    """Save a checkpoint every this many timesteps (0: never)."""
    resume: Path | None = None
    """Checkpoint ``.zip`` to continue from; its VecNormalize statistics are loaded too."""
    progress_bar: bool = True
    """Show a progress bar (tqdm and rich)."""


def parse_args(argv: list[str] | None = None, prog: str = "python -m arm_nav_train.ppo") -> Args:
    """Build :class:`Args` from the command line and check it; each option's help is its field docstring.

    Every value is checked here, before anything is created: a bad one exits
    with a one-line message (argparse's ``error``).
    """
    from arm_nav_train.options import parse_options

    return parse_options(
        Args,
        argv,
        prog=prog,
        description=__doc__.split("\n\n")[0].replace("``", ""),
        kinds={"total_timesteps": int, "n_envs": int, "resume": Path},
        problem=_problem,
    )


VECTOR_ENV_ONLY = ("num_threads",)
"""``--env-kwarg`` keys of the vector env that are not :class:`arm_nav_env.EnvParams` fields."""


def _problem(args: Args) -> str | None:
    """What is wrong with ``args``, if anything, as a message naming the option."""
    from arm_nav_env import ENV_IDS
    from arm_nav_train.options import (
        checkpoint_problem,
        device_problem,
        env_kwargs_problem,
        first_problem,
        hyperparams_problem,
        minimum_problem,
        output_problem,
        seed_problem,
    )

    problem = minimum_problem(
        ("--n-envs", args.n_envs, 1),
        ("--total-timesteps", args.total_timesteps, 1),
        ("--eval-freq", args.eval_freq, 1),
        ("--eval-episodes", args.eval_episodes, 1),
        ("--checkpoint-freq", args.checkpoint_freq, 0),
        ("--torch-threads", args.torch_threads, 0),
    )
    if problem:
        return problem
    if args.env_id != ENV_IDS[0]:
        return f"--env-id must be {ENV_IDS[0]} (this command trains the arm env; the id keys the hyperparameters), got {args.env_id!r}"
    return first_problem(
        lambda: seed_problem(args.seed),
        lambda: device_problem(args.device),
        lambda: checkpoint_problem(args.resume) if args.resume is not None else None,
        lambda: hyperparams_problem(args.hyperparams, args.env_id),
        lambda: env_kwargs_problem(args.env_kwargs, VECTOR_ENV_ONLY),
        lambda: output_problem(args.out, args.force),
    )


def load_hyperparams(path: Path, env_id: str) -> dict[str, Any]:
    """The zoo-format entry for ``env_id``: ``policy_kwargs``, ``normalize`` and ``replay_buffer_kwargs``
    strings become dicts, ``replay_buffer_class: HerReplayBuffer`` SB3's class, ``lin_`` values schedules."""
    import yaml

    with path.open(encoding="utf-8") as handle:
        table = yaml.safe_load(handle)
    if env_id not in table:
        raise KeyError(f"{path} has no hyperparameters for {env_id!r} (keys: {sorted(table)})")
    params = dict(table[env_id])
    import torch.nn as nn

    from arm_nav_train import features
    from arm_nav_train.zoo import HYPERPARAMETER_NAMES

    namespace = {"__builtins__": {}, "dict": dict, "nn": nn}
    namespace.update({name: getattr(features, name) for name in HYPERPARAMETER_NAMES})
    for key in ("policy_kwargs", "normalize", "replay_buffer_kwargs"):
        if isinstance(params.get(key), str):
            # The zoo's convention; only dict(), nn.* and our extractors are in scope.
            params[key] = eval(params[key], namespace)
    if params.get("replay_buffer_class") == "HerReplayBuffer":  # the one class name the zoo resolves
        from stable_baselines3 import HerReplayBuffer

        params["replay_buffer_class"] = HerReplayBuffer
    for key in ("learning_rate", "clip_range"):
        value = params.get(key)
        if isinstance(value, str) and value.startswith("lin_"):
            params[key] = linear_schedule(float(value[len("lin_") :]))
    return params


def linear_schedule(initial: float) -> Callable[[float], float]:
    """The zoo's ``lin_<value>``: ``initial`` at the start of training, 0 at the end."""

    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial

    return schedule


def eval_scenarios(count: int, env_kwargs: dict[str, Any], family: str = "random") -> list:
    """The fixed evaluation set of ``family``: ``count`` scenarios drawn from its stream of :data:`EVAL_SEED`."""
    from arm_nav_env.core import EnvParams
    from arm_nav_env.scenario import family_rng

    drop = ("render_mode", "autoreset_mode", "scenario", "enforce_assumption_1")
    params = EnvParams(**{k: v for k, v in env_kwargs.items() if k not in drop})
    return params.draw([family] * count, family_rng(EVAL_SEED, family))


def family_rates(policy: Any, scenarios: list, env_kwargs: dict[str, Any], family: str) -> dict[str, float]:
    """Each outcome's rate for ``policy`` (deterministic) on ``scenarios`` of ``family``."""
    from arm_nav_harness.evaluation import OUTCOMES, run_episodes, summarize

    summary = summarize(run_episodes(policy, scenarios, env_kwargs=family_env_kwargs(env_kwargs, family)))
    return {name: summary[f"{name}_rate"]["value"] for name in OUTCOMES}


def family_env_kwargs(env_kwargs: dict[str, Any], family: str) -> dict[str, Any]:
    """``env_kwargs`` for evaluating on ``family``'s fixed set (its scenarios given per episode)."""
    from arm_nav_env.scenario import FAMILIES

    kwargs = {k: v for k, v in env_kwargs.items() if k not in ("scenario", "min_random_obstacles")}
    if not FAMILIES[family].assumption_1:
        kwargs["enforce_assumption_1"] = False
    return kwargs


def normalize_options(value: Any) -> dict[str, Any]:
    """A hyperparameter file's ``normalize`` entry as VecNormalize's keywords (``true``: observations and
    rewards; ``false`` or absent: none)."""
    return {"norm_obs": True, "norm_reward": True} if value is True else dict(value or {})


def train(args: Args) -> Path:
    """Run training; returns the path of the final model."""
    import torch

    from arm_nav_harness.outputs import prepare_output_dir
    from arm_nav_train.policy import mark_normalization

    params = load_hyperparams(args.hyperparams, args.env_id)
    n_envs = args.n_envs or int(params.pop("n_envs", 16))
    params.pop("n_envs", None)
    total = int(args.total_timesteps or params.pop("n_timesteps"))
    params.pop("n_timesteps", None)
    normalize = normalize_options(params.pop("normalize", False))
    policy = params.pop("policy", "MlpPolicy")
    if args.torch_threads < 0:
        raise ValueError(f"torch_threads must be >= 0 (0: torch's default), got {args.torch_threads}")
    if args.torch_threads:
        torch.set_num_threads(args.torch_threads)
    out = prepare_output_dir(args.out, args.force)
    config = _run_config(args, params, n_envs=n_envs, total=total, policy=policy, normalize=normalize)
    torch.manual_seed(args.seed)
    model, env = _model_and_env(args, params, n_envs=n_envs, policy=policy, normalize=normalize, out=out)
    mark_normalization(model, getattr(env, "norm_obs", False))
    if args.resume is not None:  # a checkpoint brings its own hyperparameters, not the file's
        config["resolved"].update(_checkpoint_hyperparams(model, env))
        config["hyperparams_entry"] = f"from the checkpoint {args.resume}"
    _write_run_record(out, config)
    _learn(args, model, env, n_envs=n_envs, total=total, out=out)
    return save_final(out, model, env)


def _run_config(
    args: Args, params: dict[str, Any], *, n_envs: int, total: int, policy: str, normalize: dict[str, Any]
) -> dict[str, Any]:
    """What ``config.json`` records: the options, the hyperparameters as resolved, the file's entry, versions."""
    import torch
    import yaml

    return {
        "args": {
            **asdict(args),
            "out": str(args.out),
            "hyperparams": str(args.hyperparams),
            "resume": str(args.resume) if args.resume else None,
        },
        "resolved": {
            "n_envs": n_envs,
            "total_timesteps": total,
            "torch_threads": torch.get_num_threads(),
            "policy": policy,
            "normalize": normalize,
            **{k: v for k, v in params.items() if k not in ("policy_kwargs", "learning_rate", "clip_range")},
        },
        "hyperparams_entry": yaml.safe_load(args.hyperparams.read_text(encoding="utf-8"))[args.env_id],
        "versions": package_versions(),
    }


def _model_and_env(
    args: Args, params: dict[str, Any], *, n_envs: int, policy: str, normalize: dict[str, Any], out: Path
) -> tuple[Any, Any]:
    """A new PPO model on the SB3 vector env (normalised as asked), or the ``--resume`` checkpoint's with its
    statistics."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    import arm_nav_env  # noqa: F401
    from arm_nav_env.sb3 import make_sb3_vec_env
    from arm_nav_train.policy import _normalization_beside

    venv = VecMonitor(make_sb3_vec_env(n_envs, seed=args.seed, **args.env_kwargs))
    tensorboard = str(out / "tensorboard")
    if args.resume is not None:
        stats = _normalization_beside(Path(args.resume))
        if normalize and stats is None:
            raise FileNotFoundError(f"no VecNormalize statistics beside checkpoint {args.resume}")
        env = VecNormalize.load(str(stats), venv) if stats is not None else venv
        return PPO.load(args.resume, env=env, device=args.device, tensorboard_log=tensorboard), env
    env = VecNormalize(venv, gamma=params.get("gamma", 0.99), **normalize) if normalize else venv
    model = PPO(
        policy, env, seed=args.seed, device=args.device, tensorboard_log=tensorboard, verbose=0, **params
    )
    return model, env


def _checkpoint_hyperparams(model: Any, env: Any) -> dict[str, Any]:
    """The hyperparameters a resumed checkpoint brings."""
    return {
        "normalize": {"norm_obs": getattr(env, "norm_obs", False), "norm_reward": getattr(env, "norm_reward", False)},
        "policy": type(model.policy).__name__,
        "policy_kwargs": model.policy_kwargs,
        **{key: getattr(model, key) for key in ("n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda",
                                               "ent_coef", "vf_coef", "max_grad_norm", "target_kl")},
        "learning_rate_now": model.lr_schedule(1.0),
    }  # fmt: skip


def _write_run_record(out: Path, config: dict[str, Any]) -> None:
    """``config.json`` (a resumed run into the same folder keeps the first's and adds its own) and
    ``command.txt``."""
    from arm_nav_harness.outputs import write_text

    config_name = "config.json"
    if (out / config_name).exists():
        config_name = f"config-resumed-{len(list(out.glob('config-resumed-*.json'))) + 1}.json"
    write_text(out / config_name, json.dumps(config, indent=2, default=str) + "\n", force=True)
    write_text(
        out / "command.txt",
        shlex.join([sys.executable, "-m", "arm_nav_train.ppo", *sys.argv[1:]]) + "\n",
        force=True,
    )


def _learn(args: Args, model: Any, env: Any, *, n_envs: int, total: int, out: Path) -> None:
    """Train up to ``total`` timesteps with the evaluation callback (and checkpoints); a run shorter than
    ``--eval-freq`` still evaluates once."""
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback

    from arm_nav_train.callbacks import SuccessRateCallback

    scenarios = eval_scenarios(args.eval_episodes, args.env_kwargs) if args.eval_freq > 0 else []
    evaluation = SuccessRateCallback(
        env, scenarios, args.env_kwargs, args.eval_freq, out, model.num_timesteps
    )
    callbacks: list[Any] = [evaluation]
    if args.checkpoint_freq > 0:
        callbacks.append(
            CheckpointCallback(
                save_freq=max(args.checkpoint_freq // n_envs, 1),
                save_path=str(out / "checkpoints"),
                name_prefix="ppo",
                save_vecnormalize=True,
            )
        )
    remaining = total - model.num_timesteps
    if remaining <= 0:
        return
    model.learn(
        remaining,
        callback=CallbackList(callbacks),
        reset_num_timesteps=args.resume is None,
        progress_bar=args.progress_bar,
        tb_log_name="ppo",
    )
    if evaluation.evaluations == 0:
        evaluation.evaluate()
        model.logger.dump(model.num_timesteps)


def save_final(out: Path, model: Any, env: Any) -> Path:
    """Write the model (and its statistics) atomically; the model's path."""
    from stable_baselines3.common.vec_env import VecNormalize

    from arm_nav_harness.outputs import write_atomically
    from arm_nav_train.policy import MODEL_FILE, NORMALIZATION_FILE

    write_atomically(out / MODEL_FILE, lambda tmp: model.save(tmp), force=True)
    if isinstance(env, VecNormalize):
        write_atomically(out / NORMALIZATION_FILE, lambda tmp: env.save(str(tmp)), force=True)
    env.close()
    print(f"trained {model.num_timesteps} timesteps; model at {out / MODEL_FILE}")
    return out / MODEL_FILE


def package_versions() -> dict[str, str]:
    """The versions of the packages a trained result depends on, for a run's ``config.json``."""
    from importlib.metadata import version

    return {
        name: version(name) for name in ("arm-nav-env", "gymnasium", "numpy", "stable-baselines3", "torch")
    }


def main(argv: list[str] | None = None, prog: str = "python -m arm_nav_train.ppo") -> None:
    """Command-line entry point (``arm-nav train`` passes its own ``prog``)."""
    from arm_nav_env.extras import require

    require("train", prog)
    train(parse_args(argv, prog))


if __name__ == "__main__":
    main()
