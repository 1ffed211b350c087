"""What the single and the vector env share above the core: state keeping, errors, trails, rendering.

Both envs hold a :class:`arm_nav_env.core.State` of N rows (N = 1 for the
single env) and get their behaviour for everything that is not stepping from
:class:`ArmNavShell`, so the two cannot drift apart.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np

from arm_nav_env import core
from arm_nav_env.core import EnvParams, State
from arm_nav_env.scenario import Scenario

_A = core.ARM.index
RENDER_MODES = ("human", "rgb_array")
TRAIL_LIMIT = 100_000
"""Most trail points kept per env when episodes have no step limit."""


class ArmNavShell:
    """Mixin of the env shells: the state, read-only views of it, trails and rendering."""

    params: EnvParams
    render_mode: str | None
    metadata: dict[str, Any]
    _state: State | None
    _renderer: Any = None  # a class default, so closing a half-built env (Gymnasium 1.2's __del__) is a no-op

    def _setup_shell(self, params: EnvParams, render_mode: str | None) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be one of {RENDER_MODES} or None, got {render_mode!r}")
        self.params = params
        self.render_mode = render_mode
        self.max_obstacles = params.max_obstacles
        self.reward_weights = params.reward_weights
        self.metadata = {
            **self.metadata,
            "render_modes": list(RENDER_MODES),
            "render_fps": max(1, round(1.0 / params.dt)),
        }
        self._state = None
        self._renderer: Any = None
        self._trails: list[deque[tuple[float, float]]] = []

    # -- state ---------------------------------------------------------------

    def _require_reset(self) -> State:
        if self._state is None:
            raise gym.error.ResetNeeded("call reset() before using the env")
        return self._state

    def _set_state(self, state: State, restarted: np.ndarray | None = None) -> None:
        """Adopt ``state``; extend the trails (kept only for rendering), restarting those of ``restarted`` rows."""
        self._state = state
        if self.render_mode is None:
            return
        limit = (self.params.max_episode_steps or TRAIL_LIMIT) + 1
        if restarted is None or len(self._trails) != state.num_envs:
            self._trails = [deque(maxlen=limit) for _ in range(state.num_envs)]
            restarted = np.arange(state.num_envs)
        for row in restarted:
            self._trails[row] = deque([state.scenarios[row].start], maxlen=limit)
        moved = np.setdiff1d(np.arange(state.num_envs), restarted)
        for row in moved:
            self._trails[row].append((float(state.arm[row, _A.x]), float(state.arm[row, _A.y])))

    @property
    def _joint_angles(self) -> np.ndarray:
        state = self._require_reset()
        return state.arm[:, [_A.theta1, _A.theta2]]

    @property
    def _end_effectors(self) -> np.ndarray:
        state = self._require_reset()
        return state.arm[:, [_A.x, _A.y]]

    @property
    def _scenarios(self) -> list[Scenario]:
        return list(self._require_reset().scenarios)

    # -- rendering -------------------------------------------------------------

    def _draw(self, row: int, mode: str, info: dict[str, Any]) -> np.ndarray | None:
        state = self._require_reset()
        if self._renderer is None:
            from arm_nav_env.rendering import ArmRenderer

            self._renderer = ArmRenderer(self.params.l1, self.params.l2, mode, self.metadata["render_fps"])
        return self._renderer.draw(
            scenario=state.scenarios[row],
            theta1=float(state.arm[row, _A.theta1]),
            theta2=float(state.arm[row, _A.theta2]),
            trail=list(self._trails[row]),
            info=info,
        )

    def _row_info(self, row: int) -> dict[str, Any]:
        """What the status line of row ``row``'s frame shows."""
        info = core.info_row(self.params, self._require_reset(), row)
        return {key: info.get(key) for key in ("time", "distance", "clearance", "termination_reason")}

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None  # a pygame Surface does not pickle
        return state
