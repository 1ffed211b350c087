"""The ``TwoLinkArmObstacles-v0`` environment: a batch of one over the functional core."""

from __future__ import annotations

import inspect
import math
from typing import Any, NoReturn, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from arm_nav_env import core
from arm_nav_env.core import (
    EnvParams,
    ScenarioSpec,
    State,
    tables,
)
from arm_nav_env.core.validation import real_array, refuse_non_finite
from arm_nav_env.scenario import RandomScenarioConfig, Scenario
from arm_nav_env.shell import ArmNavShell


class TwoLinkArmObstaclesEnv(ArmNavShell, gym.Env[np.ndarray, np.ndarray]):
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
    exactly on that segment, and the first contact of either link with an
    obstacle by conservative advancement (`arm_nav_env.collision`), which
    cannot skip a contact for any obstacle size or step length: the arm stops
    at the contact, with its clearance within 1e-9 m of zero.

    ## Action Space

    `Box(-1, 1, (2,), float32)`: the end-effector velocity `(u1, u2)` divided by
    `v_max`. Actions of norm above 1 are scaled to norm 1 (huge finite ones
    too); a NaN or infinite action raises `ValueError`.

    | Num | Action                              | Min | Max | Unit  |
    |-----|-------------------------------------|-----|-----|-------|
    | 0   | end-effector velocity u1 / v_max    | -1  | 1   | -     |
    | 1   | end-effector velocity u2 / v_max    | -1  | 1   | -     |

    ## Observation Space

    `Box(low, high, ({{head_size}} + {{slot_size}}·max_obstacles,), float32)`, finite bounds; with
    `L = l1 + l2`. `arm_nav_env.unpack_observation` splits it into named fields.

    {{observation_table}}

    Slots `k = 0 … max_obstacles − 1` hold the scenario's obstacles in order;
    empty slots are zero with the clearance at `4L`. `X*_k` is the point of
    link 2 nearest obstacle k, so `X*_k − o_k` points the way link 2 gains
    clearance.

    ## Rewards

    A sum of named terms, each reported in `info` with its weight applied
    (`reward = Σ weight · factor`; the weights are the constructor argument
    `reward_weights`, a `RewardWeights` or a dict of some of its fields):

    {{reward_table}}

    ## Starting State

    The end-effector at the scenario's start with the paper's initial joint
    angles θ1(0), θ2(0). With `scenario="random"` each reset draws a scenario
    from the env's `np_random`: start and target in the singularity-free
    annulus at least {{start_target_distance}} m apart, {{random_obstacles}} obstacles (radius {{random_radius}} m) that satisfy
    Assumption 1 (`|o| > l1 + r`), one of them blocking the straight path.

    ## Episode End

    Terminates on success (end-effector inside the target disk), collision
    (either link touches an obstacle) or singularity (`R0 ≤ singularity_margin`,
    which includes leaving the reachable annulus); `info["termination_code"]`
    says which (0 while running, 1 success, 2 collision, 3 singularity:
    `arm_nav_env.TERMINATION_REASONS[code]`), and `info["termination_reason"]`
    names it once the episode has terminated (the key is absent before, so a
    vectorised info never holds an array of `None`). Truncates after `max_episode_steps` = {{max_episode_steps}} steps ({{episode_seconds}} s at
    `dt = {{dt}}`; `gym.make`'s TimeLimit uses the same number): the paper's
    controller slows exponentially and needs about `(D0/|v0|) ln(D0/r_T)`
    seconds, 55 s for Table I. Stepping an ended episode without `reset()`
    raises `ResetNeeded`, as do a step and a frame before the first `reset()`:
    the env enforces the order itself, so `gym.make` wraps it in no
    `OrderEnforcing`.

    `info` holds every reward term, `is_success`, `termination_code`,
    `episode_steps` (steps so far), and these measurements (the `episode_*`
    entries are the episode's metrics so far):

    {{info_table}}

    ## Arguments

    {{arguments_table}}

    `render_mode`: `None`, `"human"` or `"rgb_array"`.
    `reset(options={"scenario": ...})` overrides `scenario` for one episode.
    `v_max * dt` must not exceed the workspace's diameter `2 (l1 + l2)`.

    All but `render_mode` are the fields of `arm_nav_env.EnvParams`, the one
    place they are validated: a wrong type or value raises `ValueError` naming
    the field (`enforce_assumption_1="False"` is refused, not read as true).
    The paper's sensing region `d_max` belongs to its controller
    (`arm_nav_baselines.LyapunovPolicy`), not to the env.

    ## Version History

    - v0: initial version: exact continuous collision detection (no
      sub-step sampling); the paper's sensing region `d_max` belongs to the
      controller, not the env.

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
    >>> info["termination_code"], "termination_reason" in info
    (0, False)
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(
        self, scenario: ScenarioSpec = "random", *, render_mode: str | None = None, **params: Any
    ) -> None:
        self._setup_shell(EnvParams(scenario=scenario, **params), render_mode)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        low, high = self.params.observation_bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._ended = True  # until reset(): step() tests this one flag
        self._make_step_buffers()
        self._constants = self.params.constants
        self._step_limit = (
            math.inf if self.params.max_episode_steps is None else self.params.max_episode_steps
        )
        self._spare: State | None = None  # the state a step writes into (the two alternate)

    # -- Gymnasium API -----------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: ``(observation, info)``. ``seed`` seeds the random scenarios;
        ``options={"scenario": spec}`` sets this episode's scenario (validated before anything changes)."""
        super().reset(seed=seed)
        options = core.reset_options(options)
        spec = options.get("scenario", self.params.scenario)
        state, obs, measured = core.initial_observed(self.params, [spec], self.np_random)
        self._set_state(state)
        self._spare = State(state.scenarios, state.batch, np.empty_like(state.arm))
        self._ended = False
        obs, info = obs[0], core.info_row(self.params, state, measured=measured)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Hold ``action`` for ``dt``: ``(observation, reward, terminated, truncated, info)``. A non-finite
        action raises ``ValueError``; stepping an ended episode raises ``ResetNeeded``."""
        if self._ended:
            self._refuse_step()
        state, after = self._state, self._spare
        if type(action) is np.ndarray and action.shape == (2,) and action.dtype.char in "fd":
            a1, a2 = action.tolist()  # the common case, checked cheaply
        else:
            actions = real_array(action, "action")
            if actions.shape != (2,):
                raise ValueError(f"action must have shape (2,), got {actions.shape}")
            a1, a2 = actions.tolist()
        outcome, steps = _step_one(
            self._constants,
            state.batch.table,
            state.arm,
            a1,
            a2,
            after.arm,
            self._step_values,
            self._observation,
        )
        if outcome < 0:
            refuse_non_finite(np.array([[a1, a2]]), "action")
        self._spare = state
        if self.render_mode is None:
            self._state = after
        else:
            self._set_state(after, restarted=_NO_ROWS)
            if self.render_mode == "human":
                self.render()
        reward, info = _step_info(self._step_values_flat.tolist(), outcome, steps)
        terminated, truncated = outcome != 0, steps >= self._step_limit
        self._ended = terminated or truncated
        return self._observation_flat.copy(), reward, terminated, truncated, info

    def _make_step_buffers(self) -> None:
        # What a step writes, kept between steps so that a step allocates almost nothing.
        self._step_values = core.step_buffers()
        self._observation = np.empty((1, self.params.observation_size), dtype=np.float32)
        self._step_values_flat, self._observation_flat = (
            self._step_values.reshape(-1),
            self._observation.reshape(-1),
        )

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._make_step_buffers()  # pickling copies the flat views apart from their arrays

    def _refuse_step(self) -> NoReturn:
        state = self._require_reset()  # raises before the first reset
        reason = state.termination_reason(0) or "truncated"
        raise gym.error.ResetNeeded(f"the episode has ended ({reason}); call reset() before step()")

    # -- read-only state ---------------------------------------------------

    @property
    def joint_angles(self) -> tuple[float, float]:
        """Current ``(θ1, θ2)`` in rad (θ1 unwrapped)."""
        theta1, theta2 = self._joint_angles[0]
        return float(theta1), float(theta2)

    @property
    def end_effector(self) -> tuple[float, float]:
        """Current end-effector ``(x, y)`` in m."""
        x, y = self._end_effectors[0]
        return float(x), float(y)

    @property
    def scenario(self) -> Scenario:
        """The scenario of the current episode."""
        return self._scenarios[0]

    # -- rendering ---------------------------------------------------------

    def render(self) -> np.ndarray | None:
        """An ``(H, W, 3)`` uint8 frame in ``rgb_array`` mode; draws to a window in ``human`` mode."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        return self._draw(0, self.render_mode, self._row_info(0))

    def close(self) -> None:
        self._close_renderer()


_NO_ROWS = np.empty(0, dtype=np.intp)
_step_one, _step_info = core.step_one, core.step_info  # module globals: a step looks each up once


def _signature() -> inspect.Signature:
    """``help()`` and IDEs show the parameters of :class:`EnvParams` as the constructor's keywords."""
    parameters = [inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD)]
    for item in inspect.signature(EnvParams).parameters.values():
        kind = (
            inspect.Parameter.POSITIONAL_OR_KEYWORD
            if item.name == "scenario"
            else inspect.Parameter.KEYWORD_ONLY
        )
        parameters.append(item.replace(kind=kind))
    parameters.append(inspect.Parameter("render_mode", inspect.Parameter.KEYWORD_ONLY, default=None))
    return inspect.Signature(parameters)


def _prose_defaults() -> dict[str, str]:
    """The numbers the docstring's prose names (``{{name}}``), from where each is declared."""
    rules, params = RandomScenarioConfig(), EnvParams()
    low, high = rules.obstacle_radius
    return {
        "head_size": str(core.OBSERVATION_HEAD.size),
        "slot_size": str(core.OBSERVATION_SLOT.size),
        "start_target_distance": f"{rules.min_start_target_distance:g}",
        "random_obstacles": f"{params.min_random_obstacles} to {params.max_random_obstacles}",
        "random_radius": f"{low:g}–{high:g}",
        "max_episode_steps": str(params.max_episode_steps),
        "episode_seconds": f"{params.max_episode_steps * params.dt:g}",
        "dt": f"{params.dt:g}",
    }


TwoLinkArmObstaclesEnv.__init__.__signature__ = _signature()  # type: ignore[attr-defined]
TwoLinkArmObstaclesEnv.__doc__ = tables.fill_doc(
    TwoLinkArmObstaclesEnv.__doc__ or "",
    observation_table=tables.observation_table(),
    reward_table=tables.reward_table(),
    info_table=tables.info_table(),
    arguments_table=tables.arguments_table(EnvParams),
)
for _name, _value in _prose_defaults().items():
    TwoLinkArmObstaclesEnv.__doc__ = TwoLinkArmObstaclesEnv.__doc__.replace("{{" + _name + "}}", _value)
