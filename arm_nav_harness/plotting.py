"""Matplotlib figures of trajectories, like the paper's Figs. 2–4. Import lazily (needs the plot extra)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from arm_nav_env.kinematics import elbow_position, forward_kinematics
from arm_nav_env.scenario import Scenario

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle
except ImportError as error:  # pragma: no cover - only without matplotlib
    raise ImportError('matplotlib is not installed; run `pip install "arm-nav-env[plot]"`') from error


def draw_scenario(ax: Axes, scenario: Scenario, l1: float, l2: float, d_max: float | None) -> None:
    """Workspace edge, obstacles (with a controller's sensing band ``d_max`` if given), target disk, start."""
    reach = l1 + l2
    ax.add_patch(Circle((0, 0), reach, fill=False, ls="--", lw=0.8, color="0.6"))
    for ox, oy, r in scenario.obstacles:
        if d_max is not None:
            ax.add_patch(Circle((ox, oy), r + d_max, color="#f6d6ce", lw=0, zorder=1))
        ax.add_patch(Circle((ox, oy), r, facecolor="#d6584a", edgecolor="#a0342a", zorder=2))
    ax.add_patch(Circle(scenario.target, scenario.target_radius, color="#38a660", zorder=3))
    ax.plot(*scenario.start, marker="o", ms=5, color="#333", zorder=5)
    ax.annotate("start", scenario.start, textcoords="offset points", xytext=(6, 6), fontsize=8)
    ax.annotate("target", scenario.target, textcoords="offset points", xytext=(6, 6), fontsize=8)
    ax.set_xlim(-reach - 0.5, reach + 0.5)
    ax.set_ylim(-reach - 0.5, reach + 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("$z_1$ (m)")
    ax.set_ylabel("$z_2$ (m)")
    ax.grid(alpha=0.25)


def draw_arm_path(
    ax: Axes,
    theta1: np.ndarray,
    theta2: np.ndarray,
    l1: float,
    l2: float,
    *,
    label: str,
    color: str,
    snapshots: int = 6,
    linestyle: str = "-",
) -> None:
    """The end-effector's path and the arm drawn at ``snapshots`` evenly spaced instants."""
    x, y = forward_kinematics(theta1, theta2, l1, l2)
    ax.plot(x, y, color=color, lw=1.8, ls=linestyle, label=label, zorder=4)
    if snapshots <= 0:
        return
    for index in np.linspace(0, len(theta1) - 1, snapshots).round().astype(int):
        ex, ey = elbow_position(theta1[index], l1)
        ax.plot([0, ex, x[index]], [0, ey, y[index]], color=color, alpha=0.45, lw=2.2, zorder=3)
        ax.plot([0, ex], [0, ey], "o", color=color, ms=3, alpha=0.6, zorder=3)


def trajectory_figure(
    scenario: Scenario,
    paths: Sequence[tuple[str, np.ndarray, np.ndarray]],
    *,
    l1: float,
    l2: float,
    d_max: float | None,
    title: str,
    snapshots: int = 6,
) -> Figure:
    """A figure with the scenario and each ``(label, θ1(t), θ2(t))`` path; the first gets arm snapshots."""
    fig, ax = plt.subplots(figsize=(6.2, 6.2), dpi=110)
    draw_scenario(ax, scenario, l1, l2, d_max)
    colors = ["#3a78cc", "#e08a1e", "#7a4fb5", "#2b9c8f"]
    styles = ["-", "--", ":", "-."]
    for index, (label, theta1, theta2) in enumerate(paths):
        draw_arm_path(
            ax,
            theta1,
            theta2,
            l1,
            l2,
            label=label,
            color=colors[index % len(colors)],
            snapshots=snapshots if index == 0 else 0,
            linestyle=styles[index % len(styles)],
        )
    ax.set_title(title, fontsize=10)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return fig


def save_figure(fig: Figure, path: str | Path, force: bool = False) -> None:
    """Save atomically and close."""
    from arm_nav_harness.outputs import write_atomically

    write_atomically(path, lambda tmp: fig.savefig(tmp), force)
    plt.close(fig)
