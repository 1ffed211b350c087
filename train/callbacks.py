"""The evaluation callback of training (PPO, SAC + HER): the deterministic policy on a fixed seeded scenario set."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecNormalize

from arm_nav_harness.evaluation import OUTCOMES, run_episodes, summarize
from arm_nav_harness.outputs import write_atomically
from arm_nav_train.policy import GoalPolicy, NormalizedPolicy

BEST_MODEL_FILE = "best/model.zip"
BEST_NORMALIZATION_FILE = "best/vecnormalize.pkl"


class SuccessRateCallback(BaseCallback):
    """Evaluate every ``eval_freq`` timesteps (and before training, with ``at_start``): log the outcome rates,
    append them to ``evaluations.csv`` and keep the best model (success, then fewer collisions) in ``best/``."""

    def __init__(
        self,
        env: Any,
        scenarios: list[Any],
        env_kwargs: dict[str, Any],
        eval_freq: int,
        out: Path,
        start: int,
        at_start: bool = False,
    ) -> None:
        super().__init__()
        self.at_start = at_start
        self.env, self.scenarios, self.env_kwargs, self.eval_freq, self.out = (
            env,
            scenarios,
            env_kwargs,
            eval_freq,
            out,
        )
        self.next_eval = (start // eval_freq + 1) * eval_freq if eval_freq else None
        self.best: tuple[float, float] | None = previous_best(out / "evaluations.csv")
        self.evaluations = 0

    def _on_training_start(self) -> None:
        if self.at_start and self.num_timesteps == 0:  # the untrained model: a curve's first point
            self.evaluate()
            self.model.logger.dump(0)

    def _on_step(self) -> bool:
        if self.next_eval is not None and self.num_timesteps >= self.next_eval:
            self.next_eval += self.eval_freq
            self.evaluate()
        return True

    def frozen_policy(self) -> NormalizedPolicy | GoalPolicy:
        """The model as it is now, with the normalisation statistics as they are now (a goal-env model's
        Dict statistics by key)."""
        env = self.env
        stats = env.obs_rms if isinstance(env, VecNormalize) and env.norm_obs else None
        kind = GoalPolicy if isinstance(self.model.observation_space, spaces.Dict) else NormalizedPolicy
        return kind(self.model, stats, getattr(env, "clip_obs", 10.0), getattr(env, "epsilon", 1e-8))

    def evaluate(self) -> None:
        """One evaluation: log, append a row to ``evaluations.csv``, keep the model if it is the best yet."""
        summary = summarize(run_episodes(self.frozen_policy(), self.scenarios, env_kwargs=self.env_kwargs))
        row: dict[str, float] = {"timesteps": self.num_timesteps}
        for name in OUTCOMES:
            row[f"{name}_rate"] = summary[f"{name}_rate"]["value"]
            self.logger.record(f"eval/{name}_rate", row[f"{name}_rate"])
        row["time_to_target"] = summary["time_to_target"]["value"]
        self.logger.record("eval/time_to_target", row["time_to_target"])
        row["mean_reward"] = summary["episode_return"]["value"]
        self.logger.record("eval/mean_reward", row["mean_reward"])  # as SB3's EvalCallback names it
        self.evaluations += 1
        score = (row["success_rate"], -row["collision_rate"])
        if self.best is None or score > self.best:
            self.best = score
            self._save_best()
        _append_row(self.out / "evaluations.csv", row)

    def _save_best(self) -> None:
        write_atomically(self.out / BEST_MODEL_FILE, lambda tmp: self.model.save(tmp), force=True)
        if isinstance(self.env, VecNormalize):
            env = self.env
            write_atomically(self.out / BEST_NORMALIZATION_FILE, lambda tmp: env.save(str(tmp)), force=True)


def previous_best(path: Path) -> tuple[float, float] | None:
    """The best (success rate, −collision rate) in an earlier run's ``evaluations.csv``, if resuming into it."""
    if not path.exists():
        return None
    with path.open(newline="", encoding="utf-8") as handle:
        scores = [
            (float(row["success_rate"]), -float(row["collision_rate"])) for row in csv.DictReader(handle)
        ]
    return max(scores, default=None)


def _append_row(path: Path, row: dict[str, float]) -> None:
    new = not path.exists()
    with path.open("a", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(row))
        if new:
            writer.writeheader()
        writer.writerow(row)
