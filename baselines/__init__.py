"""Analytic policies for ``TwoLinkArmObstacles-v0`` with Stable-Baselines3's ``predict`` interface."""

from baselines.lyapunov import LyapunovPolicy, lyapunov_velocity

__all__ = ["LyapunovPolicy", "lyapunov_velocity"]
