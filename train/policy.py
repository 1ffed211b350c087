"""Loading a trained PPO model with its observation normalisation, as a plain ``predict`` policy."""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np

MODEL_FILE = "model.zip"
NORMALIZATION_FILE = "vecnormalize.pkl"


class NormalizedPolicy:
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

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Actions for one raw observation or a batch, as an SB3 model's ``predict``."""
        observation = np.asarray(observation, dtype=np.float32)
        if observation.shape[-1:] != self.observation_shape:
            raise ValueError(
                f"this model was trained on observations of shape {self.observation_shape}, got "
                f"{observation.shape[-1:]}: the env has a different max_obstacles (or is another env)"
            )
        return self.model.predict(self.normalize(observation), state, episode_start, deterministic)


def load_policy(path: str | Path, device: str = "cpu") -> NormalizedPolicy:
    """Load ``model.zip`` (a file, or a run folder holding it) and the ``vecnormalize.pkl`` beside it."""
    from stable_baselines3 import PPO

    path = Path(path)
    model_path = path / MODEL_FILE if path.is_dir() else path
    if not model_path.exists():
        raise FileNotFoundError(f"no trained model at {model_path}")
    model = PPO.load(model_path, device=device)
    stats_path = _normalization_beside(model_path)
    if stats_path is None:
        return NormalizedPolicy(model)
    with stats_path.open("rb") as handle:
        vecnormalize = pickle.load(handle)
    if not vecnormalize.norm_obs:
        return NormalizedPolicy(model)
    return NormalizedPolicy(model, vecnormalize.obs_rms, vecnormalize.clip_obs, vecnormalize.epsilon)


def _normalization_beside(model_path: Path) -> Path | None:
    """``vecnormalize.pkl`` for ``model.zip``; ``X_vecnormalize_N_steps.pkl`` for a checkpoint ``X_N_steps.zip``."""
    candidates = [model_path.with_name(NORMALIZATION_FILE)]
    stem = model_path.stem
    if stem.endswith("_steps"):
        prefix, _, steps = stem[: -len("_steps")].rpartition("_")
        candidates.insert(0, model_path.with_name(f"{prefix}_vecnormalize_{steps}_steps.pkl"))
    return next((c for c in candidates if c.exists()), None)
