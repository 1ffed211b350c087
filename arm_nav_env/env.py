"""The ``TwoLinkArmObstacles-v0`` environment."""

from __future__ import annotations

import math
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from arm_nav_env.dynamics import (
    ArmModel,
    ArmState,
    RewardWeights,
    ScenarioBatch,
    action_to_velocity,
    arm_clearances,
    reward_terms,
    step_arms,
)
from arm_nav_env.observation import (
    clearance_columns,
    observation_bounds,
    task_observation,
    write_arm_observation,
)
from arm_nav_env.scenario import (
    PRESETS,
    RandomScenarioConfig,
    Scenario,
    random_scenario,
    validate_scenario,
)

TERMINATION_REASONS = ("success", "collision", "singularity")


def resolve_scenario(spec: str | Scenario) -> str | Scenario:
    """Check a scenario option: ``"random"``, a preset name or a :class:`Scenario`."""
    if isinstance(spec, Scenario):
        return spec
    if spec == "random":
        return spec
    if isinstance(spec, str) and spec in PRESETS:
        return PRESETS[spec]
    raise ValueError(
        f"scenario must be 'random', a preset name {sorted(PRESETS)} or a Scenario, got {spec!r}"
    )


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

    `Box(low, high, (17 + 5·max_obstacles,), float32)`, finite bounds; with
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
    | 9              | R0 = l2 sin θ2, distance to the singular line | 0    | l2   | m    |
    | 10             | elbow x                                       | -l1  | l1   | m    |
    | 11             | elbow y                                       | -l1  | l1   | m    |
    | 12             | target x (p1)                                 | -L   | L    | m    |
    | 13             | target y (p2)                                 | -L   | L    | m    |
    | 14             | start x, x(0)                                 | -L   | L    | m    |
    | 15             | start y, y(0)                                 | -L   | L    | m    |
    | 16             | target radius r_T                             | 0    | L    | m    |
    | 17 + 5k        | obstacle k centre x                           | -2L  | 2L   | m    |
    | 18 + 5k        | obstacle k centre y                           | -2L  | 2L   | m    |
    | 19 + 5k        | obstacle k radius                             | 0    | L    | m    |
    | 20 + 5k        | obstacle k present (1) or empty slot (0)      | 0    | 1    | -    |
    | 21 + 5k        | link-2 clearance R_k to obstacle k            | -L   | 4L   | m    |

    Slots `k = 0 … max_obstacles − 1` hold the scenario's obstacles in order;
    empty slots are zero with the clearance at `4L`.

    ## Rewards

    A sum of named terms, each reported in `info` with its weight applied
    (weights are constructor arguments, see `RewardWeights`):
    `reward_progress` (metres of distance to the target gained, ×1),
    `reward_success` (+10 on entering the target disk), `reward_collision`
    (−10), `reward_singularity` (−10), `reward_time` (−0.01 per step),
    `reward_control` (−0.001 |a|²) and `reward_proximity` (up to −0.1 per step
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
    (57,)
    >>> round(info["distance"], 3)
    13.153
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    >>> info["termination_reason"] is None
    True
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: str | Scenario = "random",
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
        self.model = ArmModel(
            l1=float(l1),
            l2=float(l2),
            dt=float(dt),
            v_max=float(v_max),
            singularity_margin=float(singularity_margin),
            safety_margin=float(safety_margin),
            collision_resolution=float(collision_resolution),
        )
        if not (isinstance(max_obstacles, int | np.integer) and max_obstacles >= 1):
            raise ValueError(f"max_obstacles must be an int >= 1, got {max_obstacles!r}")
        if not (math.isfinite(d_max) and d_max > 0.0):
            raise ValueError(f"d_max must be finite and > 0, got {d_max}")
        if max_random_obstacles > max_obstacles:
            raise ValueError(
                f"max_random_obstacles={max_random_obstacles} exceeds max_obstacles={max_obstacles}"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        self.max_obstacles = int(max_obstacles)
        self.d_max = float(d_max)
        self.enforce_assumption_1 = bool(enforce_assumption_1)
        self.random_config = RandomScenarioConfig(
            min_obstacles=int(min_random_obstacles), max_obstacles=int(max_random_obstacles)
        )
        if isinstance(reward_weights, dict):
            reward_weights = RewardWeights(**reward_weights)
        self.reward_weights = reward_weights or RewardWeights()
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / self.model.dt))}

        self._scenario_spec = self._checked(scenario)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        low, high = observation_bounds(self.model, self.max_obstacles)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._clearance_columns = clearance_columns(self.max_obstacles)
        self._batch = ScenarioBatch.empty(1, self.max_obstacles)
        self._scenario: Scenario | None = None
        self._state: ArmState | None = None
        self._renderer: Any = None
        self._trail: list[tuple[float, float]] = []
        self._last_info: dict[str, Any] = {}

    # -- scenario handling -------------------------------------------------

    def _checked(self, spec: str | Scenario) -> str | Scenario:
        resolved = resolve_scenario(spec)
        if isinstance(resolved, Scenario):
            validate_scenario(
                resolved,
                l1=self.model.l1,
                l2=self.model.l2,
                singularity_margin=self.model.singularity_margin,
                max_obstacles=self.max_obstacles,
                enforce_assumption_1=self.enforce_assumption_1,
            )
            for index, (ox, oy, r) in enumerate(resolved.obstacles):
                bound = 2.0 * self.model.reach
                if max(abs(ox), abs(oy)) > bound or r > self.model.reach:
                    raise ValueError(
                        f"scenario.obstacles[{index}]=({ox}, {oy}, {r}) lies outside the observation "
                        f"bounds: |ox|, |oy| <= {bound} m and r <= {self.model.reach} m"
                    )
        return resolved

    def draw_scenario(self, spec: str | Scenario | None = None) -> Scenario:
        """The scenario the next reset would use for ``spec``, drawing from ``np_random`` if random."""
        resolved = self._scenario_spec if spec is None else self._checked(spec)
        if isinstance(resolved, Scenario):
            return resolved
        return random_scenario(
            self.np_random,
            l1=self.model.l1,
            l2=self.model.l2,
            singularity_margin=self.model.singularity_margin,
            config=self.random_config,
        )

    # -- Gymnasium API -----------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        unknown = set(options) - {"scenario"}
        if unknown:
            raise ValueError(f"reset options has unknown keys {sorted(unknown)}; only 'scenario' is accepted")
        self._scenario = self.draw_scenario(options.get("scenario"))
        self._batch.set_row(0, self._scenario)
        self._state = ArmState.at_start(self.model, self._batch)
        self._task_obs = task_observation(self.model, self._batch)
        link2, clearance = arm_clearances(self.model, self._state, self._batch)
        distance = np.hypot(*(self._batch.target[0] - self._batch.start[0]))
        self._distance = np.array([distance])
        self._elapsed = 0.0
        self._trail = [self._scenario.start]
        info = self._info(clearance[0], None)
        obs = self._observe(link2)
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
        self._elapsed += float(transition.elapsed[0])
        reason = None
        if transition.reached[0]:
            reason = "success"
        elif transition.collided[0]:
            reason = "collision"
        elif transition.singular[0]:
            reason = "singularity"
        info = self._info(transition.clearance[0], reason)
        reward = 0.0
        for name, value in terms.items():
            term = float(value[0])
            info[name] = term
            reward += term
        self._trail.append((float(self._state.x[0]), float(self._state.y[0])))
        obs = self._observe(transition.link2_clearance)
        if self.render_mode == "human":
            self.render()
        return obs, reward, reason is not None, False, info

    def _observe(self, link2_clearance: np.ndarray) -> np.ndarray:
        obs = self._task_obs.copy()
        write_arm_observation(
            self.model, obs, self._state, self._batch, link2_clearance, self._clearance_columns
        )
        return obs[0]

    def _info(self, clearance: float, reason: str | None) -> dict[str, Any]:
        state = self._state
        distance = float(self._distance[0])
        clearance = float(clearance)
        info = {
            "is_success": reason == "success",
            "termination_reason": reason,
            "distance": distance,
            "clearance": clearance,
            "singularity_distance": float(self.model.l2 * abs(math.sin(state.theta2[0]))),
            "lyapunov": 0.5 * distance * distance,
            "cost": float(clearance < self.model.safety_margin),
            "time": self._elapsed,
        }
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
