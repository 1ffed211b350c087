"""Writing frames to mp4 (moviepy 2, the same writer as Gymnasium's RecordVideo)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from gymnasium.error import DependencyNotInstalled

from arm_nav_harness.outputs import write_atomically


def write_video(path: str | Path, frames: Sequence[np.ndarray], fps: int, force: bool = False) -> Path:
    """Encode ``frames`` (``(H, W, 3)`` uint8, even sizes) as an H.264 mp4 at ``fps``, atomically.

    Written frame by frame with imageio-ffmpeg, so the file holds exactly
    ``len(frames)`` frames (moviepy's time-based ImageSequenceClip may drop the last).
    """
    try:
        import imageio_ffmpeg
    except ImportError as error:
        raise DependencyNotInstalled(
            'imageio-ffmpeg is not installed; run `pip install "arm-nav-env[video]"`'
        ) from error
    if not frames:
        raise ValueError("no frames to write")
    height, width = np.asarray(frames[0]).shape[:2]

    def encode(tmp: Path) -> None:
        writer = imageio_ffmpeg.write_frames(
            str(tmp), (width, height), fps=fps, codec="libx264", pix_fmt_out="yuv420p", macro_block_size=1
        )
        writer.send(None)
        for frame in frames:
            writer.send(np.ascontiguousarray(frame, dtype=np.uint8))
        writer.close()

    return write_atomically(path, encode, force)


def side_by_side(left: Sequence[np.ndarray], right: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Frames of two episodes next to each other; the shorter holds its last frame."""
    length = max(len(left), len(right))

    def pad(frames: Sequence[np.ndarray]) -> list[np.ndarray]:
        return list(frames) + [frames[-1]] * (length - len(frames))

    return [np.concatenate([a, b], axis=1) for a, b in zip(pad(left), pad(right), strict=True)]
