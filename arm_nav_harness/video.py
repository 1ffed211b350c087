"""Writing frames to mp4 (moviepy 2, the same writer as Gymnasium's RecordVideo)."""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from pathlib import Path

import numpy as np
from gymnasium.error import DependencyNotInstalled

from arm_nav_harness.outputs import write_atomically

ENCODER_PRESET = "veryfast"
"""x264's speed preset: on these flat-coloured frames about a quarter less encoding time than its default
(``medium``), and files about a tenth smaller."""


def write_video(path: str | Path, frames: Iterable[np.ndarray], fps: int, force: bool = False) -> Path:
    """Encode ``frames`` (``(H, W, 3)`` uint8, even sizes) as an H.264 mp4 at ``fps``, atomically.

    Written frame by frame with imageio-ffmpeg, so the file holds exactly
    ``len(frames)`` frames (moviepy's time-based ImageSequenceClip may drop the last). ``frames`` may be
    a generator: each is read once, as it is encoded, so a long video is never held in memory whole.
    """
    try:
        import imageio_ffmpeg
    except ImportError as error:
        raise DependencyNotInstalled(
            'imageio-ffmpeg is not installed; run `pip install "arm-nav-env[video]"`'
        ) from error
    frames = iter(frames)
    first = next(frames, None)
    if first is None:
        raise ValueError("no frames to write")
    height, width = np.asarray(first).shape[:2]

    def encode(tmp: Path) -> None:
        writer = imageio_ffmpeg.write_frames(
            str(tmp), (width, height), fps=fps, codec="libx264", pix_fmt_out="yuv420p", macro_block_size=1,
            output_params=["-preset", ENCODER_PRESET],
        )  # fmt: skip
        writer.send(None)
        for frame in itertools.chain([first], frames):
            writer.send(np.ascontiguousarray(frame, dtype=np.uint8))
        writer.close()

    return write_atomically(path, encode, force)
