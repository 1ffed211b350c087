"""``TwoLinkArmObstaclesVectorEnv``: N arms stepped together, a batch of N over the functional core."""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

import numba
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from arm_nav_env import core
from arm_nav_env.core import EnvParams, ScenarioSpec, State
from arm_nav_env.scenario import Scenario, ScenarioMixture
from arm_nav_env.shell import ArmNavShell

AUTORESET_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)
SCENARIO_POOL = 64
"""Random episodes drawn at a time for autoresets (more when a step restarts more envs)."""


@functools.cache
def _mask_keys(keys: tuple[str, ...]) -> tuple[str, ...]:
    """The ``_key`` of each of an info's ``keys`` (Gymnasium's masks), made once per set of keys."""
    return tuple(f"_{key}" for key in keys)


def autoreset_mode_of(value: Any) -> AutoresetMode:
    """An ``AutoresetMode`` from itself or its name or value (``"next_step"``, ``"SameStep"``)."""
    if isinstance(value, AutoresetMode):
        mode = value
    else:
        names = {key: mode for mode in AutoresetMode for key in (mode.name.lower(), mode.value.lower())}
        mode = names.get(str(value).lower().replace("-", "_"))
        if mode is None:
            raise ValueError(
                f"autoreset_mode must be one of {[m.name for m in AUTORESET_MODES]}, got {value!r}"
            )
    if mode not in AUTORESET_MODES:
        raise ValueError(
            f"autoreset_mode must be one of {[m.name for m in AUTORESET_MODES]}, got {mode.name}"
        )
    return mode


class TwoLinkArmObstaclesVectorEnv(ArmNavShell, VectorEnv):
    """``num_envs`` copies of ``TwoLinkArmObstacles-v0`` batched in numpy.

    Takes the single env's keyword arguments (:class:`arm_nav_env.EnvParams`)
    plus ``num_envs``, ``autoreset_mode`` and ``num_threads``. Create it with
    ``gym.make_vec("TwoLinkArmObstacles-v0", num_envs=N,
    vectorization_mode="vector_entry_point")``.

    ``autoreset_mode`` (also ``metadata["autoreset_mode"]`` and the attribute
    of that name):

    - ``NEXT_STEP`` (default, Gymnasium's): the step that ends an episode
      returns its last observation and info; the next ``step`` resets that
      env, ignores its action, and returns the new first observation with
      reward 0 and ``terminated = truncated = False``. Gymnasium's vector
      wrappers (``NormalizeObservation``, ``RecordVideo``) expect this.
    - ``SAME_STEP`` (SB3's VecEnv convention, used by
      :func:`arm_nav_env.sb3.make_sb3_vec_env`): an env that ends is reset
      within the same ``step``, which returns the new episode's first
      observation, the final step's reward, terminated and truncated, and
      ``info["final_obs"]`` / ``info["final_info"]`` (masked by
      ``info["_final_obs"]``) for the episode that ended.

    ``num_threads``: batches of 1024 envs or more are split over threads,
    by default as many as ``NUMBA_NUM_THREADS`` (the machine's cores); pass
    a smaller number to leave cores to torch while training (1: no threads).

    ``reset(options={"scenario": spec})`` sets the scenario of every env for
    that reset; ``spec`` may also be a sequence of ``num_envs`` specs, one per
    env; every spec is validated before anything changes. Random scenarios are
    drawn together, from the vector env's ``np_random`` (those of autoresets
    in pools of :data:`SCENARIO_POOL` or more), so they differ from those of N seeded single envs; given the
    same scenarios and actions the results are identical to N single envs. Info values are fresh arrays over
    envs, each with its own ``_key`` mask, as in Gymnasium. ``render()``
    returns one frame per env in ``rgb_array`` mode and shows env 0 in a
    window in ``human`` mode.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(
        self,
        num_envs: int = 1,
        scenario: ScenarioSpec = "random",
        *,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        num_threads: int | None = None,
        render_mode: str | None = None,
        **params: Any,
    ) -> None:
        self.num_envs = core.whole_number("num_envs", num_envs, minimum=1)
        if num_threads is not None:
            num_threads = core.whole_number("num_threads", num_threads, minimum=1)
            if num_threads > numba.config.NUMBA_NUM_THREADS:
                raise ValueError(
                    f"num_threads={num_threads} exceeds numba's thread pool of "
                    f"NUMBA_NUM_THREADS={numba.config.NUMBA_NUM_THREADS}"
                )
        self.num_threads = num_threads
        self.autoreset_mode = autoreset_mode_of(autoreset_mode)
        self._setup_shell(EnvParams(scenario=scenario, **params), render_mode)
        self.metadata = {
            **self.metadata,
            "autoreset_mode": self.autoreset_mode,
        }  # this env's, not the class's
        self.max_episode_steps = self.params.max_episode_steps
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        low, high = self.params.observation_bounds()
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)
        self._pool: tuple[State, np.ndarray, np.ndarray] | None = None
        self._pool_next = 0

    # -- Gymnasium API -------------------------------------------------------

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if isinstance(seed, list):
            raise ValueError("seed must be one int for this vector env (its scenarios are drawn together)")
        options = core.reset_options(options)
        specs = self._specs(options.get("scenario"))
        rng_before = self._np_random
        super().reset(seed=seed)
        try:
            state, obs, measured = core.initial_observed(self.params, specs, self.np_random)
        except ValueError:
            self._np_random = rng_before  # nothing changes when a reset is refused
            raise
        self._set_state(state)
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)
        self._pool = None
        return obs, self._masked(core.info(self.params, state, measured))

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        state = self._require_reset()
        # The transition checks, clips and converts the actions.
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            return self._step_with_next_step_autoreset(state, actions)
        return self._step_with_same_step_autoreset(state, actions)

    def _advance(
        self, state: State, actions: np.ndarray
    ) -> tuple[State, core.Transition, np.ndarray, np.ndarray]:
        # This env's thread count, passed on rather than set: the process's stays as it is.
        return core.step(self.params, state, actions, threads=self.num_threads)

    def _restart(self, state: State, rows: np.ndarray, obs: np.ndarray, measured: np.ndarray) -> State:
        """``state`` with ``rows`` restarted in new episodes of the env's scenario (written in place, as are
        their observations and info measurements). Random ones come from a pool of new episodes drawn and
        measured in batches (a batch costs about as much as one): a pool's last episodes go first, then a
        new pool's, so no drawn episode is thrown away."""
        spec = self.params.scenario
        while len(rows):
            if isinstance(spec, Scenario):
                fresh, fresh_obs, fresh_measured = core.initial_observed(
                    self.params, [spec] * len(rows), self.np_random
                )
                taken = len(rows)
            else:
                if self._pool is None or self._pool_next == self._pool[0].num_envs:
                    drawn = max(len(rows), SCENARIO_POOL)
                    self._pool = core.initial_observed(self.params, [spec] * drawn, self.np_random)
                    self._pool_next = 0
                pool_state, pool_obs, pool_measured = self._pool
                start = self._pool_next
                taken = min(len(rows), pool_state.num_envs - start)
                self._pool_next += taken
                span = slice(start, start + taken)
                fresh, fresh_obs, fresh_measured = (
                    core.select_rows(pool_state, span),
                    pool_obs[span],
                    pool_measured[:, span],
                )
            part, rows = rows[:taken], rows[taken:]
            state = core.replace_rows(state, part, fresh, in_place=True)
            obs[part], measured[:, part] = fresh_obs, fresh_measured
        return state

    def _step_with_next_step_autoreset(self, state: State, actions: np.ndarray) -> tuple[Any, ...]:
        restarting = np.flatnonzero(self._needs_reset)
        # Every row steps (the ended ones from where they ended; cheaper than
        # splitting the batch), then the ended ones restart and earn nothing.
        state, step, obs, measured = self._advance(state, actions)
        if len(restarting):
            state = self._restart(state, restarting, obs, measured)
            step.rewards[:, restarting] = 0.0  # the reward and every term (the step's own array)
        terminated, truncated, info = core.step_report(self.params, state, step, measured)
        self._set_state(state, restarted=restarting)
        self._needs_reset = terminated | truncated
        return obs, step.reward.copy(), terminated, truncated, self._masked(info)

    def _step_with_same_step_autoreset(self, state: State, actions: np.ndarray) -> tuple[Any, ...]:
        state, step, obs, measured = self._advance(state, actions)
        rewards = step.reward.copy()
        terminated, truncated, info = core.step_report(self.params, state, step, measured)
        done = terminated | truncated
        ended = np.flatnonzero(done)
        extra: dict[str, Any] = {}
        if len(ended):
            final_obs = np.full(self.num_envs, None, dtype=object)
            final_obs[ended] = list(obs[ended])
            # Copies: the restarts write into the rows of the arrays that info's entries are.
            final_info = {key: value.copy() for key, value in info.items()}
            final_info.update(
                zip(_mask_keys(tuple(final_info)), np.tile(done, (len(final_info), 1)), strict=True)
            )
            state = self._restart(state, ended, obs, measured)
            extra = {
                "final_obs": final_obs,
                "_final_obs": done.copy(),
                "final_info": final_info,
                "_final_info": done.copy(),
            }
            # The restarted rows' info is their new episodes' (``measured`` has their rows already), with the
            # final step's reward terms, as before.
            info = core.step_report(self.params, state, step, measured)[2]
        self._set_state(state, restarted=ended)
        info = self._masked(info)
        info.update(extra)
        return obs, rewards, terminated, truncated, info

    def _specs(self, option: Any) -> list[Any]:
        if option is None:
            return [self.params.scenario] * self.num_envs
        if isinstance(option, str | Scenario | ScenarioMixture | Mapping):  # one spec for every row
            return [option] * self.num_envs
        specs = list(option)
        if len(specs) != self.num_envs:
            raise ValueError(
                f"reset options['scenario'] has {len(specs)} entries for num_envs={self.num_envs}"
            )
        return specs

    def _masked(self, info: dict[str, np.ndarray]) -> dict[str, Any]:
        """``info`` (a dict this env made) with an all-true ``_key`` mask per key added, each its own array
        (rows of one block)."""
        info.update(
            zip(_mask_keys(tuple(info)), np.ones((len(info), self.num_envs), dtype=bool), strict=True)
        )
        return info

    # -- read-only state -----------------------------------------------------

    @property
    def scenarios(self) -> list[Scenario]:
        """The scenario of each env's current episode."""
        return self._scenarios

    @property
    def joint_angles(self) -> np.ndarray:
        """``(num_envs, 2)`` array of ``(θ1, θ2)``."""
        return self._joint_angles

    @property
    def end_effector(self) -> np.ndarray:
        """``(num_envs, 2)`` array of end-effector positions."""
        return self._end_effectors

    # -- rendering -------------------------------------------------------------

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One ``(H, W, 3)`` frame per env in ``rgb_array`` mode; env 0 in a window in ``human`` mode."""
        if self.render_mode is None:
            return None
        if self.render_mode == "human":
            return self._draw(0, "human", self._row_info(0))
        return tuple(self._draw(row, "rgb_array", self._row_info(row)) for row in range(self.num_envs))

    def close_extras(self, **kwargs: Any) -> None:
        self._close_renderer()
