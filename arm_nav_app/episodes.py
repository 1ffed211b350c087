"""One episode of a policy in a single env, with frames: what ``rollout`` and the videos show."""

from __future__ import annotations

from typing import Any


def run_single_episode(
    env: Any, policy: Any, seed: int, record: bool, options: dict | None = None
) -> dict[str, Any]:
    """Step ``env`` with ``policy`` to the end of one episode; frames if ``record``."""
    obs, info = env.reset(seed=seed, options=options)
    base = env.unwrapped
    frames = [env.render()] if record else []
    angles = [base.joint_angles]
    while True:
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        angles.append(base.joint_angles)
        if record:
            frames.append(env.render())
        if terminated or truncated:
            break
    return {
        "scenario": base.scenario,
        "outcome": info.get("termination_reason", "timeout"),
        "time": info["time"],
        "steps": info["episode_steps"],
        "path_length": info["episode_path_length"],
        "min_clearance": info["episode_min_clearance"],
        "angles": angles,
        "frames": frames,
    }
