"""Behaviour cloning from the planner with DAgger: a PPO policy that starts where the ceiling is.

Stage 1 of the shipped model (stage 2 fine-tunes it with ``arm_nav_train.ppo --resume``).
The expert is :class:`arm_nav_baselines.PlannerPolicy` keeping ``demo_margin`` from every
obstacle (falling back to the planner's default margin, then to none, where the
wider one finds no path). Round 0 rolls the expert out on the training mixture;
each DAgger round rolls the *learner* out and labels the states it visits with
the expert's action from there (a fresh plan from the visited pose), so the
policy learns to recover from its own mistakes. After the last round the critic
is fitted to the learner's normalised discounted returns, so PPO's first updates
start from a sensible value function. The result is an SB3 ``PPO`` model with its
``VecNormalize`` statistics, which ``arm_nav_train.ppo --resume`` continues::

    python -m arm_nav_train.imitate --out runs/imitate
    python -m arm_nav_train.ppo --resume runs/imitate/model.zip --out runs/finetune ...

The held-out families (:data:`HELD_OUT`) never appear in training; every round is
evaluated on a fixed set of every family (``evaluations.csv``).
"""

from __future__ import annotations

import csv
import json
import shlex
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

TRAINING_FAMILIES = ("random", "clutter", "near-start")
"""The families the shipped model trains on (``random`` with 0–4 obstacles, so counts 0–8 are covered)."""
HELD_OUT = ("tiny", "unassumed")
"""Families no stage of the shipped model trains on: their rows of ``arm-nav compare`` measure generalisation."""
FINETUNE_HYPERPARAMS = Path(__file__).with_name("hyperparams") / "ppo-finetune.yml"


@dataclass
class Args:
    """Command-line options of ``python -m arm_nav_train.imitate``."""

    out: Path = Path("runs/imitate")
    """Run folder: config, command, checkpoints per round, evaluations.csv, the final model."""
    force: bool = False
    """Reuse a run folder that is not empty."""
    family: list[str] = field(default_factory=lambda: list(TRAINING_FAMILIES))
    """Scenario families of the training mixture (equal weights)."""
    min_random_obstacles: int = 0
    """Fewest obstacles of the random family in training."""
    demo_scenarios: int = 5000
    """Scenarios the expert is rolled out on in round 0."""
    rounds: int = 2
    """DAgger rounds after round 0."""
    round_scenarios: int = 1500
    """Scenarios the learner is rolled out on per DAgger round."""
    label_every: int = 3
    """Label every this many visited steps of a learner's episode (each label is a fresh plan)."""
    rollout_steps: int = 400
    """Longest episode of a DAgger round, steps."""
    demo_margin: float = 0.1
    """Clearance the expert keeps to every obstacle, m."""
    demo_solvable_only: bool = False
    """Round 0 demonstrates only the scenarios the expert finds a path in (by default the others stay in, the
    expert standing still: on a family where many have no way through, such as unassumed, those episodes are
    most of the data; leave them to a feasibility gate)."""
    epochs: int = 10
    """Passes over the demonstrations after round 0."""
    round_epochs: int = 4
    """Passes over the aggregated data after each DAgger round (the network is warm by then)."""
    batch_size: int = 2048
    """Samples per gradient step."""
    learning_rate: float = 1e-3
    """Adam's initial step size for the actor and the critic (decayed linearly to 0 within each fit)."""
    log_std: float = -1.6
    """The Gaussian's log standard deviation the saved policy explores with in PPO."""
    eval_episodes: int = 200
    """Scenarios per family of the fixed evaluation sets (seed arm_nav_train.ppo.EVAL_SEED)."""
    demonstrations: list[str] = field(default_factory=list)
    """Minari dataset ids (under MINARI_DATASETS_PATH) whose episodes are round 0's demonstrations, instead of
    rolling the expert out (``arm-nav dataset``, or ``--save-demonstrations`` of an earlier run)."""
    save_demonstrations: str = ""
    """Also write round 0's demonstrations as this Minari dataset id (under MINARI_DATASETS_PATH)."""
    seed: int = 0
    """Seed of the scenarios, the network and the sampling."""
    torch_threads: int = 0
    """Torch CPU threads (0: torch's default); pin it to reproduce a run."""
    hyperparams: Path = FINETUNE_HYPERPARAMS
    """The PPO hyperparameters (and network) the saved model carries into fine-tuning."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments of the env (rewards for the critic), as arm_nav_train.ppo's ``--env-kwarg``."""


def _problem(args: Args) -> str | None:
    from arm_nav_env.scenario import FAMILIES
    from arm_nav_train.options import (
        env_kwargs_problem,
        first_problem,
        hyperparams_problem,
        output_problem,
        seed_problem,
    )

    for name in ("demo_scenarios", "round_scenarios", "label_every", "rollout_steps", "epochs", "round_epochs",
                 "batch_size", "eval_episodes"):  # fmt: skip
        if getattr(args, name) < 1:
            return f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}"
    for name in ("rounds", "torch_threads", "min_random_obstacles"):
        if getattr(args, name) < 0:
            return f"--{name.replace('_', '-')} must be >= 0, got {getattr(args, name)}"
    if not (args.demo_margin >= 0 and np.isfinite(args.demo_margin)):
        return f"--demo-margin must be finite and >= 0, got {args.demo_margin}"
    if not (args.learning_rate > 0 and np.isfinite(args.learning_rate)):
        return f"--learning-rate must be finite and > 0, got {args.learning_rate}"
    for name in args.family:
        if name not in FAMILIES:
            return f"--family {name}: not a scenario family; known: {', '.join(sorted(FAMILIES))}"
    if "scenario" in args.env_kwargs:
        return "--env-kwarg scenario=...: the training scenarios are set by --family"
    if not np.isfinite(args.log_std):
        return f"--log-std must be finite, got {args.log_std}"
    if args.demonstrations and args.demo_solvable_only:
        return "--demo-solvable-only: round 0 reads its demonstrations from --demonstrations"
    if args.demonstrations and args.save_demonstrations:
        return "--save-demonstrations: round 0 already reads its demonstrations from --demonstrations"
    return first_problem(
        lambda: demonstrations_problem(args),
        lambda: seed_problem(args.seed),
        lambda: hyperparams_problem(args.hyperparams, "TwoLinkArmObstacles-v0"),
        lambda: env_kwargs_problem(args.env_kwargs),
        # --min-random-obstacles and --family join --env-kwarg in the training env's arguments.
        lambda: env_kwargs_problem(
            training_env_kwargs(args), flag="the training env (--family, --min-random-obstacles, --env-kwarg)"
        ),
        lambda: output_problem(args.out, args.force),
    )


def demonstrations_problem(args: Args) -> str | None:
    """What is wrong with ``--demonstrations`` or ``--save-demonstrations``: the extra, the id, the dataset."""
    if not (args.demonstrations or args.save_demonstrations):
        return None
    from arm_nav_env.extras import needs_message

    flag = "--demonstrations" if args.demonstrations else "--save-demonstrations"
    message = needs_message("dataset", flag)
    if message is not None:
        return message
    from arm_nav_harness.dataset import dataset_problem

    for dataset_id in args.demonstrations or [args.save_demonstrations]:
        problem = dataset_problem(dataset_id, exists=bool(args.demonstrations))
        if problem is not None:
            return f"{flag}: {problem}"
    return None


def parse_args(argv: list[str] | None = None, prog: str = "python -m arm_nav_train.imitate") -> Args:
    """:class:`Args` from the command line, checked before anything runs."""
    from arm_nav_train.options import parse_options

    return parse_options(
        Args,
        argv,
        prog=prog,
        description=__doc__.split("\n\n")[0],
        kinds={"out": Path, "hyperparams": Path},
        problem=_problem,
    )


def training_env_kwargs(args: Args) -> dict[str, Any]:
    """The env's keyword arguments in training: the mixture of ``--family`` plus ``--env-kwarg``."""
    from arm_nav_env.scenario import FAMILIES

    kwargs: dict[str, Any] = {
        "scenario": {name: 1.0 for name in args.family},
        "min_random_obstacles": args.min_random_obstacles,
        **args.env_kwargs,
    }
    if not all(FAMILIES[name].assumption_1 for name in args.family):
        kwargs["enforce_assumption_1"] = False
    return kwargs


class Expert:
    """The planner's action from any pose: a fresh plan from where the arm is, widest margin first."""

    def __init__(self, params: Any, margin: float) -> None:
        from arm_nav_baselines.planner import Planner

        arm = {"l1": params.l1, "l2": params.l2, "singularity_margin": params.singularity_margin,
               "v_max": params.v_max}  # fmt: skip
        default = Planner()
        margins = sorted({margin, default.margin, 0.0}, reverse=True)
        # Only the default margin refines its grid where no path is found: a wider or a zero margin
        # that fails gives way at once (a failed search at h/2 costs up to half a second). The expert
        # replans at every pose: no proof per step, and unpolished paths, which keep the spare its
        # demonstrations were recorded with.
        self.planners = [
            Planner(
                **arm,
                margin=m,
                refinements=default.refinements if m == default.margin else 0,
                certify=False,
                polish=False,
            )
            for m in margins
        ]
        self.step = params.v_max * params.dt
        self.max_obstacles = params.max_obstacles

    def plans(self, scenarios: list[Any]) -> list[Any]:
        """Plans of ``scenarios`` from their starts."""
        from arm_nav_baselines.planner import plan_with_fallback

        return plan_with_fallback(self.planners, scenarios)

    def label(self, observations: np.ndarray) -> np.ndarray:
        """The expert's action for each observation row; NaN rows where no margin finds a path."""
        from arm_nav_baselines.planner import follow_paths, scenario_of_observation
        from arm_nav_env.observation import unpack_observation

        fields = unpack_observation(observations, self.max_obstacles)
        positions = np.stack((fields.end_effector_x, fields.end_effector_y), axis=-1).astype(np.float64)
        scenarios = [
            replace(scenario_of_observation(fields, row), start=tuple(positions[row]))
            for row in range(len(observations))
        ]
        plans = self.plans(scenarios)
        actions = follow_paths(plans, positions, self.step)
        actions[[not plan.solvable for plan in plans]] = np.nan
        return actions


def roll_out(policy: Any, scenarios: list[Any], env_kwargs: dict[str, Any], max_steps: int) -> Any:
    """Run ``policy`` once on each scenario (deterministic), recording every step of every episode."""
    from arm_nav_harness.recording import record_episodes

    return record_episodes(policy, scenarios, env_kwargs=env_kwargs, max_episode_steps=max_steps)


def discounted(rewards: np.ndarray, episode: np.ndarray, gamma: float, *, forward: bool) -> np.ndarray:
    """Per-row discounted sums within each episode: of the rewards to come (``forward=False``, the
    return-to-go a critic predicts) or of those so far (``forward=True``, VecNormalize's running return)."""
    out = np.empty(len(rewards))
    rows = range(len(rewards)) if forward else range(len(rewards) - 1, -1, -1)
    total, previous = 0.0, -1
    for row in rows:
        if episode[row] != previous:
            total, previous = 0.0, episode[row]
        total = gamma * total + rewards[row]
        out[row] = total
    return out


def fit(
    model: Any, inputs: np.ndarray, targets: np.ndarray, *, part: str, epochs: int, batch_size: int,
    learning_rate: float, rng: np.random.Generator,
) -> float:  # fmt: skip
    """Regress the policy's mean action (``part="actor"``) or its value (``"critic"``) on ``targets``
    by mean squared error; returns the last epoch's mean loss."""
    import torch

    policy = model.policy
    actor = part == "actor"
    extractor = (
        policy.features_extractor
        if policy.share_features_extractor
        else (policy.pi_features_extractor if actor else policy.vf_features_extractor)
    )
    head = (policy.mlp_extractor.policy_net, policy.action_net) if actor else (
        policy.mlp_extractor.value_net, policy.value_net)  # fmt: skip
    # A shared extractor belongs to the actor: fitting the critic must not move the policy.
    trained = [*head, *([] if policy.share_features_extractor and not actor else [extractor])]
    parameters = [parameter for module in trained for parameter in module.parameters()]
    optimiser = torch.optim.Adam(parameters, lr=learning_rate)
    steps = epochs * -(-len(inputs) // batch_size)
    # Linear decay to 0: the last iterate is what is saved, so it must not carry a full step's noise.
    schedule = torch.optim.lr_scheduler.LambdaLR(optimiser, lambda step: 1.0 - step / steps)
    x_all = torch.as_tensor(inputs, dtype=torch.float32)
    y_all = torch.as_tensor(targets, dtype=torch.float32)
    loss_sum = 0.0
    for _ in range(epochs):
        order = torch.as_tensor(rng.permutation(len(inputs)))
        loss_sum, batches = 0.0, 0
        for begin in range(0, len(inputs), batch_size):
            pick = order[begin : begin + batch_size]
            with torch.set_grad_enabled(actor or not policy.share_features_extractor):
                features = extractor(x_all[pick])
            if actor:
                prediction = policy.action_net(policy.mlp_extractor.forward_actor(features))
            else:
                prediction = policy.value_net(policy.mlp_extractor.forward_critic(features)).squeeze(-1)
            loss = torch.nn.functional.mse_loss(prediction, y_all[pick])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            schedule.step()
            loss_sum, batches = loss_sum + float(loss.detach()), batches + 1
        loss_sum /= max(batches, 1)
    return loss_sum


def evaluate(policy: Any, count: int, env_kwargs: dict[str, Any]) -> dict[str, dict[str, float]]:
    """Every outcome's rate for ``policy`` on every family's fixed evaluation set."""
    from arm_nav_env.scenario import FAMILIES
    from arm_nav_train.ppo import eval_scenarios, family_rates

    return {
        name: family_rates(policy, eval_scenarios(count, env_kwargs, name), env_kwargs, name)
        for name in FAMILIES
    }


def imitate(args: Args) -> Path:
    """Run round 0 and the DAgger rounds; returns the path of the saved model."""
    import torch
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    from arm_nav_env.core import EnvParams
    from arm_nav_harness.outputs import prepare_output_dir
    from arm_nav_train.policy import NormalizedPolicy
    from arm_nav_train.ppo import load_hyperparams

    if args.torch_threads:
        torch.set_num_threads(args.torch_threads)
    torch.manual_seed(args.seed)
    # Round 0's scenarios have their own stream, so a run from a dataset of the same demonstrations
    # (--demonstrations) continues exactly as the run that rolled them out.
    demo_stream, training_stream = np.random.SeedSequence(args.seed).spawn(2)
    rng = np.random.default_rng(training_stream)
    out = prepare_output_dir(args.out, args.force)
    env_kwargs = training_env_kwargs(args)
    params = EnvParams(**env_kwargs)
    hyper = load_hyperparams(args.hyperparams, "TwoLinkArmObstacles-v0")
    model, venv, normalize = _student(args, hyper, env_kwargs)
    _write_run_record(args, out, env_kwargs, normalize)
    expert = Expert(params, args.demo_margin)
    began = time.perf_counter()
    samples = _demonstrations(args, params, expert, env_kwargs, np.random.default_rng(demo_stream))
    stats = None
    if venv.norm_obs:  # fixed at the demonstrations' statistics while imitating
        stats = RunningMeanStd(shape=samples.inputs.shape[1:])
        stats.update(samples.inputs.astype(np.float64))
        venv.obs_rms = stats
    frozen = NormalizedPolicy(model, stats, venv.clip_obs, venv.epsilon)
    rows: list[dict[str, Any]] = []
    for round_index in range(args.rounds + 1):
        if round_index > 0:
            samples = _dagger_samples(args, params, expert, frozen, env_kwargs, rng, samples)
        rows.append(_fit_actor(args, model, venv, frozen, samples, env_kwargs, rng, round_index, began, out))
    _fit_critic(args, model, venv, frozen, params, env_kwargs, rng, gamma=float(hyper.get("gamma", 0.99)))
    return _save_imitation(out, model, venv, rows, samples.collected)


@dataclass
class Samples:
    """The imitation data set so far: observations, the expert's actions, and the env steps it took."""

    inputs: np.ndarray
    labels: np.ndarray
    collected: int


def _student(
    args: Args, hyper: dict[str, Any], env_kwargs: dict[str, Any]
) -> tuple[Any, Any, dict[str, Any]]:
    """The PPO model to teach, on a normalised SB3 vector env, and the normalisation options."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from arm_nav_env.sb3 import make_sb3_vec_env
    from arm_nav_train.policy import mark_normalization
    from arm_nav_train.ppo import normalize_options

    n_envs = int(hyper.pop("n_envs", 16))
    hyper.pop("n_timesteps", None)
    normalize = normalize_options(hyper.pop("normalize", None))
    policy_name = hyper.pop("policy", "MlpPolicy")
    gamma = float(hyper.get("gamma", 0.99))
    venv = VecNormalize(
        VecMonitor(make_sb3_vec_env(n_envs, seed=args.seed, **env_kwargs)), gamma=gamma, **normalize
    )
    model = PPO(policy_name, venv, seed=args.seed, device="cpu", verbose=0, **hyper)
    mark_normalization(model, venv.norm_obs)
    with torch.no_grad():
        model.policy.log_std.fill_(args.log_std)
    return model, venv, normalize


def _write_run_record(args: Args, out: Path, env_kwargs: dict[str, Any], normalize: dict[str, Any]) -> None:
    """``config.json`` and ``command.txt`` of the run."""
    import torch

    from arm_nav_harness.outputs import write_text
    from arm_nav_train.ppo import package_versions

    config = {
        "args": {**asdict(args), "out": str(args.out), "hyperparams": str(args.hyperparams)},
        "resolved": {
            "env_kwargs": env_kwargs,
            "normalize": normalize,
            "held_out": list(HELD_OUT),
            "torch_threads": torch.get_num_threads(),
        },
        "versions": package_versions(),
    }
    write_text(out / "config.json", json.dumps(config, indent=2, default=str) + "\n", force=True)
    write_text(out / "command.txt", shlex.join([sys.executable, "-m", "arm_nav_train.imitate", *sys.argv[1:]]) + "\n",
               force=True)  # fmt: skip


def _demonstrations(
    args: Args, params: Any, expert: Expert, env_kwargs: dict[str, Any], rng: np.random.Generator
) -> Samples:
    """Round 0: the expert's own rollouts, or the episodes of ``--demonstrations``. Unsolvable scenarios
    stay in unless ``--demo-solvable-only``: the expert's answer there, standing still, is the safe one to
    learn."""
    from arm_nav_baselines.planner import PlannerPolicy

    if args.demonstrations:
        from arm_nav_harness.dataset import read_dataset

        read = [read_dataset(dataset_id) for dataset_id in args.demonstrations]
        episodes = sum(len(demos.terminated) for demos in read)
        print(f"round 0: {episodes:,d} episodes of Minari dataset {', '.join(args.demonstrations)}")
        return Samples(
            np.concatenate([demos.observations for demos in read]),
            np.concatenate([demos.actions for demos in read]),
            sum(demos.steps for demos in read),
        )
    scenarios = params.draw([params.scenario] * args.demo_scenarios, rng)
    plans = expert.plans(scenarios)
    if args.demo_solvable_only:
        kept = [row for row, plan in enumerate(plans) if plan.solvable]
        print(f"round 0: {len(kept):,d} of {len(scenarios):,d} scenarios have a path (--demo-solvable-only)")
        if not kept:
            raise SystemExit(
                f"--demo-solvable-only: none of round 0's {len(scenarios):,d} scenarios has a path"
            )
        scenarios, plans = [scenarios[row] for row in kept], [plans[row] for row in kept]
    teacher = PlannerPolicy(expert.planners[0], params)
    teacher.share_plans(scenarios, plans)
    demos = roll_out(teacher, scenarios, env_kwargs, args.rollout_steps)
    if args.save_demonstrations:
        from arm_nav_harness.dataset import write_dataset

        write_dataset(
            demos, args.save_demonstrations, env_kwargs=env_kwargs, algorithm_name="arm_nav_train.imitate expert",
            description=f"Round 0 of arm_nav_train.imitate (seed {args.seed}): the planner keeping "
            f"{args.demo_margin} m on {len(scenarios)} scenarios of {', '.join(args.family)}.",
        )  # fmt: skip
    return Samples(demos.observations, demos.actions, demos.steps)


def _dagger_samples(
    args: Args, params: Any, expert: Expert, frozen: Any, env_kwargs: dict[str, Any],
    rng: np.random.Generator, samples: Samples,
) -> Samples:  # fmt: skip
    """A DAgger round's data: the learner's own rollouts, every ``label_every``-th state labelled by the expert."""
    scenarios = params.draw([params.scenario] * args.round_scenarios, rng)
    visited = roll_out(frozen, scenarios, env_kwargs, args.rollout_steps)
    within = np.arange(len(visited.episode)) - np.searchsorted(visited.episode, visited.episode)
    picked = visited.observations[within % args.label_every == 0]
    new_labels = expert.label(picked)
    kept = np.isfinite(new_labels).all(axis=1)
    return Samples(
        np.concatenate((samples.inputs, picked[kept])),
        np.concatenate((samples.labels, new_labels[kept])),
        samples.collected + visited.steps,
    )


def _fit_actor(
    args: Args, model: Any, venv: Any, frozen: Any, samples: Samples, env_kwargs: dict[str, Any],
    rng: np.random.Generator, round_index: int, began: float, out: Path,
) -> dict[str, Any]:  # fmt: skip
    """Fit the actor to the samples, evaluate, print and checkpoint; the round's row of ``evaluations.csv``."""
    from arm_nav_harness.outputs import write_atomically

    loss = fit(
        model, frozen.normalize(samples.inputs), samples.labels, part="actor",
        epochs=args.round_epochs if round_index else args.epochs, batch_size=args.batch_size,
        learning_rate=args.learning_rate, rng=rng,
    )  # fmt: skip
    rates = evaluate(frozen, args.eval_episodes, env_kwargs)
    row = {"round": round_index, "timesteps": samples.collected, "samples": len(samples.inputs),
           "actor_loss": loss, "seconds": round(time.perf_counter() - began, 1)}  # fmt: skip
    for name, values in rates.items():
        row.update({f"{name}/{key}_rate": values[key] for key in ("success", "collision", "stalled")})
    print(
        f"round {round_index}: {len(samples.inputs):,d} samples, loss {loss:.4f}, "
        + ", ".join(f"{n} {v['success']:.3f}/{v['collision']:.3f}" for n, v in rates.items())
        + f" ({row['seconds']:.0f} s)",
        flush=True,
    )
    model.num_timesteps = samples.collected
    checkpoint = out / "checkpoints" / f"ppo_{samples.collected}_steps.zip"
    write_atomically(checkpoint, lambda tmp: model.save(tmp), force=True)
    write_atomically(checkpoint.with_name(f"ppo_vecnormalize_{samples.collected}_steps.pkl"),
                     lambda tmp: venv.save(str(tmp)), force=True)  # fmt: skip
    return row


def _fit_critic(
    args: Args, model: Any, venv: Any, frozen: Any, params: Any, env_kwargs: dict[str, Any],
    rng: np.random.Generator, *, gamma: float,
) -> None:  # fmt: skip
    """The critic: the learner's normalised discounted returns, as PPO's VecNormalize will scale them."""
    from stable_baselines3.common.running_mean_std import RunningMeanStd

    scenarios = params.draw([params.scenario] * args.round_scenarios, rng)
    own = roll_out(frozen, scenarios, env_kwargs, args.rollout_steps)
    returns = RunningMeanStd(shape=())
    returns.update(discounted(own.rewards, own.episode, gamma, forward=True))
    venv.ret_rms = returns
    scaled = np.clip(own.rewards / np.sqrt(returns.var + venv.epsilon), -venv.clip_reward, venv.clip_reward)
    targets = discounted(scaled, own.episode, gamma, forward=False)
    value_loss = fit(
        model, frozen.normalize(own.observations), targets, part="critic", epochs=args.epochs,
        batch_size=args.batch_size, learning_rate=args.learning_rate, rng=rng,
    )  # fmt: skip
    print(f"critic: {len(targets):,d} returns, loss {value_loss:.4f}", flush=True)


def _save_imitation(out: Path, model: Any, venv: Any, rows: list[dict[str, Any]], collected: int) -> Path:
    """``evaluations.csv``, the model and its statistics (atomically); the model's path."""
    from arm_nav_harness.outputs import write_atomically
    from arm_nav_train.policy import MODEL_FILE, NORMALIZATION_FILE

    with (out / "evaluations.csv").open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    model.num_timesteps = collected  # fine-tuning counts on from the steps imitation collected
    write_atomically(out / MODEL_FILE, lambda tmp: model.save(tmp), force=True)
    write_atomically(out / NORMALIZATION_FILE, lambda tmp: venv.save(str(tmp)), force=True)
    venv.close()
    print(f"imitated the planner on {collected:,d} steps; model at {out / MODEL_FILE}")
    return out / MODEL_FILE


def main(argv: list[str] | None = None, prog: str = "python -m arm_nav_train.imitate") -> None:
    """Command-line entry point (``arm-nav imitate`` passes its own ``prog``)."""
    from arm_nav_env.extras import require

    require("train", prog)
    imitate(parse_args(argv, prog))


if __name__ == "__main__":
    main()
