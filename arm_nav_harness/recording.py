"""Every step of a policy's episodes, batched through the vector env: imitation's demonstrations and the
Minari datasets of ``arm-nav dataset`` (:mod:`arm_nav_harness.dataset`) are both made here."""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

from arm_nav_env.scenario import Scenario
from arm_nav_env.vector_env import TwoLinkArmObstaclesVectorEnv


@dataclass(frozen=True)
class Recording:
    """Episodes step by step, episode-major and in time order within each episode."""

    observations: np.ndarray
    """``(steps, obs)``: the observation each action was taken from."""
    actions: np.ndarray
    rewards: np.ndarray
    episode: np.ndarray
    """Index of each row's episode, ascending."""
    final_observations: np.ndarray
    """``(episodes, obs)``: each episode's last observation, after its last action."""
    terminated: np.ndarray
    """Per episode: it ended in a terminal state (success, collision, singularity)."""
    truncated: np.ndarray
    """Per episode: it hit the step limit."""

    @property
    def steps(self) -> int:
        """Env steps recorded."""
        return len(self.rewards)

    def episode_rows(self) -> Iterator[slice]:
        """The rows of each episode, in episode order."""
        bounds = np.searchsorted(self.episode, np.arange(len(self.terminated) + 1))
        for begin, end in itertools.pairwise(bounds):
            yield slice(int(begin), int(end))


def record_episodes(
    policy: Any,
    scenarios: Sequence[Scenario],
    *,
    env_kwargs: dict[str, Any] | None = None,
    max_episode_steps: int | None = None,
    batch_size: int = 512,
) -> Recording:
    """Run ``policy`` once on each scenario (deterministic), recording every step of every episode."""
    observations, actions, rewards, episodes = [], [], [], []
    final, terminated, truncated = {}, np.zeros(len(scenarios), bool), np.zeros(len(scenarios), bool)
    limit = {} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}
    for first in range(0, len(scenarios), batch_size):
        chunk = list(scenarios[first : first + batch_size])
        env = TwoLinkArmObstaclesVectorEnv(
            num_envs=len(chunk), autoreset_mode=AutoresetMode.SAME_STEP,
            **{**(env_kwargs or {}), "scenario": "random", **limit},
        )  # fmt: skip
        obs, _ = env.reset(seed=0, options={"scenario": chunk})
        active = np.ones(len(chunk), dtype=bool)
        while active.any():
            action, _ = policy.predict(obs, deterministic=True)
            action = np.asarray(action, dtype=np.float32).reshape(len(chunk), 2)
            rows = np.flatnonzero(active)
            next_obs, reward, term, trunc, info = env.step(action)
            observations.append(obs[rows])
            actions.append(action[rows])
            rewards.append(reward[rows])
            episodes.append(first + rows)
            for row in np.flatnonzero(active & (term | trunc)):  # SAME_STEP: next_obs is already reset
                final[first + row] = info["final_obs"][row]
                terminated[first + row], truncated[first + row] = term[row], trunc[row]
            active &= ~(term | trunc)
            obs = next_obs
        env.close()
    order = np.argsort(np.concatenate(episodes), kind="stable")  # episode-major, time order kept
    return Recording(
        observations=np.concatenate(observations)[order],
        actions=np.concatenate(actions)[order],
        rewards=np.concatenate(rewards)[order],
        episode=np.concatenate(episodes)[order],
        final_observations=np.stack([final[index] for index in range(len(scenarios))]),
        terminated=terminated,
        truncated=truncated,
    )
