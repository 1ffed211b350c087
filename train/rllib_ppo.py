"""Train Ray RLlib PPO on ``TwoLinkArmObstacles-v0``: on this machine, or on a Ray cluster.

The env is registered with ``tune.register_env``; each env runner steps the
native vector env (``gym_env_vectorize_mode="vector_entry_point"``: one batched
env of ``--num-envs-per-runner`` arms instead of as many Python envs).
Observations are rescaled to ``[-1, 1]`` by the observation space's fixed bounds
(Gymnasium's ``RescaleObservation``), so the checkpoint needs no statistics
beside it. The checkpoint evaluates like any policy::

    python -m arm_nav_train.rllib_ppo --out runs/rllib --iterations 50
    arm-nav compare --policy lyapunov --policy runs/rllib/checkpoint

On a cluster, start Ray there (``ray start --head`` on one node, ``ray start
--address HEAD:6379`` on the others) and run the same command on a node with
``RAY_ADDRESS=HEAD:6379`` (or ``--address``) and more ``--num-env-runners``.
"""

from __future__ import annotations

import json
import math
import os
import shlex
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from arm_nav_baselines.policy import BatchedPolicy
from arm_nav_env.core import EnvParams, as_params

ENV_NAME = "arm-nav-env/TwoLinkArmObstacles-v0"
"""The name the env is registered under with ``tune.register_env``."""
CHECKPOINT = "checkpoint"
"""The checkpoint's folder inside ``--out``."""
MODULE_PATH = ("learner_group", "learner", "rl_module", "default_policy")
"""Where the trained RLModule lies inside an RLlib (new API stack) checkpoint."""


@dataclass
class Args:
    """Command-line options of ``python -m arm_nav_train.rllib_ppo``."""

    out: Path = Path("runs/rllib")
    """Run folder: config, command, progress.csv and the checkpoint."""
    force: bool = False
    """Reuse a run folder that is not empty (its checkpoint is replaced)."""
    iterations: int = 50
    """RLlib training iterations (each collects ``--train-batch-size`` steps)."""
    num_env_runners: int = 0
    """Remote env runner actors (0: sample in the driver process)."""
    num_envs_per_runner: int = 16
    """Arms in each runner's native vector env."""
    train_batch_size: int = 4096
    """Env steps per iteration."""
    minibatch_size: int = 512
    """Samples per SGD step."""
    num_epochs: int = 10
    """SGD passes per iteration."""
    learning_rate: float = 3e-4
    """Adam's step size."""
    seed: int = 0
    """Seed of RLlib and the env."""
    address: str = ""
    """Ray cluster to join (``HEAD:6379``); default: ``RAY_ADDRESS`` if set, else a local Ray instance."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments of the env, as ``--env-kwarg key=value`` (YAML values)."""


def _problem(args: Args) -> str | None:
    from arm_nav_train.options import env_kwargs_problem, first_problem, output_problem, seed_problem

    for name in ("iterations", "num_envs_per_runner", "train_batch_size", "minibatch_size", "num_epochs"):
        if getattr(args, name) < 1:
            return f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}"
    if args.num_env_runners < 0:
        return f"--num-env-runners must be >= 0, got {args.num_env_runners}"
    if args.minibatch_size > args.train_batch_size:
        return f"--minibatch-size {args.minibatch_size} exceeds --train-batch-size {args.train_batch_size}"
    if not (math.isfinite(args.learning_rate) and args.learning_rate > 0):
        return f"--learning-rate must be finite and > 0, got {args.learning_rate}"
    return first_problem(
        lambda: seed_problem(args.seed),
        lambda: env_kwargs_problem(args.env_kwargs),
        lambda: address_problem(args.address or os.environ.get("RAY_ADDRESS", "")),
        lambda: output_problem(args.out, args.force),
    )


ADDRESS_TIMEOUT = 5.0
"""Seconds to wait for a Ray head's port to answer before refusing ``--address`` (Ray itself retries for
minutes)."""


def address_problem(address: str) -> str | None:
    """The refusal of a Ray address ``HOST:PORT`` (or ``ray://HOST:PORT``) whose port does not answer;
    ``""``, ``auto`` and ``local`` are left to Ray."""
    import socket

    if address in ("", "auto", "local"):
        return None
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        return f"--address {address}: not HOST:PORT (or auto)"
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=ADDRESS_TIMEOUT).close()
    except OSError as error:
        return f"--address {address}: no Ray head answers there ({error.strerror or error})"
    return None


def parse_args(argv: list[str] | None = None, prog: str = "python -m arm_nav_train.rllib_ppo") -> Args:
    """:class:`Args` from the command line, checked before Ray starts."""
    from arm_nav_train.options import parse_options

    return parse_options(
        Args, argv, prog=prog, description=__doc__.split("\n\n")[0],
        kinds={"out": Path}, problem=_problem,
    )  # fmt: skip


def make_env(config: Any) -> Any:
    """The env RLlib builds from ``config`` (its ``env_config``): the native vector env of
    ``config["num_envs"]`` arms when RLlib asks for a vector env, else one env; observations rescaled."""
    import gymnasium as gym
    from gymnasium.wrappers import RescaleObservation
    from gymnasium.wrappers.vector import RescaleObservation as RescaleVectorObservation

    import arm_nav_env  # noqa: F401  (registers the env in the runner's process)
    from arm_nav_env import TwoLinkArmObstaclesVectorEnv

    kwargs = dict(config)
    num_envs = kwargs.pop("num_envs", None)
    if num_envs is None:
        env = gym.make("TwoLinkArmObstacles-v0", **kwargs)
        low, high = _unit_bounds(env.observation_space.shape)
        return RescaleObservation(env, low, high)
    vector_env = TwoLinkArmObstaclesVectorEnv(num_envs=int(num_envs), **kwargs)
    low, high = _unit_bounds(vector_env.single_observation_space.shape)
    return RescaleVectorObservation(vector_env, low, high)


def _unit_bounds(shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """``[-1, 1]`` bounds in float32 (Gymnasium's Box warns about float64 ones)."""
    return np.full(shape, -1.0, dtype=np.float32), np.full(shape, 1.0, dtype=np.float32)


def build_config(args: Args) -> Any:
    """The RLlib ``PPOConfig`` of a run."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    return (
        PPOConfig()
        .environment(ENV_NAME, env_config=dict(args.env_kwargs))
        .env_runners(
            num_env_runners=args.num_env_runners,
            num_envs_per_env_runner=args.num_envs_per_runner,
            gym_env_vectorize_mode="vector_entry_point",
        )
        .training(
            train_batch_size_per_learner=args.train_batch_size,
            minibatch_size=args.minibatch_size,
            num_epochs=args.num_epochs,
            lr=args.learning_rate,
            gamma=0.99,
            lambda_=0.95,
        )
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=[256, 256], fcnet_activation="tanh"))
        .debugging(seed=args.seed)
    )


def train(args: Args) -> Path:
    """Train; returns the checkpoint folder."""
    from arm_nav_env.extras import require

    require("rllib", "python -m arm_nav_train.rllib_ppo")
    import ray
    from ray import tune

    from arm_nav_harness.outputs import prepare_output_dir, write_text

    out = prepare_output_dir(args.out, args.force)
    write_text(
        out / "config.json",
        json.dumps({"args": {**asdict(args), "out": str(args.out)}}, indent=2, default=str) + "\n",
        force=True,
    )
    write_text(out / "command.txt", shlex.join([sys.executable, "-m", "arm_nav_train.rllib_ppo", *sys.argv[1:]]) + "\n",
               force=True)  # fmt: skip
    address = args.address or os.environ.get("RAY_ADDRESS") or None
    ray.init(address=address, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
    try:
        tune.register_env(ENV_NAME, make_env)
        algo = build_config(args).build_algo()
        if args.num_env_runners:
            nodes = algo.env_runner_group.foreach_env_runner(
                lambda _runner: ray.get_runtime_context().get_node_id(), local_env_runner=False
            )
            print(
                f"{len(nodes)} env runners on {len(set(nodes))} node(s): {', '.join(n[:12] for n in nodes)}"
            )
        rows = []
        for iteration in range(1, args.iterations + 1):
            result = algo.train()
            runners = result.get("env_runners", {})
            row = {
                "iteration": iteration,
                "env_steps": int(runners.get("num_env_steps_sampled_lifetime", 0)),
                "episode_return_mean": float(runners.get("episode_return_mean", np.nan)),
                "episode_len_mean": float(runners.get("episode_len_mean", np.nan)),
            }
            rows.append(row)
            print(
                f"iteration {iteration}: {row['env_steps']:,d} steps, return {row['episode_return_mean']:.2f}, "
                f"length {row['episode_len_mean']:.1f}",
                flush=True,
            )
        table = ",".join(rows[0]) + "\n" + "".join(",".join(str(v) for v in r.values()) + "\n" for r in rows)
        write_text(out / "progress.csv", table, force=True)
        checkpoint = out / CHECKPOINT
        if checkpoint.exists():  # --force: the new checkpoint replaces the old one
            import shutil

            shutil.rmtree(checkpoint)
        algo.save_to_path(str(checkpoint.resolve()))
        algo.stop()
    finally:
        ray.shutdown()
    print(f"trained {args.iterations} iterations; checkpoint at {checkpoint}")
    return checkpoint


class RLlibPolicy(BatchedPolicy):
    """An RLlib PPO checkpoint as a policy with SB3's ``predict`` (the Gaussian's mean, deterministic).

    Observations are rescaled as in training (the space's bounds to ``[-1, 1]``); ``params`` is the env's
    (the defaults' if omitted).
    """

    checked_as = "this RLlib policy"

    def __init__(self, checkpoint: str | Path, params: EnvParams | None = None) -> None:
        import torch
        from ray.rllib.core.rl_module.rl_module import RLModule

        module_path = Path(checkpoint).joinpath(*MODULE_PATH)
        if not module_path.is_dir():
            raise ValueError(f"{checkpoint} is not an RLlib checkpoint: no {Path(*MODULE_PATH)} inside")
        try:
            self.module = RLModule.from_checkpoint(str(module_path.resolve()))
        except Exception as error:  # a truncated, empty or foreign module file raises any of many kinds
            reason = str(error).splitlines()[0] if str(error) else ""
            raise ValueError(
                f"{checkpoint} is not a readable RLlib checkpoint ({type(error).__name__}: {reason})"
            ) from None
        self.module.eval()
        params = as_params(params, "RLlibPolicy")
        low, high = params.observation_bounds()
        self.low, self.high = low.astype(np.float64), high.astype(np.float64)
        self.max_obstacles = params.max_obstacles
        self._torch = torch

    def predict_batch(
        self, batch: np.ndarray, state: Any, episode_start: np.ndarray | None, deterministic: bool
    ) -> tuple[np.ndarray, None]:
        """The Gaussian's means, clipped to the action space, for observations ``(N, D)``."""
        batch = batch.astype(np.float64)
        scaled = -1.0 + 2.0 * (batch - self.low) / (self.high - self.low)  # RescaleObservation's map
        with self._torch.no_grad():
            out = self.module.forward_inference(
                {"obs": self._torch.as_tensor(scaled, dtype=self._torch.float32)}
            )
        mean = out["action_dist_inputs"][:, :2].numpy()
        return np.clip(mean, -1.0, 1.0), None


def is_checkpoint(path: str | Path) -> bool:
    """Whether ``path`` is an RLlib checkpoint folder (holds ``rllib_checkpoint.json``)."""
    return (Path(path) / "rllib_checkpoint.json").is_file()


def main(argv: list[str] | None = None, prog: str = "python -m arm_nav_train.rllib_ppo") -> None:
    """Command-line entry point (``arm-nav rllib`` passes its own ``prog``)."""
    train(parse_args(argv, prog))


if __name__ == "__main__":
    main()
