"""Policy-agnostic evaluation on a fixed set of scenarios, batched through the functional core.

Any object with ``predict(observations) -> (actions, state)`` works: the
Lyapunov policy, a loaded SB3 model, :class:`RandomPolicy`. Every policy sees
exactly the scenarios it is given; the first episode of each is measured.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Protocol

import numpy as np

from arm_nav_env import core
from arm_nav_env.core import TERMINATION_REASONS
from arm_nav_env.observation import END_EFFECTOR
from arm_nav_env.safety import INTERVENTION_THRESHOLD
from arm_nav_env.scenario import Scenario

OUTCOMES = ("success", "collision", "singularity", "stalled", "timeout")
"""Outcomes of an episode: ``stalled`` is a timeout with the arm at rest (see :data:`STALL_WINDOW`)."""
STALL_WINDOW = 5.0
"""Seconds over which a timed-out episode's end-effector must have moved less than :data:`STALL_DISTANCE`
to count as stalled rather than as another timeout."""
STALL_DISTANCE = 0.05
"""Metres; see :data:`STALL_WINDOW`."""
# The episode metrics the core accumulates, read from each episode's last info.
EPISODE_METRICS = (
    "time",
    "episode_steps",
    "episode_path_length",
    "episode_min_clearance",
    "episode_cost",
    "episode_mean_action_norm",
    "episode_return",
)


class Policy(Protocol):
    """What the harness needs: SB3's ``predict``."""

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]: ...


class RandomPolicy:
    """Uniform random actions in ``[-1, 1]²``, seeded."""

    sequential = True
    """Its stream runs on from one call to the next, so a cluster runs all its episodes in one task."""

    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        shape = (*np.asarray(observation).shape[:-1], 2)
        return self.rng.uniform(-1.0, 1.0, size=shape).astype(np.float32), None


@dataclass(frozen=True)
class EpisodeResult:
    """One episode's measurements."""

    outcome: str
    time: float
    """Seconds until the episode ended."""
    steps: int
    path_length: float
    """Metres travelled by the end-effector."""
    min_clearance: float
    cost: float
    """Summed ``info["cost"]``: steps within the safety margin of an obstacle."""
    mean_action_norm: float
    episode_return: float
    interventions: int = 0
    """Steps at which a safety filter changed the policy's action (policies with ``last_correction``)."""
    correction: float = 0.0
    """Summed size of those changes, in units of ``v_max``."""


def run_episodes(
    policy: Policy,
    scenarios: Sequence[Scenario],
    *,
    env_kwargs: dict[str, Any] | None = None,
    max_episode_steps: int | None = None,
    batch_size: int = 1024,
    progress: Any = None,
    on_end: Callable[[core.State, np.ndarray, np.ndarray], None] | None = None,
) -> list[EpisodeResult]:
    """Run one episode of ``policy`` on each scenario; results in the scenarios' order.

    ``progress``, if given, is called with the number of episodes finished in each batch. ``on_end``, if
    given, is called at each step where episodes end with the state, the rows of it that ended and the
    indices of their scenarios, before those rows leave the batch (to measure the final poses).
    """
    results: list[EpisodeResult] = []
    for first in range(0, len(scenarios), batch_size):
        chunk = list(scenarios[first : first + batch_size])
        ended = None
        if on_end is not None:
            ended = functools.partial(_offset_rows, on_end, first)
        results += _run_batch(policy, chunk, env_kwargs or {}, max_episode_steps, ended)
        if progress is not None:
            progress(len(chunk))
    return results


def _offset_rows(
    on_end: Callable[[core.State, np.ndarray, np.ndarray], None],
    first: int,
    state: core.State,
    rows: np.ndarray,
    indices: np.ndarray,
) -> None:
    on_end(state, rows, indices + first)


def _run_batch(
    policy: Policy,
    scenarios: list[Scenario],
    env_kwargs: dict[str, Any],
    max_episode_steps: int | None,
    on_end: Callable[[core.State, np.ndarray, np.ndarray], None] | None = None,
) -> list[EpisodeResult]:
    n = len(scenarios)
    limit = {} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}
    # The functional core, as the vector env steps it (bit for bit), without autoreset: a row whose
    # episode ended leaves the batch, so neither the policy nor the step works on it again.
    params = core.EnvParams(**{**env_kwargs, **limit})
    state = core.initial(params, scenarios, np.random.default_rng(0))
    obs = core.observation(params, state)
    rows = np.arange(n)  # the scenario of each row of `state`
    window = max(1, round(STALL_WINDOW / params.dt))
    # End-effector positions of the last `window` steps, a ring buffer indexed by step.
    positions = np.empty((window + 1, n, 2))
    positions[0] = obs[:, END_EFFECTOR]
    ended: dict[str, np.ndarray] = {"moved": np.full(n, np.inf)}
    interventions, correction = np.zeros(n, dtype=np.int64), np.zeros(n)
    steps = 0
    while len(rows):
        chosen, _ = policy.predict(obs, deterministic=True)
        actions = np.asarray(chosen, dtype=np.float32).reshape(len(rows), 2)
        changed = getattr(policy, "last_correction", None)
        if changed is not None:
            changed = np.asarray(changed, dtype=np.float64).reshape(len(rows))
            interventions[rows] += changed > INTERVENTION_THRESHOLD
            correction[rows] += changed
        state, _, obs, measured = core.step(params, state, actions)
        steps += 1
        positions[steps % (window + 1), rows] = obs[:, END_EFFECTOR]
        done = core.terminal(params, state) | core.truncated(params, state)
        finished = np.flatnonzero(done)
        if not len(finished):
            continue
        final = core.info(params, state, measured)
        scenario = rows[finished]
        if on_end is not None:
            on_end(state, finished, scenario)
        for key in ("termination_code", *EPISODE_METRICS):
            ended.setdefault(key, np.empty(n, dtype=final[key].dtype))[scenario] = final[key][finished]
        if steps >= window:
            then = positions[(steps - window) % (window + 1), scenario]
            ended["moved"][scenario] = np.hypot(*(positions[steps % (window + 1), scenario] - then).T)
        running = np.flatnonzero(~done)
        state, obs, rows = core.select_rows(state, running), obs[running], rows[running]
    return [
        EpisodeResult(
            outcome=TERMINATION_REASONS[ended["termination_code"][i]]
            or ("stalled" if ended["moved"][i] < STALL_DISTANCE else "timeout"),
            time=float(ended["time"][i]),
            steps=int(ended["episode_steps"][i]),
            path_length=float(ended["episode_path_length"][i]),
            min_clearance=float(ended["episode_min_clearance"][i]),
            cost=float(ended["episode_cost"][i]),
            mean_action_norm=float(ended["episode_mean_action_norm"][i]),
            episode_return=float(ended["episode_return"][i]),
            interventions=int(interventions[i]),
            correction=float(correction[i]),
        )
        for i in range(n)
    ]


def wilson_interval(successes: int, trials: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion."""
    if trials == 0:
        return (0.0, 1.0)
    p = successes / trials
    denominator = 1 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    return (max(0.0, centre - half), min(1.0, centre + half))


def mean_interval(values: Sequence[float], z: float = 1.959963984540054) -> tuple[float, float, float]:
    """Mean and its normal-approximation 95% interval; NaNs if empty."""
    data = np.asarray(values, dtype=np.float64)
    if len(data) == 0:
        return (math.nan, math.nan, math.nan)
    mean = float(data.mean())
    half = z * float(data.std(ddof=1)) / math.sqrt(len(data)) if len(data) > 1 else math.nan
    return (mean, mean - half, mean + half)


def quantile_interval(values: Sequence[float], q: float, z: float = 1.959963984540054) -> dict[str, float]:
    """The ``q`` quantile of ``values`` and a distribution-free 95% interval from order statistics.

    The interval's ends are the sorted values at ranks ``n q ∓ z √(n q (1 − q))``
    (the normal approximation of the binomial count below the quantile); NaNs if empty.
    """
    data = np.sort(np.asarray(values, dtype=np.float64))
    n = len(data)
    if n == 0:
        return {"value": math.nan, "low": math.nan, "high": math.nan}
    spread = z * math.sqrt(n * q * (1.0 - q))
    low = min(max(math.floor(n * q - spread), 0), n - 1)
    high = min(max(math.ceil(n * q + spread), 1), n) - 1
    return {"value": float(np.quantile(data, q)), "low": float(data[low]), "high": float(data[high])}


def summarize(
    results: Sequence[EpisodeResult],
    optimal_times: Sequence[float] | None = None,
    lower_bounds: Sequence[float] | None = None,
) -> dict[str, Any]:
    """Rates with Wilson intervals, and means with intervals; times and paths over successes.

    With ``optimal_times`` (the planner's, one per episode; ``inf`` where no
    path exists) also: the number of solvable scenarios, the success rate among
    them, and the median and 90th percentile of the time to target over the
    optimal time, over successes on solvable scenarios. With ``lower_bounds``
    (the planner's lower bounds on the optimal time) also the same quantiles of
    the time over the lower bound, so a policy's ratio is bracketed.
    """
    n = len(results)
    summary: dict[str, Any] = {"episodes": n}
    for name in OUTCOMES:
        count = sum(r.outcome == name for r in results)
        low, high = wilson_interval(count, n)
        summary[f"{name}_count"] = count
        summary[f"{name}_rate"] = {"value": count / n if n else math.nan, "low": low, "high": high}
    successes = [r for r in results if r.outcome == "success"]
    for key, values in (
        ("time_to_target", [r.time for r in successes]),
        ("path_length", [r.path_length for r in successes]),
        ("min_clearance", [r.min_clearance for r in results if math.isfinite(r.min_clearance)]),
        ("cost", [r.cost for r in results]),
        ("mean_action_norm", [r.mean_action_norm for r in results]),
        ("episode_return", [r.episode_return for r in results]),
        ("intervention_rate", [r.interventions / max(r.steps, 1) for r in results]),
    ):
        mean, low, high = mean_interval(values)
        summary[key] = {"value": mean, "low": low, "high": high}
    finite = [r.min_clearance for r in results if math.isfinite(r.min_clearance)]
    summary["smallest_clearance"] = min(finite) if finite else math.inf
    summary["total_cost"] = float(sum(r.cost for r in results))
    summary["interventions"] = int(sum(r.interventions for r in results))
    summary["mean_correction"] = (
        sum(r.correction for r in results) / summary["interventions"] if summary["interventions"] else 0.0
    )
    if optimal_times is not None:
        if len(optimal_times) != n:
            raise ValueError(f"optimal_times has {len(optimal_times)} entries for {n} episodes")
        solvable = [(r, t) for r, t in zip(results, optimal_times, strict=True) if math.isfinite(t)]
        won = [r.time / t for r, t in solvable if r.outcome == "success" and t > 0]
        low, high = wilson_interval(len(won), len(solvable))
        summary["solvable_count"] = len(solvable)
        summary["success_among_solvable_rate"] = {
            "value": len(won) / len(solvable) if solvable else math.nan,
            "low": low,
            "high": high,
        }
        summary["success_on_unsolvable_count"] = sum(
            r.outcome == "success"
            for r, t in zip(results, optimal_times, strict=True)
            if not math.isfinite(t)
        )
        # Collisions apart on the two kinds: without a planned path the right answer is to stay safe.
        unsolvable = [r for r, t in zip(results, optimal_times, strict=True) if not math.isfinite(t)]
        for kind, group in (("solvable", [r for r, _ in solvable]), ("unsolvable", unsolvable)):
            collided = sum(r.outcome == "collision" for r in group)
            low, high = wilson_interval(collided, len(group))
            summary[f"collision_on_{kind}_count"] = collided
            summary[f"collision_on_{kind}_rate"] = {
                "value": collided / len(group) if group else math.nan,
                "low": low,
                "high": high,
            }
        summary["time_ratio_median"] = quantile_interval(won, 0.5)
        summary["time_ratio_p90"] = quantile_interval(won, 0.9)
    if optimal_times is not None and lower_bounds is not None:
        if len(lower_bounds) != n:
            raise ValueError(f"lower_bounds has {len(lower_bounds)} entries for {n} episodes")
        over_lower = [
            r.time / low
            for r, t, low in zip(results, optimal_times, lower_bounds, strict=True)
            if r.outcome == "success" and math.isfinite(t) and low > 0
        ]
        summary["time_over_lower_bound_median"] = quantile_interval(over_lower, 0.5)
        summary["time_over_lower_bound_p90"] = quantile_interval(over_lower, 0.9)
    return summary


def results_as_dicts(results: Sequence[EpisodeResult]) -> list[dict[str, Any]]:
    """Plain dicts, for CSV and JSON."""
    return [asdict(r) for r in results]
