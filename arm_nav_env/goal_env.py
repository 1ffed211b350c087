"""``TwoLinkArmObstaclesGoal-v0``: the same env with a goal-conditioned Dict observation, for HER.

Follows gymnasium-robotics' ``GoalEnv``: the observation is a ``Dict`` of
``observation``, ``achieved_goal`` (the end-effector, m) and ``desired_goal``
(the target's centre, m), and ``compute_reward``, ``compute_terminated`` and
``compute_truncated`` are batched functions of the goals and ``info``, so
hindsight relabelling (SB3's ``HerReplayBuffer``) recomputes them for goals
the episode did not aim at.

``observation`` is the flat observation without its goal-dependent entries
(the vector and distance to the target, its direction and its centre), so a
relabelled transition stays consistent. The reward is sparse: −1 per step
until the end-effector is within ``target_radius`` of the goal, 0 there, and
``−failure_penalty`` more on a step that ends in collision or singularity,
which still end the episode (without the penalty, ending early would pay).
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import numpy as np
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

from arm_nav_env.core import COLLISION, SINGULARITY, real_number
from arm_nav_env.env import TwoLinkArmObstaclesEnv
from arm_nav_env.observation import ARM_FIELDS, END_EFFECTOR, TASK_FIELDS
from arm_nav_env.vector_env import TwoLinkArmObstaclesVectorEnv

GOAL_DEPENDENT = (
    "to_target_x",
    "to_target_y",
    "distance",
    "target_direction_x",
    "target_direction_y",
    "target_x",
    "target_y",
)
"""Observation entries that depend on the goal, left out of ``observation``."""
_HEAD = (*ARM_FIELDS, *TASK_FIELDS)
_DROPPED = [_HEAD.index(name) for name in GOAL_DEPENDENT]
_TARGET = [len(ARM_FIELDS) + TASK_FIELDS.index("target_x"), len(ARM_FIELDS) + TASK_FIELDS.index("target_y")]


def _codes(info: Any, count: int) -> np.ndarray:
    """``termination_code`` of one info dict, an array/list of them (SB3's HER passes arrays), or a
    vector env's batched info (a dict whose ``termination_code`` is an array)."""
    if isinstance(info, dict):
        return np.broadcast_to(np.asarray(info.get("termination_code", 0), dtype=np.int64), (count,))
    return np.array([int(item.get("termination_code", 0)) for item in np.asarray(info).reshape(-1)])


def goal_observation(obs: np.ndarray) -> dict[str, np.ndarray]:
    """The Dict observation of flat observations ``(..., D)``: the goal-free part and the two goals."""
    obs = np.asarray(obs)
    keep = np.setdiff1d(np.arange(obs.shape[-1]), _DROPPED)
    return {
        "observation": obs[..., keep],
        "achieved_goal": obs[..., END_EFFECTOR].copy(),
        "desired_goal": obs[..., _TARGET].copy(),
    }


def goal_observation_space(flat: spaces.Box) -> spaces.Dict:
    """The Dict space of :func:`goal_observation` for the flat observation space ``flat``."""
    keep = np.setdiff1d(np.arange(flat.shape[0]), _DROPPED)
    goal_low, goal_high = flat.low[_TARGET], flat.high[_TARGET]
    return spaces.Dict(
        {
            "observation": spaces.Box(flat.low[keep], flat.high[keep], dtype=np.float32),
            "achieved_goal": spaces.Box(goal_low, goal_high, dtype=np.float32),
            "desired_goal": spaces.Box(goal_low, goal_high, dtype=np.float32),
        }
    )


class GoalRewards:
    """The batched reward functions of both goal envs (see the module docstring)."""

    failure_penalty: float
    target_radius: float

    def _set_goal_rewards(self, failure_penalty: float, target_radius: float) -> None:
        self.failure_penalty = real_number("failure_penalty", failure_penalty, minimum=0.0)
        self.target_radius = real_number("target_radius", target_radius, above=0.0)

    def _distance_and_failure(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any
    ) -> tuple[np.ndarray, np.ndarray]:
        achieved, desired = (
            np.asarray(achieved_goal, dtype=np.float64),
            np.asarray(desired_goal, dtype=np.float64),
        )
        distance = np.linalg.norm(achieved - desired, axis=-1)
        failed = np.isin(_codes(info, distance.size), (COLLISION, SINGULARITY)).reshape(distance.shape)
        return distance, failed

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> np.ndarray:
        """−1 per step away from the goal, 0 within ``target_radius``, ``−failure_penalty`` more on a
        collision or singularity; batched over the goals' leading axes (``info``: a dict or an array of them)."""
        distance, failed = self._distance_and_failure(achieved_goal, desired_goal, info)
        return -(distance > self.target_radius).astype(np.float64) - self.failure_penalty * failed

    def compute_terminated(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any
    ) -> np.ndarray:
        """Whether the goal is reached, or the step ended in collision or singularity; batched."""
        distance, failed = self._distance_and_failure(achieved_goal, desired_goal, info)
        return (distance <= self.target_radius) | failed

    def compute_truncated(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> np.ndarray:
        """Never by the goals: the time limit truncates (``max_episode_steps``); batched."""
        return np.zeros(np.shape(achieved_goal)[:-1], dtype=bool)


class TwoLinkArmObstaclesGoalEnv(GoalRewards, TwoLinkArmObstaclesEnv):
    """``TwoLinkArmObstacles-v0`` with a goal-conditioned Dict observation and batched ``compute_reward``.

    Takes the base env's arguments plus ``failure_penalty`` (added cost of a
    collision or singularity, default 100) and ``target_radius`` (the success
    radius of ``compute_reward``, m; default 0.2, Table I's target). See the
    module docstring for the observation and the reward.
    """

    def __init__(self, *args: Any, failure_penalty: float = 100.0, target_radius: float = 0.2, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self._set_goal_rewards(failure_penalty, target_radius)
        self.observation_space = goal_observation_space(self.observation_space)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, info = super().reset(seed=seed, options=options)
        return goal_observation(obs), info

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], SupportsFloat, bool, bool, dict[str, Any]]:
        obs, _, terminated, truncated, info = super().step(action)
        goal = goal_observation(obs)
        reward = float(self.compute_reward(goal["achieved_goal"], goal["desired_goal"], info))
        return goal, reward, terminated, truncated, info


class TwoLinkArmObstaclesGoalVectorEnv(GoalRewards, TwoLinkArmObstaclesVectorEnv):
    """The native vector env with the goal env's Dict observation and rewards, for HER on many envs.

    Same arguments as :class:`TwoLinkArmObstaclesVectorEnv` plus those of
    :class:`TwoLinkArmObstaclesGoalEnv`; ``final_obs`` entries are Dict
    observations. Through :func:`arm_nav_env.sb3.make_sb3_vec_env` (``goal=True``)
    SB3's ``HerReplayBuffer`` calls its batched ``compute_reward`` via ``env_method``.
    """

    def __init__(self, *args: Any, failure_penalty: float = 100.0, target_radius: float = 0.2, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self._set_goal_rewards(failure_penalty, target_radius)
        self.single_observation_space = goal_observation_space(self.single_observation_space)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)

    def reset(self, **kwargs: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, info = super().reset(**kwargs)
        return goal_observation(obs), info

    def step(
        self, actions: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict]:
        obs, _, terminated, truncated, info = super().step(actions)
        goals = goal_observation(obs)
        # Each row's reward is that of its step: the ended episode's last step where one ended now.
        achieved, desired = goals["achieved_goal"].copy(), goals["desired_goal"].copy()
        codes = np.asarray(info["termination_code"]).copy()
        for row in np.flatnonzero(info.get("_final_obs", ())):
            final = info["final_obs"][row] = goal_observation(info["final_obs"][row])
            achieved[row], desired[row] = final["achieved_goal"], final["desired_goal"]
            codes[row] = info["final_info"]["termination_code"][row]
        rewards = self.compute_reward(achieved, desired, {"termination_code": codes})
        return goals, rewards, terminated, truncated, info
