"""Loading a trained model with its observation normalisation, as a plain ``predict`` policy of flat observations."""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np

from arm_nav_baselines.policy import BatchedPolicy

MODEL_FILE = "model.zip"
NORMALIZATION_FILE = "vecnormalize.pkl"
NORMALIZED_OBSERVATIONS = "arm_nav_normalized_observations"
"""The attribute a model carries inside its zip (SB3 saves it with the model's data): whether its network reads
VecNormalize-scaled observations, so that it cannot travel without its statistics unnoticed."""


def mark_normalization(model: Any, norm_obs: bool) -> None:
    """Record in ``model`` (and so in every zip it saves) whether it reads normalised observations."""
    setattr(model, NORMALIZED_OBSERVATIONS, bool(norm_obs))


class NormalizedPolicy(BatchedPolicy):
    """An SB3 model plus the VecNormalize statistics it was trained with.

    ``predict`` normalises raw env observations exactly as training did
    (``clip((obs − mean) / √(var + ε), ±clip_obs)``), then asks the model.
    """

    def __init__(
        self, model: Any, obs_rms: Any = None, clip_obs: float = 10.0, epsilon: float = 1e-8
    ) -> None:
        self.model = model
        self.obs_rms = obs_rms
        self.clip_obs = clip_obs
        self.epsilon = epsilon
        self.observation_shape = tuple(model.observation_space.shape)

    def normalize(self, observation: np.ndarray) -> np.ndarray:
        """The observation as the network saw it in training."""
        if self.obs_rms is None:
            return observation
        scaled = (observation - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + self.epsilon)
        return np.clip(scaled, -self.clip_obs, self.clip_obs).astype(np.float32)

    def checked(self, observation: Any) -> np.ndarray:
        """``observation`` as float32, or a ``ValueError`` if it is not of the model's shape."""
        observation = np.asarray(observation, dtype=np.float32)
        if observation.ndim not in (1, 2) or observation.shape[-1:] != self.observation_shape:
            raise ValueError(
                f"this model was trained on observations of shape {self.observation_shape}, got "
                f"{observation.shape[-1:]}: the env has a different max_obstacles (or is another env)"
            )
        return observation

    def predict_batch(
        self, batch: np.ndarray, state: Any, episode_start: np.ndarray | None, deterministic: bool
    ) -> tuple[np.ndarray, Any]:
        """The model's actions for raw observations ``(N, D)``, normalised as in training."""
        if deterministic and state is None and _has_mean_action(self.model):
            return _mean_action(self.model.policy, self.normalize(batch)), None
        return self.model.predict(self.normalize(batch), state, episode_start, deterministic)


class GoalPolicy(BatchedPolicy):
    """A model trained on the goal env's Dict observation (SAC + HER), as a policy of flat observations.

    ``predict`` splits raw flat observations into the goal env's Dict (:func:`arm_nav_env.goal_env.goal_observation`),
    normalises the entries VecNormalize normalised in training with its statistics (``obs_rms``: a dict by
    key, or ``None``), then asks the model, so the harness and ``arm-nav compare`` run it like any other policy.
    """

    checked_as = "this goal-env model"

    def __init__(
        self, model: Any, obs_rms: dict[str, Any] | None = None, clip_obs: float = 10.0, epsilon: float = 1e-8
    ) -> None:
        from arm_nav_env.goal_env import GOAL_DEPENDENT
        from arm_nav_env.observation import HEAD_SIZE, SLOT_FIELDS

        self.model = model
        self.obs_rms = obs_rms
        self.clip_obs = clip_obs
        self.epsilon = epsilon
        goal_free = model.observation_space["observation"].shape[0]
        self.max_obstacles = (goal_free + len(GOAL_DEPENDENT) - HEAD_SIZE) // len(SLOT_FIELDS)

    def normalize(self, batch: np.ndarray) -> dict[str, np.ndarray]:
        """The Dict observation of flat observations ``(N, D)``, as the network saw it in training."""
        from arm_nav_env.goal_env import goal_observation

        goal = goal_observation(np.asarray(batch, dtype=np.float32))
        if self.obs_rms is None:
            return goal
        for key, stats in self.obs_rms.items():  # VecNormalize's norm_obs_keys: maybe not all of them
            scaled = (goal[key] - stats.mean) / np.sqrt(stats.var + self.epsilon)
            goal[key] = np.clip(scaled, -self.clip_obs, self.clip_obs).astype(np.float32)
        return goal

    def predict_batch(
        self, batch: np.ndarray, state: Any, episode_start: np.ndarray | None, deterministic: bool
    ) -> tuple[np.ndarray, Any]:
        """The model's actions for raw flat observations ``(N, D)``."""
        return self.model.predict(self.normalize(batch), state, episode_start, deterministic)


def _has_mean_action(model: Any) -> bool:
    """Whether ``model``'s deterministic action is its actor's mean, clipped to a Box (SB3's
    ``ActorCriticPolicy`` with a diagonal Gaussian on a flat Box observation, unsquashed), which
    :func:`_mean_action` computes without the distribution objects SB3's ``predict`` builds each call."""
    from gymnasium import spaces
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy

    policy = model.policy
    return (
        type(policy) is ActorCriticPolicy
        and type(policy.action_dist) is DiagGaussianDistribution
        and not policy.squash_output
        and isinstance(policy.observation_space, spaces.Box)
        and isinstance(policy.action_space, spaces.Box)
    )


def _mean_action(policy: Any, observations: np.ndarray) -> np.ndarray:
    """SB3's deterministic ``predict`` of a :func:`_has_mean_action` policy on a batch ``(N, D)``, the same
    operations on the same modules (so the same numbers, tests/test_train.py), at a third less per call:
    the features, the actor's latent, the mean, clipped to the action space."""
    import torch
    from stable_baselines3.common.policies import BaseModel

    policy.set_training_mode(False)
    with torch.no_grad():
        observations = torch.as_tensor(observations, device=policy.device)
        features = BaseModel.extract_features(policy, observations, policy.pi_features_extractor)
        mean = policy.action_net(policy.mlp_extractor.forward_actor(features))
    return np.clip(mean.cpu().numpy(), policy.action_space.low, policy.action_space.high)


def load_policy(path: str | Path, device: str = "cpu") -> NormalizedPolicy:
    """Load a model and its VecNormalize statistics: ``model.zip`` (a file, or a run folder holding it)
    with ``vecnormalize.pkl`` beside it, or an rl-zoo3 run folder ``ENV_N`` holding ``ENV.zip`` and
    ``ENV/vecnormalize.pkl`` (the shipped model's layout).

    Raises ``ValueError`` naming the file if the model or the statistics
    cannot be read, and if the run's ``config.json`` says it trained with
    observation normalisation but no statistics lie beside the model (without
    them the policy would see unscaled observations and fail silently).
    """
    from stable_baselines3 import PPO

    path = Path(path)
    model_path = _model_in(path) if path.is_dir() else path
    if not model_path.exists():
        raise ValueError(
            f"no trained model at {model_path}: a run folder holds model.zip, an rl-zoo3 run folder "
            "ENV.zip beside a folder ENV/"
        )
    try:
        model = PPO.load(model_path, device=device)
    except Exception as error:  # SB3 raises many kinds for a truncated or foreign zip
        raise ValueError(
            f"{model_path} is not a readable SB3 model ({type(error).__name__}: {error})"
        ) from None
    stats_path = _normalization_beside(model_path)
    if stats_path is None:
        needs = getattr(model, NORMALIZED_OBSERVATIONS, None)
        if needs is None:  # a model from before the mark, or from elsewhere: its run's config.json says
            needs = _trained_with_normalized_observations(model_path)
        if needs:
            raise ValueError(
                f"{model_path} was trained with VecNormalize, but its vecnormalize.pkl is missing (looked "
                f"for {model_path.with_name(NORMALIZATION_FILE)} and {model_path.parent / model_path.stem / NORMALIZATION_FILE}); "
                "without it the policy sees unscaled observations"
            )
        return NormalizedPolicy(model)
    try:
        with stats_path.open("rb") as handle:
            vecnormalize = pickle.load(handle)
        norm_obs = vecnormalize.norm_obs
    except Exception as error:  # a corrupt or foreign pickle
        raise ValueError(
            f"{stats_path} is not readable VecNormalize statistics ({type(error).__name__}: {error})"
        ) from None
    if not norm_obs:
        return NormalizedPolicy(model)
    return NormalizedPolicy(model, vecnormalize.obs_rms, vecnormalize.clip_obs, vecnormalize.epsilon)


def _model_in(folder: Path) -> Path:
    """``model.zip`` of one of our run folders, else the one ``ENV.zip`` of an rl-zoo3 run folder (the
    zip with a folder ``ENV/`` of the same name beside it)."""
    if (folder / MODEL_FILE).exists():
        return folder / MODEL_FILE
    zoo = [path for path in sorted(folder.glob("*.zip")) if (folder / path.stem).is_dir()]
    return zoo[0] if len(zoo) == 1 else folder / MODEL_FILE


def _trained_with_normalized_observations(model_path: Path) -> bool:
    """Whether the run folder's ``config.json`` (beside the model, or one level up) records ``norm_obs``;
    ``ValueError`` if it exists but does not say (false only where no ``config.json`` is found)."""
    import json

    for folder in (model_path.parent, model_path.parent.parent):
        config = folder / "config.json"
        if config.is_file():
            try:
                normalize = json.loads(config.read_text(encoding="utf-8"))["resolved"]["normalize"]
            except (ValueError, KeyError, TypeError, UnicodeDecodeError):
                raise ValueError(
                    f"{model_path} does not record whether it reads normalised observations, and {config} "
                    "has no readable resolved.normalize entry to tell"
                ) from None
            return bool(normalize.get("norm_obs", False)) if isinstance(normalize, dict) else bool(normalize)
    return False


def _normalization_beside(model_path: Path) -> Path | None:
    """``vecnormalize.pkl`` beside ``model.zip`` (or in rl-zoo3's ``ENV/`` beside ``ENV.zip``);
    ``X_vecnormalize_N_steps.pkl`` for a checkpoint ``X_N_steps.zip``."""
    candidates = [
        model_path.with_name(NORMALIZATION_FILE),
        model_path.parent / model_path.stem / NORMALIZATION_FILE,
    ]
    stem = model_path.stem
    if stem.endswith("_steps"):
        prefix, _, steps = stem[: -len("_steps")].rpartition("_")
        candidates.insert(0, model_path.with_name(f"{prefix}_vecnormalize_{steps}_steps.pkl"))
    return next((c for c in candidates if c.exists()), None)
