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
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from arm_nav_env.core import COLLISION, SINGULARITY, SUCCESS, real_number
from arm_nav_env.core.layout import OBSERVATION_HEAD, OBSERVATION_SLOT, ObservationField
from arm_nav_env.env import TwoLinkArmObstaclesEnv
from arm_nav_env.observation import END_EFFECTOR, HEAD_FIELDS, rounding_bound
from arm_nav_env.scenario import Scenario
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
_DROPPED = [HEAD_FIELDS.index(name) for name in GOAL_DEPENDENT]
_TARGET = [HEAD_FIELDS.index("target_x"), HEAD_FIELDS.index("target_y")]


def _entries(info: Any, key: str, default: float, count: int) -> np.ndarray:
    """``info[key]`` of one info dict, an array/list of them (SB3's HER passes arrays), or a vector env's
    batched info (a dict whose entries are arrays), as ``count`` float64 values; ``default`` where absent
    (``info=None``: absent everywhere)."""
    if info is None:
        return np.full(count, default)
    if isinstance(info, dict):
        return np.broadcast_to(np.asarray(info.get(key, default), dtype=np.float64), (count,))
    items = np.asarray(info, dtype=object).reshape(-1)
    if not all(isinstance(item, dict) for item in items):
        raise ValueError(f"info must be a dict, a sequence of dicts or None, got {type(info).__name__}")
    return np.array([float(item.get(key, default)) for item in items])


def goal_free_fields(max_obstacles: int) -> list[ObservationField]:
    """The declared fields of ``observation``'s entries, in order (a slot's once per slot)."""
    fields = [field for field in OBSERVATION_HEAD if not field.goal_dependent]
    return fields + list(OBSERVATION_SLOT) * max_obstacles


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
    target_radius: float | None

    def _set_goal_rewards(self, failure_penalty: float, target_radius: float | None) -> None:
        self.failure_penalty = real_number("failure_penalty", failure_penalty, minimum=0.0)
        self.target_radius = (
            None if target_radius is None else real_number("target_radius", target_radius, above=0.0)
        )

    def _scenario_target_radius(self) -> float:
        """The target radius of the env's scenarios where ``info`` does not say: a fixed scenario's own, else
        that of random scenarios (every family draws the same one for the arm)."""
        params = self.params  # type: ignore[attr-defined]
        spec = params.scenario
        return spec.target_radius if isinstance(spec, Scenario) else params.random_config.target_radius

    def _reached_and_failed(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any
    ) -> tuple[np.ndarray, np.ndarray]:
        """Whether each achieved goal is within the success radius of its desired goal, and whether its step
        ended in collision or singularity.

        The radius is ``target_radius`` if given, else the episode's own (``info["target_radius"]``, or the
        scenario's where ``info`` lacks it). The
        goals are float32 observations: a step that ended on the disk's edge (the env's success) may read
        a hair outside it, and one that stopped a hair outside may read inside. So a distance within the
        goals' rounding of the radius counts as reached exactly where the step's own outcome says success.
        """
        achieved = np.asarray(achieved_goal, dtype=np.float64)
        desired = np.asarray(desired_goal, dtype=np.float64)
        if achieved.shape != desired.shape or achieved.shape[-1:] != (2,):
            raise ValueError(
                f"achieved_goal and desired_goal must have one shape (..., 2), got {achieved.shape} and "
                f"{desired.shape}"
            )
        distance = np.linalg.norm(achieved - desired, axis=-1)
        count = distance.size
        code = _entries(info, "termination_code", 0, count).reshape(distance.shape)
        if self.target_radius is not None:
            radius = np.full(distance.shape, self.target_radius)
        else:
            radius = _entries(info, "target_radius", self._scenario_target_radius(), count).reshape(
                distance.shape
            )
        slack = rounding_bound(np.abs(achieved).sum(-1) + np.abs(desired).sum(-1))
        success = code == SUCCESS
        reached = (distance <= radius - slack) | (success & (distance <= radius + slack))
        return reached, np.isin(code, (COLLISION, SINGULARITY))

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> np.ndarray:
        """−1 per step away from the goal, 0 within the target radius, ``−failure_penalty`` more on a
        collision or singularity; batched over the goals' leading axes (``info``: a dict or an array of them).
        A NaN goal is never reached."""
        reached, failed = self._reached_and_failed(achieved_goal, desired_goal, info)
        return np.where(reached, 0.0, -1.0) - self.failure_penalty * failed  # 0.0, never −0.0

    def compute_terminated(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any
    ) -> np.ndarray:
        """Whether the goal is reached, or the step ended in collision or singularity; batched."""
        reached, failed = self._reached_and_failed(achieved_goal, desired_goal, info)
        return reached | failed

    def compute_truncated(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> np.ndarray:
        """Never by the goals: the time limit truncates (``max_episode_steps``); batched."""
        return np.zeros(np.shape(achieved_goal)[:-1], dtype=bool)


class TwoLinkArmObstaclesGoalEnv(GoalRewards, TwoLinkArmObstaclesEnv):
    """``TwoLinkArmObstacles-v0`` with a goal-conditioned Dict observation and batched ``compute_reward``.

    Takes the base env's arguments plus ``failure_penalty`` (added cost of a
    collision or singularity, default 100) and ``target_radius`` (the success
    radius of ``compute_reward``, m; default ``None``: each episode's own, which
    ``info["target_radius"]`` reports, so ``compute_reward`` agrees with
    ``is_success``). See the module docstring for the observation and the reward.
    """

    def __init__(
        self, *args: Any, failure_penalty: float = 100.0, target_radius: float | None = None, **kwargs: Any
    ):
        super().__init__(*args, **kwargs)
        self._set_goal_rewards(failure_penalty, target_radius)
        self.observation_space = goal_observation_space(self.observation_space)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, info = super().reset(seed=seed, options=options)
        info["target_radius"] = self.scenario.target_radius
        return goal_observation(obs), info

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], SupportsFloat, bool, bool, dict[str, Any]]:
        obs, _, terminated, truncated, info = super().step(action)
        info["target_radius"] = self.scenario.target_radius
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

    def __init__(
        self, *args: Any, failure_penalty: float = 100.0, target_radius: float | None = None, **kwargs: Any
    ):
        super().__init__(*args, **kwargs)
        self._set_goal_rewards(failure_penalty, target_radius)
        self.single_observation_space = goal_observation_space(self.single_observation_space)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)

    def _target_radii(self) -> np.ndarray:
        return self._require_reset().batch.target_radius.copy()

    def reset(self, **kwargs: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        obs, info = super().reset(**kwargs)
        info.update(self._masked({"target_radius": self._target_radii()}))
        return goal_observation(obs), info

    def step(
        self, actions: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict]:
        radii_before = self._target_radii()
        restarting = self._needs_reset.copy() if self.autoreset_mode == AutoresetMode.NEXT_STEP else None
        obs, _, terminated, truncated, info = super().step(actions)
        info.update(self._masked({"target_radius": self._target_radii()}))
        goals = goal_observation(obs)
        # Each row's reward is that of its step: the ended episode's last step where one ended now.
        achieved, desired = goals["achieved_goal"].copy(), goals["desired_goal"].copy()
        codes = np.asarray(info["termination_code"]).copy()
        radii = info["target_radius"].copy()
        for row in np.flatnonzero(info.get("_final_obs", ())):
            final = info["final_obs"][row] = goal_observation(info["final_obs"][row])
            achieved[row], desired[row] = final["achieved_goal"], final["desired_goal"]
            codes[row] = info["final_info"]["termination_code"][row]
            radii[row] = radii_before[row]
        rewards = self.compute_reward(achieved, desired, {"termination_code": codes, "target_radius": radii})
        if restarting is not None:
            rewards[restarting] = 0.0  # a reset step earns nothing, as in the base env
        return goals, rewards, terminated, truncated, info
