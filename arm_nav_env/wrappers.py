"""Gymnasium wrappers of the arm envs."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from arm_nav_env import core
from arm_nav_env.env import TwoLinkArmObstaclesEnv
from arm_nav_env.safety import INTERVENTION_THRESHOLD, FilterParams, filter_actions


class SafetyFilterWrapper(gym.ActionWrapper[np.ndarray, np.ndarray, np.ndarray]):
    """Replace each action by the closest safe one (:mod:`arm_nav_env.safety`) before the env steps.

    The filter reads the env's own state (float64), so what it checks is
    exactly the step that runs. ``info`` gains ``filter_correction`` (how far
    the action moved, in units of ``v_max``) and ``filter_intervened``
    (whether it moved by more than ``INTERVENTION_THRESHOLD``). For training with the filter in the
    loop: ``SafetyFilterWrapper(gym.make("TwoLinkArmObstacles-v0"))``.

    Args:
        env: a ``TwoLinkArmObstacles-v0`` env (wrapped or not).
        gamma, margin, singularity_spare: the barrier's parameters (:class:`FilterParams`).
    """

    def __init__(self, env: gym.Env[np.ndarray, np.ndarray], **filter_kwargs: float) -> None:
        super().__init__(env)
        if not isinstance(env.unwrapped, TwoLinkArmObstaclesEnv):
            raise ValueError(
                f"SafetyFilterWrapper wraps TwoLinkArmObstacles-v0, got {type(env.unwrapped).__name__}"
            )
        self.filter_params = FilterParams.of_env(env.unwrapped.params, **filter_kwargs)
        self._correction = 0.0

    def action(self, action: np.ndarray) -> np.ndarray:
        """The closest safe action to ``action`` for the env's current state."""
        state = self.env.unwrapped._require_reset()
        positions = state.arm[:, [core.ARM.index.x, core.ARM.index.y]]
        filtered, correction = filter_actions(
            self.filter_params,
            state.batch.table,
            positions,
            np.asarray(action, dtype=np.float64).reshape(1, 2),
        )
        self._correction = float(correction[0])
        return filtered[0]

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step with the filtered action; ``info`` reports the correction."""
        obs, reward, terminated, truncated, info = super().step(action)
        info["filter_correction"] = self._correction
        info["filter_intervened"] = self._correction > INTERVENTION_THRESHOLD
        return obs, reward, terminated, truncated, info
