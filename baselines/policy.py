"""The frame every policy here shares: Stable-Baselines3's ``predict`` over a batch function."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arm_nav_env.observation import checked_observation


class BatchedPolicy:
    """Base of the policies with SB3's ``predict(observation, state, episode_start, deterministic)``.

    :meth:`predict` owns the frame: it checks the observation (one ``(D,)`` or
    a batch ``(N, D)``), hands :meth:`predict_batch` a 2-D batch, and gives the
    actions back as float32 in the observation's batch shape plus ``(2,)``; a
    recurrent ``state`` passes through. A subclass sets ``max_obstacles`` (the
    env's observation slots) and implements :meth:`predict_batch` only.
    """

    max_obstacles: int
    checked_as = "this policy"
    """Who expects the observation, as its shape error names it."""

    def checked(self, observation: Any) -> np.ndarray:
        """``observation`` as an array, or a ``ValueError`` naming what was expected."""
        return checked_observation(observation, self.max_obstacles, self.checked_as)

    def predict_batch(
        self, batch: np.ndarray, state: Any, episode_start: np.ndarray | None, deterministic: bool
    ) -> tuple[NDArray[np.floating], Any]:
        """Actions ``(N, 2)`` for observations ``(N, D)``, and the next recurrent state (``None`` if none)."""
        raise NotImplementedError

    def share_plans(self, scenarios: Sequence[Any], plans: Sequence[Any]) -> None:
        """Plans the caller made for ``scenarios`` (:meth:`arm_nav_baselines.Planner.plan_all`), for a policy that
        plans; the others ignore them."""

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Actions for one observation ``(D,)`` or a batch ``(N, D)``, as an SB3 model's ``predict``.

        Returns ``(actions, state)``; actions are float32 with the batch shape plus ``(2,)``.
        """
        observation = self.checked(observation)
        batch = observation.reshape(-1, observation.shape[-1])
        actions, state = self.predict_batch(batch, state, episode_start, deterministic)
        return np.asarray(actions).reshape(*observation.shape[:-1], 2).astype(np.float32), state
