"""Stable-Baselines3 ``VecEnv`` adapter for :class:`TwoLinkArmObstaclesVectorEnv`.

SB3 accepts only its own ``VecEnv``; this adapter gives the native vector env
SB3's semantics: auto-reset in the same step, ``infos[i]["terminal_observation"]``,
``infos[i]["TimeLimit.truncated"]``, ``seed()``, ``get_attr``/``env_method``.
Needs the ``train`` extra.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn
except ImportError as error:  # pragma: no cover - only without the train extra
    raise ImportError('stable-baselines3 is not installed; run `pip install "arm-nav-env[train]"`') from error

from arm_nav_env.core import TERMINATION_REASONS, reset_options
from arm_nav_env.vector_env import TwoLinkArmObstaclesVectorEnv


class ArmNavVecEnv(VecEnv):
    """SB3 view of a native vector env.

    Building one info dict per env per step costs more than the batched step
    itself at large N, so by default only envs whose episode ended get their
    final step's info (with ``terminal_observation``, ``TimeLimit.truncated``
    and ``is_success``); running envs get an empty dict. Pass
    ``full_infos=True`` for every env's info at every step.
    """

    def __init__(self, venv: TwoLinkArmObstaclesVectorEnv, full_infos: bool = False) -> None:
        if venv.autoreset_mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                "ArmNavVecEnv needs a vector env with autoreset_mode=SAME_STEP (SB3's convention), "
                f"got {venv.autoreset_mode.name}"
            )
        self.venv = venv
        self.full_infos = full_infos
        self.render_mode = venv.render_mode
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        """SB3's ``set_options``; like the env's ``reset``, only the ``scenario`` key is accepted."""
        for entry in options if isinstance(options, list) else [options]:
            reset_options(entry)
        super().set_options(options)

    def reset(self) -> np.ndarray:
        seed = self._seeds[0]
        specs = [options.get("scenario") for options in self._options]
        options = {"scenario": specs} if any(spec is not None for spec in specs) else None
        if options is not None:
            default = self.venv.params.scenario
            options = {"scenario": [default if spec is None else spec for spec in specs]}
        obs, info = self.venv.reset(seed=seed, options=options)
        self.reset_infos = self._split(info, np.ones(self.num_envs, dtype=bool))
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        dones = terminated | truncated
        if self.full_infos:
            infos = self._split(info, np.ones(self.num_envs, dtype=bool))
        else:
            infos = [{} for _ in range(self.num_envs)]
        if dones.any():
            final = self._split(info["final_info"], dones)
            for row in np.flatnonzero(dones):
                infos[row] = {
                    **final[row],
                    "terminal_observation": info["final_obs"][row],
                    "TimeLimit.truncated": bool(truncated[row] and not terminated[row]),
                }
        return obs, rewards.astype(np.float32), dones, infos

    @staticmethod
    def _split(info: dict[str, Any], rows: np.ndarray) -> list[dict[str, Any]]:
        """Per-env dicts from Gymnasium's batched info, for ``rows`` (others empty); as in the single
        env, ``termination_reason`` names a nonzero ``termination_code``."""
        keys = [key for key in info if not key.startswith("_") and isinstance(info[key], np.ndarray)]
        result: list[dict[str, Any]] = [{} for _ in range(len(rows))]
        for row in np.flatnonzero(rows):
            result[row] = {
                key: info[key][row].item() if info[key].dtype != object else info[key][row] for key in keys
            }
            code = result[row].get("termination_code", 0)
            if code:
                result[row]["termination_reason"] = TERMINATION_REASONS[code]
        return result

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.venv.render()
        return list(frames) if frames is not None else [None] * self.num_envs

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The attribute of the vector env, once per requested index (``scenarios`` per env)."""
        rows = list(self._get_indices(indices))
        if attr_name == "scenarios":
            scenarios = self.venv.scenarios
            return [scenarios[row] for row in rows]
        value = getattr(self.venv, attr_name)
        return [value for _ in rows]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute shared by all envs; a subset of indices cannot differ and is refused."""
        if len(list(self._get_indices(indices))) != self.num_envs:
            raise ValueError("the native vector env shares its attributes: set_attr needs all indices")
        setattr(self.venv, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call a method of the vector env once; its result is repeated for each index."""
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


def make_sb3_vec_env(
    num_envs: int, seed: int | None = None, full_infos: bool = False, goal: bool = False, **env_kwargs: Any
) -> ArmNavVecEnv:
    """An :class:`ArmNavVecEnv` over a new native vector env of ``num_envs`` arms; with ``goal``, over
    :class:`arm_nav_env.goal_env.TwoLinkArmObstaclesGoalVectorEnv` (Dict observations, for HER)."""
    if goal:
        from arm_nav_env.goal_env import TwoLinkArmObstaclesGoalVectorEnv as kind
    else:
        kind = TwoLinkArmObstaclesVectorEnv
    venv = kind(num_envs=num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **env_kwargs)
    env = ArmNavVecEnv(venv, full_infos=full_infos)
    if seed is not None:
        env.seed(seed)
    return env
