"""Policies for ``TwoLinkArmObstacles-v0`` with Stable-Baselines3's ``predict`` interface.

``LyapunovPolicy`` (the paper's law), ``PlannerPolicy`` (the optimal planner, the
ceiling) and ``SafetyFilter`` (any policy made collision-free).
"""

from arm_nav_baselines.lyapunov import LyapunovPolicy, lyapunov_velocity
from arm_nav_baselines.planner import Plan, Planner, PlannerPolicy
from arm_nav_baselines.safety_filter import SafetyFilter

__all__ = ["LyapunovPolicy", "Plan", "Planner", "PlannerPolicy", "SafetyFilter", "lyapunov_velocity"]
