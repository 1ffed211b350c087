"""``TwoLinkArmObstaclesVectorEnv``: N arms stepped together in numpy.

The same transition, observation and reward functions as the single env
(:mod:`arm_nav_env.dynamics`), on batches of N instead of 1.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from arm_nav_env.dynamics import (
    REWARD_TERMS,
    TERMINATION_REASONS,
    ArmState,
    Clearances,
    RewardWeights,
    ScenarioBatch,
    action_to_velocity,
    arm_clearances,
    reward_terms,
    state_info,
    step_arms,
    termination_codes,
)
from arm_nav_env.observation import task_observation, write_arm_observation
from arm_nav_env.scenario import Scenario
from arm_nav_env.settings import RENDER_MODES, EnvSettings, ScenarioSpec

_REASONS = np.array(TERMINATION_REASONS, dtype=object)


class TwoLinkArmObstaclesVectorEnv(VectorEnv):
    """``num_envs`` copies of ``TwoLinkArmObstacles-v0`` batched in numpy.

    Takes the single env's keyword arguments plus ``num_envs`` and
    ``max_episode_steps`` (truncation, as the single env's TimeLimit). Create it
    with ``gym.make_vec("TwoLinkArmObstacles-v0", num_envs=N,
    vectorization_mode="vector_entry_point")``.

    Autoreset is ``SAME_STEP``: an env that ends is reset within the same
    ``step`` call, which returns the new episode's first observation, the
    final step's reward, terminated and truncated, and
    ``info["final_obs"]`` / ``info["final_info"]`` (masked by
    ``info["_final_obs"]``) for the episode that ended. This is SB3's VecEnv
    convention and spends no step on resets, unlike ``NEXT_STEP``.

    ``reset(options={"scenario": spec})`` sets the scenario of every env for
    that reset; ``spec`` may also be a sequence of ``num_envs`` specs, one per
    env. Random scenarios are drawn together, from the vector env's
    ``np_random``, so they differ from those of N seeded single envs; given the
    same scenarios and actions the results are identical to N single envs.
    Info values are arrays over envs, with ``_key`` masks as in Gymnasium.
    """

    metadata = {
        "render_modes": list(RENDER_MODES),
        "autoreset_mode": AutoresetMode.SAME_STEP,
        "render_fps": 10,
    }

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = None, **kwargs: Any) -> None:
        if not (isinstance(num_envs, int | np.integer) and num_envs >= 1):
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        from arm_nav_env import MAX_EPISODE_STEPS

        max_episode_steps = MAX_EPISODE_STEPS if max_episode_steps is None else max_episode_steps
        if not (isinstance(max_episode_steps, int | np.integer) and max_episode_steps >= 1):
            raise ValueError(f"max_episode_steps must be an int >= 1, got {max_episode_steps!r}")
        self.settings = EnvSettings.create(**kwargs)
        self.num_envs = int(num_envs)
        self.max_episode_steps = int(max_episode_steps)
        self.model = self.settings.model
        self.max_obstacles = self.settings.max_obstacles
        self.d_max = self.settings.d_max
        self.reward_weights: RewardWeights = self.settings.reward_weights
        self.render_mode = self.settings.render_mode
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / self.model.dt))}

        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        low, high = self.settings.observation_bounds()
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)

        self._batch = ScenarioBatch.empty(self.num_envs, self.max_obstacles)
        self._scenarios: list[Scenario] = []
        self._state: ArmState | None = None
        self._all = np.ones(self.num_envs, dtype=bool)
        self._renderer: Any = None
        self._trails: list[list[tuple[float, float]]] = []
        self._last_info: dict[str, Any] = {}

    # -- scenarios -----------------------------------------------------------

    def _specs(self, option: Any) -> list[ScenarioSpec]:
        if option is None:
            return [self.settings.scenario] * self.num_envs
        if isinstance(option, str | Scenario):
            return [self.settings.checked(option)] * self.num_envs
        specs = list(option)
        if len(specs) != self.num_envs:
            raise ValueError(
                f"reset options['scenario'] has {len(specs)} entries for num_envs={self.num_envs}"
            )
        return [self.settings.checked(spec) for spec in specs]

    def _start_episodes(self, rows: np.ndarray, specs: Sequence[ScenarioSpec]) -> None:
        """Draw scenarios for ``rows`` and put their arms at the start."""
        scenarios = self.settings.draw(specs, self.np_random)
        for row, scenario in zip(rows, scenarios, strict=True):
            self._batch.set_row(row, scenario)
            self._scenarios[row] = scenario
            if self.render_mode is not None:
                self._trails[row] = [scenario.start]
        start = ArmState.at_start(self.model, self._batch.take(rows))
        for name in ("theta1", "theta2", "x", "y"):
            getattr(self._state, name)[rows] = getattr(start, name)
        self._distance[rows] = self._batch.start_distance[rows]
        self._elapsed[rows] = 0.0
        self._steps[rows] = 0
        self._task_obs[rows] = task_observation(self.model, self._batch.take(rows))

    # -- Gymnasium API -------------------------------------------------------

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if isinstance(seed, list):
            raise ValueError("seed must be one int for this vector env (its scenarios are drawn together)")
        super().reset(seed=seed)
        options = options or {}
        unknown = set(options) - {"scenario"}
        if unknown:
            raise ValueError(f"reset options has unknown keys {sorted(unknown)}; only 'scenario' is accepted")
        n = self.num_envs
        self._state = ArmState(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n))
        self._distance, self._elapsed = np.zeros(n), np.zeros(n)
        self._steps = np.zeros(n, dtype=np.int64)
        self._task_obs = np.zeros((n, self.single_observation_space.shape[0]), dtype=np.float32)
        self._scenarios = [None] * n  # type: ignore[list-item]
        self._trails = [[] for _ in range(n)]
        self._start_episodes(np.arange(n), self._specs(options.get("scenario")))
        clearances = arm_clearances(self.model, self._state, self._batch)
        info = self._info(clearances.smallest, np.zeros(n, dtype=np.int8))
        return self._observe(clearances), info

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape != (self.num_envs, 2):
            raise ValueError(f"actions must have shape ({self.num_envs}, 2), got {actions.shape}")
        velocity = action_to_velocity(self.model, actions)
        transition = step_arms(self.model, self._state, self._batch, velocity, self._distance)
        terms = reward_terms(
            self.reward_weights, self.model, transition, self._distance, velocity / self.model.v_max
        )
        self._state = transition.state
        self._distance = transition.distance
        self._elapsed = self._elapsed + transition.elapsed
        self._steps += 1
        codes = termination_codes(transition)
        terminated = codes != 0
        truncated = self._steps >= self.max_episode_steps
        rewards = sum(terms.values())
        info = self._info(transition.clearance, codes)
        for name in REWARD_TERMS:
            info[name] = terms[name]
            info[f"_{name}"] = self._all
        if self.render_mode is not None:
            for row in range(self.num_envs):
                self._trails[row].append((float(self._state.x[row]), float(self._state.y[row])))
        obs = self._observe(transition.clearances)

        done = terminated | truncated
        if done.any():
            rows = np.flatnonzero(done)
            final_obs = np.full(self.num_envs, None, dtype=object)
            final_obs[rows] = list(obs[rows])
            final_info = {
                key: (value.copy() if isinstance(value, np.ndarray) else value) for key, value in info.items()
            }
            for key in list(final_info):
                if not key.startswith("_"):
                    final_info[f"_{key}"] = done
            self._start_episodes(rows, [self.settings.scenario] * len(rows))
            # The new episodes' first observation and info replace the rows that ended.
            start_state = ArmState(
                *(getattr(self._state, name)[rows] for name in ("theta1", "theta2", "x", "y"))
            )
            start_batch = self._batch.take(rows)
            fresh = arm_clearances(self.model, start_state, start_batch)
            transition.clearances.replace_rows(rows, fresh, np.arange(len(rows)))
            # Only the reset rows' measurements change (distance, time and clearance
            # arrays were updated in place above).
            restarted = state_info(
                self.model, start_state, self._distance[rows], fresh.smallest, self._elapsed[rows]
            )
            for key, value in restarted.items():
                info[key][rows] = value
            info["is_success"][rows] = False
            info["termination_reason"][rows] = None
            first_obs = self._task_obs[rows]
            write_arm_observation(self.model, first_obs, start_state, start_batch, fresh)
            obs[rows] = first_obs
            info.update(final_obs=final_obs, _final_obs=done, final_info=final_info, _final_info=done)
        return obs, rewards.astype(np.float64), terminated, truncated, info

    def _observe(self, clearances: Clearances) -> np.ndarray:
        obs = self._task_obs.copy()
        write_arm_observation(self.model, obs, self._state, self._batch, clearances)
        return obs

    def _info(self, clearance: np.ndarray, codes: np.ndarray) -> dict[str, Any]:
        info: dict[str, Any] = {
            "is_success": codes == 1,
            "termination_reason": _REASONS[codes],
            **state_info(self.model, self._state, self._distance, clearance, self._elapsed),
        }
        for key in list(info):
            info[f"_{key}"] = self._all
        self._last_info = info
        return info

    # -- read-only state -----------------------------------------------------

    @property
    def scenarios(self) -> list[Scenario]:
        """The scenario of each env's current episode."""
        return list(self._scenarios)

    @property
    def joint_angles(self) -> np.ndarray:
        """``(num_envs, 2)`` array of ``(θ1, θ2)``."""
        return np.stack((self._state.theta1, self._state.theta2), axis=-1)

    @property
    def end_effector(self) -> np.ndarray:
        """``(num_envs, 2)`` array of end-effector positions."""
        return np.stack((self._state.x, self._state.y), axis=-1)

    # -- rendering -------------------------------------------------------------

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One ``(H, W, 3)`` frame per env in ``rgb_array`` mode."""
        if self.render_mode is None:
            return None
        if self._state is None:
            raise RuntimeError("call reset() before render()")
        if self._renderer is None:
            from arm_nav_env.rendering import ArmRenderer

            self._renderer = ArmRenderer(self.model, self.d_max, "rgb_array", self.metadata["render_fps"])
        frames = []
        for row in range(self.num_envs):
            row_info = {
                key: value[row] for key, value in self._last_info.items() if isinstance(value, np.ndarray)
            }
            frames.append(
                self._renderer.draw(
                    scenario=self._scenarios[row],
                    theta1=float(self._state.theta1[row]),
                    theta2=float(self._state.theta2[row]),
                    trail=self._trails[row],
                    info=row_info,
                )
            )
        return tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
