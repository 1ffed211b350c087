"""Reproduce the paper's Simulation 1, Example 1 and Example 2 with the Lyapunov controller.

Each scenario runs two ways: the continuous-time closed loop of system (1)
(scipy ``solve_ivp``, tight tolerances) and the env at its default ``dt`` with
:class:`LyapunovPolicy`. Prints one Markdown table and writes one figure per
scenario, like the paper's Figs. 2–4::

    python -m arm_nav_baselines.reproduce --out docs/reproduction
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike

import arm_nav_env  # noqa: F401  (registers the env)
from arm_nav_baselines.lyapunov import LyapunovPolicy, Variant, lyapunov_velocity
from arm_nav_env.core import EnvParams
from arm_nav_env.geometry import link_clearances, singularity_distance
from arm_nav_env.kinematics import (
    elbow_position,
    forward_kinematics,
    inverse_kinematics,
    joint_rates_as_printed,
)
from arm_nav_env.scenario import PRESETS, Scenario
from arm_nav_harness.outputs import output_folder, write_text

PAPER_CASES = {
    "paper-sim1": "Simulation 1 (Fig. 2)",
    "paper-ex1": "Example 1 (Fig. 3)",
    "paper-ex2": "Example 2 (Fig. 4)",
}


@dataclass
class Run:
    """One closed-loop run and its measurements."""

    scenario: str
    mode: str
    outcome: str
    time: float
    path_length: float
    min_clearance: float
    min_r0: float
    max_lyapunov_rate: float
    theta1: np.ndarray
    theta2: np.ndarray
    lyapunov: np.ndarray

    def row(self) -> str:
        reached = f"{self.time:.2f}" if self.outcome == "success" else "—"
        clearance = "—" if math.isinf(self.min_clearance) else f"{self.min_clearance:.3f}"
        return (
            f"| {self.scenario} | {self.mode} | {self.outcome} | {reached} | {self.path_length:.2f} | "
            f"{clearance} | {self.min_r0:.3f} | {self.max_lyapunov_rate:.3g} |"
        )


TABLE_HEADER = (
    "| scenario | run | outcome | time to target (s) | path length (m) | smallest clearance (m) | "
    "smallest R0 (m) | largest dL/dt (m²/s) |\n|---|---|---|---|---|---|---|---|"
)


def _obstacle_arrays(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    if not scenario.obstacles:
        return np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1)  # one empty slot
    ox, oy, r = np.asarray(scenario.obstacles, dtype=np.float64).T
    return ox, oy, r, np.ones_like(ox)


class _ClosedLoop:
    """System (1) as printed under the paper's controller, for one scenario: the right-hand side, the
    clearance and the three terminal events of the integration."""

    def __init__(
        self, scenario: Scenario, model: EnvParams, *, d_max: float, v0: float, variant: Variant
    ) -> None:
        self.scenario, self.model, self.d_max, self.v0, self.variant = scenario, model, d_max, v0, variant
        self.ox, self.oy, self.r, self.present = _obstacle_arrays(scenario)
        self.start_distance = math.dist(scenario.start, scenario.target)

    def control(self, theta1: ArrayLike, theta2: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """The law's ``(u1, u2)`` at the joint angles (broadcasts)."""
        p1, p2 = self.scenario.target
        return lyapunov_velocity(
            theta1, theta2, p1, p2, self.start_distance, self.ox, self.oy, self.r, self.present,
            l1=self.model.l1, l2=self.model.l2, v0=self.v0, d_max=self.d_max, variant=self.variant,
        )  # fmt: skip

    def rhs(self, _t: float, state: np.ndarray) -> tuple[float, float]:
        """``θ̇`` of system (1) as printed."""
        u1, u2 = self.control(state[0], state[1])
        return joint_rates_as_printed(state[0], state[1], u1, u2, self.model.l1, self.model.l2)

    def clearance(self, theta1: ArrayLike, theta2: ArrayLike) -> np.ndarray:
        """The smallest clearance of both links to every present obstacle (broadcasts)."""
        l1, l2 = self.model.l1, self.model.l2
        x, y = forward_kinematics(theta1, theta2, l1, l2)
        ex, ey = elbow_position(theta1, l1)
        link1, link2 = link_clearances(
            *(np.asarray(v)[..., None] for v in (ex, ey, x, y)), self.ox, self.oy, self.r
        )
        return np.where(self.present > 0, np.minimum(link1, link2), np.inf).min(axis=-1)

    def events(self) -> tuple[Any, Any, Any]:
        """Terminal events, falling through zero: reached the target, collided, singular."""
        l1, l2 = self.model.l1, self.model.l2
        (p1, p2), radius = self.scenario.target, self.scenario.target_radius

        def reached(_t: float, s: np.ndarray) -> float:
            x, y = forward_kinematics(s[0], s[1], l1, l2)
            return math.hypot(p1 - x, p2 - y) - radius

        def collided(_t: float, s: np.ndarray) -> float:
            value = float(self.clearance(s[0], s[1]))
            return value if math.isfinite(value) else 1.0

        def singular(_t: float, s: np.ndarray) -> float:
            return float(singularity_distance(s[1], l2)) - self.model.singularity_margin

        for event in (reached, collided, singular):
            event.terminal = True  # type: ignore[attr-defined]
            event.direction = -1  # type: ignore[attr-defined]
        return reached, collided, singular


def simulate_continuous(
    scenario: Scenario,
    model: EnvParams,
    *,
    d_max: float,
    v0: float,
    variant: Variant = "corrected",
    t_max: float = 300.0,
    sample_dt: float = 0.01,
) -> Run:
    """Integrate system (1) as printed under the controller until target, collision or singularity."""
    from scipy.integrate import solve_ivp  # scipy is optional: reproduce() names its extra first

    l1, l2 = model.l1, model.l2
    system = _ClosedLoop(scenario, model, d_max=d_max, v0=v0, variant=variant)
    theta0 = inverse_kinematics(*scenario.start, l1, l2)
    solution = solve_ivp(
        system.rhs, (0.0, t_max), list(theta0), method="RK45", rtol=1e-9, atol=1e-11, events=system.events(),
        dense_output=True,
    )  # fmt: skip
    outcome = "timeout"
    for name, times in zip(("success", "collision", "singularity"), solution.t_events, strict=True):
        if len(times):
            outcome = name
    t_end = float(solution.t[-1])
    times = np.append(np.arange(0.0, t_end, sample_dt), t_end)
    theta1, theta2 = solution.sol(times)
    x, y = forward_kinematics(theta1, theta2, l1, l2)
    u1, u2 = system.control(theta1, theta2)
    p1, p2 = scenario.target
    lyapunov = 0.5 * ((p1 - x) ** 2 + (p2 - y) ** 2)
    lyapunov_rate = -((p1 - x) * u1 + (p2 - y) * u2)  # dL/dt = −(p − P)·u, exactly
    return Run(
        scenario="",
        mode=f"continuous, {variant}",
        outcome=outcome,
        time=t_end,
        path_length=float(np.sum(np.hypot(np.diff(x), np.diff(y)))),
        min_clearance=float(np.min(system.clearance(theta1, theta2))),
        min_r0=float(np.min(singularity_distance(theta2, l2))),
        max_lyapunov_rate=float(np.max(lyapunov_rate)),
        theta1=theta1,
        theta2=theta2,
        lyapunov=lyapunov,
    )


def simulate_env(scenario: str, variant: Variant = "corrected", **env_kwargs: object) -> Run:
    """One episode of the env with the Lyapunov policy."""
    env = gym.make("TwoLinkArmObstacles-v0", scenario=scenario, **env_kwargs)
    policy = LyapunovPolicy.from_env(env, variant=variant)
    obs, info = env.reset(seed=0)
    base = env.unwrapped
    angles, infos = [base.joint_angles], [info]
    while True:
        obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
        angles.append(base.joint_angles)
        infos.append(info)
        if terminated or truncated:
            break
    theta1, theta2 = np.array(angles).T
    lyapunov = np.array([i["lyapunov"] for i in infos])
    step_times = np.diff([i["time"] for i in infos])
    return Run(
        scenario=scenario,
        mode=f"env dt={base.params.dt:g} s, {variant}",
        outcome=info.get("termination_reason", "timeout"),
        time=info["time"],
        path_length=info["episode_path_length"],
        min_clearance=info["episode_min_clearance"],
        min_r0=min(i["singularity_distance"] for i in infos),
        max_lyapunov_rate=float(np.max(np.diff(lyapunov) / np.maximum(step_times, 1e-12))),
        theta1=theta1,
        theta2=theta2,
        lyapunov=lyapunov,
    )


def reproduce(
    out: Path | None, force: bool = False, variants: tuple[Variant, ...] = ("corrected", "as-printed")
) -> list[Run]:
    """Run every paper case; write the table and figures into ``out`` if given."""

    from arm_nav_env.extras import require

    require("dev", "arm-nav reproduce (its reference integration)", only="scipy")
    model, d_max = EnvParams(), LyapunovPolicy().d_max
    if out is None:
        return _run_cases(None, model, d_max, variants)
    require("plot", "arm-nav reproduce without --no-files (its figures)")
    with output_folder(out, force) as building:  # the folder is replaced only when complete
        return _run_cases(building, model, d_max, variants)


def _run_cases(out: Path | None, model: EnvParams, d_max: float, variants: tuple[Variant, ...]) -> list[Run]:
    runs: list[Run] = []
    for name, caption in PAPER_CASES.items():
        scenario = PRESETS[name]
        case_runs = []
        for variant in variants:
            continuous = simulate_continuous(scenario, model, d_max=d_max, v0=model.v_max, variant=variant)
            continuous.scenario = name
            case_runs += [continuous, simulate_env(name, variant=variant)]
        runs += case_runs
        if out is not None:
            from arm_nav_harness.plotting import save_figure, trajectory_figure

            paths = [(run.mode, run.theta1, run.theta2) for run in case_runs]
            fig = trajectory_figure(
                scenario, paths, l1=model.l1, l2=model.l2, d_max=d_max, title=f"{caption}: {name}"
            )
            save_figure(fig, out / f"{name}.png", force=True)
    table = "\n".join([TABLE_HEADER, *(run.row() for run in runs)])
    if out is not None:
        write_text(out / "table.md", table + "\n", force=True)
    print(table)
    return runs


def main(argv: list[str] | None = None, prog: str = "python -m arm_nav_baselines.reproduce") -> None:
    """Command-line entry point (``arm-nav reproduce`` passes its own ``prog``)."""
    from arm_nav_harness.outputs import OutputBusyError, OutputExistsError

    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--out", type=Path, default=Path("reproduction"), help="output folder for figures and table"
    )
    parser.add_argument("--force", action="store_true", help="reuse a non-empty output folder")
    parser.add_argument("--no-files", action="store_true", help="only print the table")
    args = parser.parse_args(argv)
    try:
        reproduce(None if args.no_files else args.out, force=args.force)
    except (OutputExistsError, OutputBusyError, ValueError) as error:  # ours name the path and the rule
        parser.error(str(error))


if __name__ == "__main__":
    main()
