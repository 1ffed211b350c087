"""Side-by-side videos of two policies on the same scenarios."""

from __future__ import annotations

import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from arm_nav_app.episodes import run_single_episode


def write_videos(
    policies: dict[str, Any],
    scenarios: Sequence[Any],
    count: int,
    out: Path,
    sets: dict,
    set_name: str = "random",
    cancelled: threading.Event | None = None,
) -> None:
    """Side-by-side videos of the first two policies on paper-ex2 and the first ``count − 1`` of
    ``scenarios`` (from the set ``set_name``, which names the files). Once ``cancelled`` is set (by a
    caller whose run was interrupted) it stops at the next episode or frame, leaving no partial file."""
    import gymnasium as gym

    from arm_nav_harness.video import write_video

    names = list(policies)[:2]
    chosen = [
        ("paper-ex2", sets["paper-ex2"][0]),
        *((f"{set_name}-{i}", s) for i, s in enumerate(scenarios[: count - 1])),
    ]
    for label, scenario in chosen:
        clips = []
        for name in names:
            _stop_if(cancelled)
            env = gym.make(
                "TwoLinkArmObstacles-v0",
                scenario=scenario,
                render_mode="rgb_array",
                enforce_assumption_1=False,  # the comparison has validated its sets (unassumed lifts it)
            )
            episode = run_single_episode(env, policies[name], seed=0, record=True)
            clips.append((episode["frames"], f"{name}: {episode['outcome']}"))
            fps = env.unwrapped.metadata["render_fps"]
            env.close()
        write_video(out / f"{label}.mp4", _composed(clips, cancelled), fps=fps, force=True)


def _composed(clips: list[tuple[list[Any], str]], cancelled: threading.Event | None) -> Iterator[np.ndarray]:
    """The clips' frames next to each other, captioned, made as the encoder reads them; the shorter episode
    holds its last frame."""
    from arm_nav_env.rendering import caption_frame

    for i in range(max(len(frames) for frames, _ in clips)):
        _stop_if(cancelled)
        yield np.concatenate(
            [caption_frame(frames[min(i, len(frames) - 1)], text) for frames, text in clips], axis=1
        )


class VideosCancelled(Exception):
    """The videos were cancelled (see :func:`write_videos`)."""


def _stop_if(cancelled: threading.Event | None) -> None:
    if cancelled is not None and cancelled.is_set():
        raise VideosCancelled
