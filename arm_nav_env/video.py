"""Writing frames to mp4 (moviepy 2, the same writer as Gymnasium's RecordVideo)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from gymnasium.error import DependencyNotInstalled

from arm_nav_env.files import write_atomically


def write_video(path: str | Path, frames: Sequence[np.ndarray], fps: int, force: bool = False) -> Path:
    """Encode ``frames`` (``(H, W, 3)`` uint8) as an H.264 mp4 at ``fps``, atomically."""
    try:
        from moviepy import ImageSequenceClip
    except ImportError as error:
        raise DependencyNotInstalled(
            'moviepy is not installed; run `pip install "arm-nav-env[video]"`'
        ) from error
    if not frames:
        raise ValueError("no frames to write")

    def encode(tmp: Path) -> None:
        clip = ImageSequenceClip([np.asarray(frame) for frame in frames], fps=fps)
        clip.write_videofile(str(tmp), codec="libx264", audio=False, logger=None)
        clip.close()

    return write_atomically(path, encode, force)


def side_by_side(left: Sequence[np.ndarray], right: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Frames of two episodes next to each other; the shorter holds its last frame."""
    length = max(len(left), len(right))
    pad = lambda frames: list(frames) + [frames[-1]] * (length - len(frames))  # noqa: E731
    return [np.concatenate([a, b], axis=1) for a, b in zip(pad(left), pad(right), strict=True)]
