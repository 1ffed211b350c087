"""``SafetyFilter``: any ``predict`` policy made collision-free by :mod:`arm_nav_env.safety`."""

from __future__ import annotations

from typing import Any

import numpy as np

from arm_nav_baselines.policy import BatchedPolicy
from arm_nav_env.core import env_default, params_of, whole_number
from arm_nav_env.safety import FilterParams, filter_actions, scenario_table_of_observations


class SafetyFilter(BatchedPolicy):
    """Wrap a policy with SB3's ``predict``; each action is replaced by the closest safe one.

    Safe means the exact next step sweeps clear of every obstacle and the
    singular configurations and keeps the discrete-time barrier condition of
    :mod:`arm_nav_env.safety` (``γ`` = ``gamma``, clearance ``margin`` in m).
    After each call, :attr:`last_correction` holds how far each action moved
    (in units of ``v_max``; 0 where it was already safe), which the evaluation
    harness sums into the episodes' intervention counts.

    Args:
        policy: anything with ``predict(observation, state, episode_start, deterministic)``.
        params: the arm, step and barrier parameters (:meth:`from_env` takes them from an env).
        max_obstacles: observation slots of the env (the default env's if omitted).
    """

    def __init__(self, policy: Any, params: FilterParams, *, max_obstacles: int | None = None) -> None:
        if not callable(getattr(policy, "predict", None)):
            raise ValueError(f"policy must have a predict method, got {type(policy).__name__}")
        if not isinstance(params, FilterParams):
            raise ValueError(f"params must be a FilterParams, got {type(params).__name__}")
        self.policy, self.params = policy, params
        slots = env_default("max_obstacles") if max_obstacles is None else max_obstacles
        self.max_obstacles = whole_number("max_obstacles", slots, minimum=1)
        self.last_correction: np.ndarray | None = None

    checked_as = "this filter"

    def share_plans(self, scenarios: Any, plans: Any) -> None:
        """Passes plans on to the wrapped policy (a filtered planner follows them too)."""
        share = getattr(self.policy, "share_plans", None)
        if share is not None:
            share(scenarios, plans)

    @classmethod
    def from_env(cls, policy: Any, env: Any, **filter_kwargs: float) -> SafetyFilter:
        """A filter for ``policy`` on an env's arm (single or vector, wrapped or not); ``gamma``, ``margin``,
        ``singularity_spare`` may be given."""
        params = params_of(env)
        return cls(policy, FilterParams.of_env(params, **filter_kwargs), max_obstacles=params.max_obstacles)

    def __repr__(self) -> str:
        p = self.params
        return f"SafetyFilter({self.policy!r}, gamma={p.gamma}, margin={p.margin}, singularity_spare={p.singularity_spare})"

    def predict_batch(
        self, batch: np.ndarray, state: Any, episode_start: np.ndarray | None, deterministic: bool
    ) -> tuple[np.ndarray, Any]:
        """The wrapped policy's actions for ``(N, D)``, filtered; its recurrent state passes through."""
        actions, state = self.policy.predict(
            batch, state=state, episode_start=episode_start, deterministic=deterministic
        )
        table, positions, errors = scenario_table_of_observations(batch, self.max_obstacles)
        filtered, correction = filter_actions(
            self.params, table, positions, np.asarray(actions).reshape(-1, 2), errors
        )
        self.last_correction = correction
        return filtered, state
