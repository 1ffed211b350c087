"""The ``TwoLinkArmObstacles-v0`` environment."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from arm_nav_env.dynamics import (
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


class TwoLinkArmObstaclesEnv(gym.Env[np.ndarray, np.ndarray]):
    """
    ## Description

    The kinematic 2-link revolute arm of Prasad, Sharma and Vanualailai, "Motion
    Control of a 2-link Revolute Manipulator in an Obstacle-Ridden Workspace"
    (system (1)). The arm is anchored at the origin; links of length `l1` and `l2`
    meet at the elbow `(l1 cos θ1, l1 sin θ1)` and the end-effector is at
    `x = l1 cos θ1 − l2 cos(θ1+θ2)`, `y = l1 sin θ1 − l2 sin(θ1+θ2)`. The agent
    commands the end-effector's velocity; system (1) turns it into joint rates.
    The task is to bring the end-effector into a target disk without either link
    touching a circular obstacle and without reaching a singular configuration
    (`sin θ2 = 0`, arm fully stretched or folded back).

    Each step holds the commanded velocity for `dt` seconds and advances the arm
    by the exact flow of system (1) under that hold: the end-effector moves on a
    straight line and the joints follow the paper's inverse kinematics on the
    branch `0 < θ2 < π`. Target entry and the singularity margin are solved
    exactly on that segment; collisions are checked at sub-steps at most
    `collision_resolution` metres of link motion apart, so the arm cannot pass
    through an obstacle within a step.

    ## Action Space

    `Box(-1, 1, (2,), float32)`: the end-effector velocity `(u1, u2)` divided by
    `v_max`. Actions of norm above 1 are scaled to norm 1; a NaN or infinite
    action raises `ValueError`.

    | Num | Action                              | Min | Max | Unit  |
    |-----|-------------------------------------|-----|-----|-------|
    | 0   | end-effector velocity u1 / v_max    | -1  | 1   | -     |
    | 1   | end-effector velocity u2 / v_max    | -1  | 1   | -     |

    ## Observation Space

    `Box(low, high, (19 + 7·max_obstacles,), float32)`, finite bounds; with
    `L = l1 + l2`. `arm_nav_env.unpack_observation` splits it into named fields.

    | Num            | Observation                                   | Min  | Max  | Unit |
    |----------------|-----------------------------------------------|------|------|------|
    | 0              | cos θ1                                        | -1   | 1    | -    |
    | 1              | sin θ1                                        | -1   | 1    | -    |
    | 2              | cos θ2                                        | -1   | 1    | -    |
    | 3              | sin θ2                                        | -1   | 1    | -    |
    | 4              | end-effector x                                | -L   | L    | m    |
    | 5              | end-effector y                                | -L   | L    | m    |
    | 6              | target x − end-effector x                     | -2L  | 2L   | m    |
    | 7              | target y − end-effector y                     | -2L  | 2L   | m    |
    | 8              | distance to the target centre                 | 0    | 2L   | m    |
    | 9              | unit direction to the target, x               | -1   | 1    | -    |
    | 10             | unit direction to the target, y               | -1   | 1    | -    |
    | 11             | R0 = l2 sin θ2, distance to the singular line | 0    | l2   | m    |
    | 12             | elbow x                                       | -l1  | l1   | m    |
    | 13             | elbow y                                       | -l1  | l1   | m    |
    | 14             | target x (p1)                                 | -L   | L    | m    |
    | 15             | target y (p2)                                 | -L   | L    | m    |
    | 16             | start x, x(0)                                 | -L   | L    | m    |
    | 17             | start y, y(0)                                 | -L   | L    | m    |
    | 18             | target radius r_T                             | 0    | L    | m    |
    | 19 + 7k        | obstacle k centre x                           | -2L  | 2L   | m    |
    | 20 + 7k        | obstacle k centre y                           | -2L  | 2L   | m    |
    | 21 + 7k        | obstacle k radius                             | 0    | L    | m    |
    | 22 + 7k        | obstacle k present (1) or empty slot (0)      | 0    | 1    | -    |
    | 23 + 7k        | link-2 clearance R_k to obstacle k            | -L   | 4L   | m    |
    | 24 + 7k        | x of X*_k − o_k, centre to link 2's nearest   | -4L  | 4L   | m    |
    | 25 + 7k        | y of X*_k − o_k                               | -4L  | 4L   | m    |

    Slots `k = 0 … max_obstacles − 1` hold the scenario's obstacles in order;
    empty slots are zero with the clearance at `4L`. `X*_k` is the point of
    link 2 nearest obstacle k, so `X*_k − o_k` points the way link 2 gains
    clearance.

    ## Rewards

    A sum of named terms, each reported in `info` with its weight applied
    (weights are constructor arguments, see `RewardWeights`):
    `reward_progress` (metres of distance to the target gained, ×1),
    `reward_success` (+10 on entering the target disk), `reward_collision`
    (−50), `reward_singularity` (−50), `reward_time` (−0.01 per step),
    `reward_control` (−0.001 |a|²) and `reward_proximity` (up to −1 per step
    while the clearance is inside `safety_margin`).

    ## Starting State

    The end-effector at the scenario's start with the paper's initial joint
    angles θ1(0), θ2(0). With `scenario="random"` each reset draws a scenario
    from the env's `np_random`: start and target in the singularity-free
    annulus at least 4 m apart, 1 to 4 obstacles (radius 0.4–1 m) that satisfy
    Assumption 1 (`|o| > l1 + r`), one of them blocking the straight path.

    ## Episode End

    Terminates on success (end-effector inside the target disk), collision
    (either link touches an obstacle) or singularity (`R0 ≤ singularity_margin`,
    which includes leaving the reachable annulus); `info["termination_reason"]`
    says which. Truncates after 1000 steps (100 s at `dt = 0.1`): the paper's
    controller slows exponentially and needs about `(D0/|v0|) ln(D0/r_T)`
    seconds, 55 s for Table I.

    ## Arguments

    - `scenario`: `"random"` (default), `"paper-sim1"`, `"paper-ex1"`,
      `"paper-ex2"`, or a `Scenario`. `reset(options={"scenario": ...})`
      overrides it for one episode.
    - `l1`, `l2`: link lengths, m (6, 6). `dt`: control step, s (0.1).
      `v_max`: largest end-effector speed, m/s (1).
    - `max_obstacles`: observation slots (8). `min_random_obstacles`,
      `max_random_obstacles`: count range of random scenarios (1, 4).
    - `d_max`: the paper's sensing region, m (1); observation consumers such as
      the Lyapunov policy read it from the env.
    - `singularity_margin` (0.25 m), `safety_margin` (0.25 m),
      `collision_resolution` (0.05 m), `enforce_assumption_1` (True).
    - `reward_weights`: a `RewardWeights` or a dict of its fields.
    - `render_mode`: `None`, `"human"` or `"rgb_array"`.

    ## Version History

    - v0: initial version.

    ## Example

    >>> import gymnasium as gym
    >>> import arm_nav_env
    >>> env = gym.make("TwoLinkArmObstacles-v0", scenario="paper-sim1")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape
    (75,)
    >>> round(info["distance"], 3)
    13.153
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    >>> info["termination_reason"] is None
    True
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 10}

    def __init__(
        self,
        scenario: ScenarioSpec = "random",
        *,
        l1: float = 6.0,
        l2: float = 6.0,
        dt: float = 0.1,
        v_max: float = 1.0,
        max_obstacles: int = 8,
        min_random_obstacles: int = 1,
        max_random_obstacles: int = 4,
        d_max: float = 1.0,
        singularity_margin: float = 0.25,
        safety_margin: float = 0.25,
        collision_resolution: float = 0.05,
        enforce_assumption_1: bool = True,
        reward_weights: RewardWeights | dict[str, float] | None = None,
        render_mode: str | None = None,
    ) -> None:
        self.settings = EnvSettings.create(
            scenario,
            l1=l1,
            l2=l2,
            dt=dt,
            v_max=v_max,
            max_obstacles=max_obstacles,
            min_random_obstacles=min_random_obstacles,
            max_random_obstacles=max_random_obstacles,
            d_max=d_max,
            singularity_margin=singularity_margin,
            safety_margin=safety_margin,
            collision_resolution=collision_resolution,
            enforce_assumption_1=enforce_assumption_1,
            reward_weights=reward_weights,
            render_mode=render_mode,
        )
        self.model = self.settings.model
        self.max_obstacles = self.settings.max_obstacles
        self.d_max = self.settings.d_max
        self.reward_weights = self.settings.reward_weights
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / self.model.dt))}
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        low, high = self.settings.observation_bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._batch = ScenarioBatch.empty(1, self.max_obstacles)
        self._scenario: Scenario | None = None
        self._state: ArmState | None = None
        self._renderer: Any = None
        self._trail: list[tuple[float, float]] = []
        self._last_info: dict[str, Any] = {}

    # -- Gymnasium API -----------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        unknown = set(options) - {"scenario"}
        if unknown:
            raise ValueError(f"reset options has unknown keys {sorted(unknown)}; only 'scenario' is accepted")
        spec = self.settings.checked(options["scenario"]) if "scenario" in options else self.settings.scenario
        (self._scenario,) = self.settings.draw([spec], self.np_random)
        self._batch.set_row(0, self._scenario)
        self._state = ArmState.at_start(self.model, self._batch)
        self._task_obs = task_observation(self.model, self._batch)
        clearances = arm_clearances(self.model, self._state, self._batch)
        self._distance = self._batch.start_distance.copy()
        self._elapsed = np.zeros(1)
        self._trail = [self._scenario.start]
        info = self._info(clearances.smallest, 0)
        obs = self._observe(clearances)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._state is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (2,):
            raise ValueError(f"action must have shape (2,), got {action.shape}")
        velocity = action_to_velocity(self.model, action[None, :])
        transition = step_arms(self.model, self._state, self._batch, velocity, self._distance)
        terms = reward_terms(
            self.reward_weights, self.model, transition, self._distance, velocity / self.model.v_max
        )
        self._state = transition.state
        self._distance = transition.distance
        self._elapsed = self._elapsed + transition.elapsed
        code = int(termination_codes(transition)[0])
        info = self._info(transition.clearance, code)
        reward = 0.0
        for name, value in terms.items():
            info[name] = float(value[0])
            reward += info[name]
        self._trail.append((float(self._state.x[0]), float(self._state.y[0])))
        obs = self._observe(transition.clearances)
        if self.render_mode == "human":
            self.render()
        return obs, reward, code != 0, False, info

    def _observe(self, clearances: Clearances) -> np.ndarray:
        obs = self._task_obs.copy()
        write_arm_observation(self.model, obs, self._state, self._batch, clearances)
        return obs[0]

    def _info(self, clearance: np.ndarray, code: int) -> dict[str, Any]:
        reason = TERMINATION_REASONS[code]
        info: dict[str, Any] = {"is_success": reason == "success", "termination_reason": reason}
        measured = state_info(self.model, self._state, self._distance, clearance, self._elapsed)
        for name, value in measured.items():
            info[name] = float(value[0])
        self._last_info = info
        return info

    # -- read-only state ---------------------------------------------------

    @property
    def joint_angles(self) -> tuple[float, float]:
        """Current ``(θ1, θ2)`` in rad (θ1 unwrapped)."""
        self._require_reset()
        return float(self._state.theta1[0]), float(self._state.theta2[0])

    @property
    def end_effector(self) -> tuple[float, float]:
        """Current end-effector ``(x, y)`` in m."""
        self._require_reset()
        return float(self._state.x[0]), float(self._state.y[0])

    @property
    def scenario(self) -> Scenario:
        """The scenario of the current episode."""
        self._require_reset()
        return self._scenario

    def _require_reset(self) -> None:
        if self._state is None:
            raise gym.error.ResetNeeded("call reset() first")

    # -- rendering ---------------------------------------------------------

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        self._require_reset()
        if self._renderer is None:
            from arm_nav_env.rendering import ArmRenderer

            self._renderer = ArmRenderer(
                self.model, self.d_max, self.render_mode, self.metadata["render_fps"]
            )
        return self._renderer.draw(
            scenario=self._scenario,
            theta1=float(self._state.theta1[0]),
            theta2=float(self._state.theta2[0]),
            trail=self._trail,
            info=self._last_info,
        )

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_renderer"] = None  # a pygame Surface does not pickle
        return state
