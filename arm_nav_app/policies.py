"""Policies by name for the ``arm-nav`` commands, and where the shipped PPO models and the feasibility gate are."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path
from typing import Any

SHIPPED_MODELS = {"ppo": 2, "ppo-plain": 1}
"""The shipped PPO models by policy name: their rl-zoo3 experiment ids (``train/models/ppo/ENV_<id>``).
``ppo`` imitates the planner and is fine-tuned by PPO on a mixture of families; ``ppo-plain`` is plain PPO
trained on the random family only (the model shipped before it)."""


def shipped_model(name: str = "ppo") -> Path:
    """The run folder of shipped model ``name`` (a key of :data:`SHIPPED_MODELS`), in rl-zoo3's layout
    (``train/models/ppo/TwoLinkArmObstacles-v0_<id>``, installed as package data)."""
    return Path(
        str(files("arm_nav_train") / "models" / "ppo" / f"TwoLinkArmObstacles-v0_{SHIPPED_MODELS[name]}")
    )


SHIPPED_GATED = {"ppo-gated": "ppo"}
"""Shipped policies that are a shipped model behind the shipped feasibility gate (``arm_nav_train.feasibility``):
the model's actions where the gate sees a way to the target, standing still where it sees none."""


def shipped_gate() -> Path:
    """The folder of the shipped feasibility gate (``train/models/gate``, installed as package data)."""
    return Path(str(files("arm_nav_train") / "models" / "gate"))


FILTER_SUFFIX = "+filter"


def _lyapunov(env: Any) -> Any:
    from arm_nav_baselines import LyapunovPolicy

    return LyapunovPolicy.from_env(env)


def _lyapunov_as_printed(env: Any) -> Any:
    from arm_nav_baselines import LyapunovPolicy

    return LyapunovPolicy.from_env(env, variant="as-printed")


def _planner(env: Any) -> Any:
    from arm_nav_baselines import PlannerPolicy

    return PlannerPolicy.from_env(env)


def _random(env: Any) -> Any:
    from arm_nav_harness.evaluation import RandomPolicy

    return RandomPolicy(seed=0)


BUILT_IN: dict[str, tuple[str, Any]] = {
    "lyapunov": ("the paper's law, eq. (5) with the corrected sign", _lyapunov),
    "lyapunov-as-printed": ("the law with u2's sign as printed (erratum E1)", _lyapunov_as_printed),
    "planner": ("the optimal planner's path, the ceiling", _planner),
    "random": ("uniform random actions", _random),
}
"""The policies built from the env alone, by name: what each is, and how it is made."""
SHIPPED_DESCRIPTIONS = {
    "ppo": "the shipped learned model",
    "ppo-plain": "the earlier one, plain PPO",
    "ppo-gated": "ppo behind the learned feasibility gate: it stands still where the gate sees no way through",
}


def policy_names_help() -> str:
    """Every policy name with what it is, for the commands' ``--help`` (the one list of them)."""
    named = [f"{name} ({what})" for name, (what, _) in BUILT_IN.items()]
    named += [f"{name} ({SHIPPED_DESCRIPTIONS[name]})" for name in (*SHIPPED_MODELS, *SHIPPED_GATED)]
    return (
        ", ".join(named) + ", or a model path (an SB3 .zip or run folder, an RLlib checkpoint); "
        f"any of them followed by {FILTER_SUFFIX} runs it through the safety filter"
    )


def make_policy(spec: str, env: Any, loaded: dict[Path, Any] | None = None) -> tuple[str, Any]:
    """``(name, policy)`` for a name of :data:`BUILT_IN` or :data:`SHIPPED_MODELS`, a saved SB3 model's
    path, an RLlib checkpoint folder (``arm_nav_train.rllib_ppo``), or any of those followed by ``+filter``
    (wrapped in :class:`arm_nav_baselines.SafetyFilter`).

    ``loaded``: SB3 models already loaded, by resolved path; a model found there is shared (its policy
    keeps no state between calls), one loaded here is added, so ``ppo`` and ``ppo+filter`` load it once.
    """
    if spec.endswith(FILTER_SUFFIX) and len(spec) > len(FILTER_SUFFIX):
        from arm_nav_baselines import SafetyFilter

        name, policy = make_policy(spec[: -len(FILTER_SUFFIX)], env, loaded)
        if isinstance(policy, SafetyFilter):
            raise SystemExit(f"--policy {spec!r}: the policy is already filtered")
        return name + FILTER_SUFFIX, SafetyFilter.from_env(policy, env)
    if spec in BUILT_IN:
        return spec, BUILT_IN[spec][1](env)
    if spec in SHIPPED_GATED:
        from arm_nav_env.core.params import params_of
        from arm_nav_train.feasibility import gated_policy, load_gate

        policy = make_policy(SHIPPED_GATED[spec], env, loaded)[1]
        gate, params = load_gate(shipped_gate()), params_of(env)
        if (gate.net.l1, gate.net.l2) != (params.l1, params.l2):  # the gate's geometry is this arm's
            raise SystemExit(
                f"--policy {spec}: its gate was trained for the arm l1={gate.net.l1}, l2={gate.net.l2}; "
                f"the env's has l1={params.l1}, l2={params.l2}"
            )
        return spec, gated_policy(policy, gate)
    path = shipped_model(spec) if spec in SHIPPED_MODELS else Path(spec)
    if not path.exists():
        names = ", ".join(repr(name) for name in (*BUILT_IN, *SHIPPED_MODELS, *SHIPPED_GATED))
        raise SystemExit(
            f"--policy {spec!r}: not {names} or an existing model path (any of them may end in {FILTER_SUFFIX!r})"
        )
    from arm_nav_train.rllib_ppo import is_checkpoint

    if is_checkpoint(path):
        return path.parent.name if path.name == "checkpoint" else path.name, _rllib_policy(path, env)
    from arm_nav_env.extras import require

    require("train", f"--policy {spec}")
    from arm_nav_train.policy import load_policy

    loaded = {} if loaded is None else loaded
    if path.resolve() not in loaded:
        loaded[path.resolve()] = load_policy(path)
    policy = loaded[path.resolve()]
    expected = env.observation_space.shape[-1:]
    if policy.observation_shape != expected:
        raise SystemExit(
            f"model {path} expects observations of shape {policy.observation_shape}, the env gives {expected}"
        )
    shipped = {shipped_model(key).resolve(): key for key in SHIPPED_MODELS}
    return shipped.get(path.resolve(), path.stem if path.is_file() else path.name), policy


def policy_extra(spec: str) -> str | None:
    """The extra a policy named ``spec`` needs beyond the core: ``train`` for the shipped models and SB3
    model paths, ``rllib`` for RLlib checkpoints, None for the built-in ones."""
    base = spec.removesuffix(FILTER_SUFFIX)
    if base in BUILT_IN:
        return None
    from arm_nav_train.rllib_ppo import is_checkpoint

    return "rllib" if is_checkpoint(Path(base)) else "train"


def _rllib_policy(path: Path, env: Any) -> Any:
    """An RLlib checkpoint's policy for ``env``'s arm and slots; a one-line exit without Ray."""
    try:
        import ray  # noqa: F401
    except ImportError:
        raise SystemExit(
            f"--policy {path}: an RLlib checkpoint needs Ray RLlib (pip install -e '.[rllib]', in its own "
            "venv: see the README)"
        ) from None
    from arm_nav_train.rllib_ppo import RLlibPolicy

    params = env.unwrapped.params
    return RLlibPolicy(path, params)
