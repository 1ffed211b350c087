"""Writing frames to mp4: H.264 by the ffmpeg that imageio-ffmpeg ships (the encoder behind moviepy 2, which
Gymnasium's RecordVideo uses)."""

from __future__ import annotations

import itertools
import subprocess
from collections.abc import Iterable
from pathlib import Path

import numpy as np
from gymnasium.error import DependencyNotInstalled

from arm_nav_harness.outputs import write_atomically

CONSTANT_RATE_FACTOR = 25
"""x264's quality (lower is better, 0–51): imageio-ffmpeg's default, which these videos were first written at."""

ENCODER_PRESET = "veryfast"
"""x264's speed preset: on these flat-coloured frames about a quarter less encoding time than its default
(``medium``), and files about a tenth smaller."""


def write_video(path: str | Path, frames: Iterable[np.ndarray], fps: int, force: bool = False) -> Path:
    """Encode ``frames`` (``(H, W, 3)`` uint8, even sizes) as an H.264 mp4 at ``fps``, atomically.

    Written frame by frame to ffmpeg's standard input, so the file holds exactly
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
    shape = np.shape(first)
    if len(shape) != 3 or shape[2] != 3:
        raise ValueError(f"frames[0] has shape {shape}; frames must be (height, width, 3) RGB")
    height, width = shape[:2]
    if height % 2 or width % 2:
        raise ValueError(
            f"frames are {width}×{height} pixels; H.264 in yuv420p needs an even width and height"
        )

    def encode(tmp: Path) -> None:
        command = [
            imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-f", "rawvideo", "-vcodec", "rawvideo",
            "-s", f"{width}x{height}", "-pix_fmt", "rgb24", "-r", str(fps), "-i", "-", "-an",
            "-vcodec", "libx264", "-pix_fmt", "yuv420p", "-crf", str(CONSTANT_RATE_FACTOR),
            "-v", "warning", "-preset", ENCODER_PRESET, str(tmp),
        ]  # fmt: skip
        # Not imageio-ffmpeg's write_frames: its preexec_fn runs Python in the forked child, which can deadlock
        # a program with other threads (ours encodes beside the episodes) and hang the run for good. Popen sets
        # up start_new_session (so a Ctrl-C reaches only us, and we stop the encoder) without running Python.
        encoder = subprocess.Popen(
            command, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, start_new_session=True
        )
        try:
            for index, frame in enumerate(itertools.chain([first], frames)):
                pixels = np.ascontiguousarray(frame)
                if pixels.dtype != np.uint8 or pixels.shape != (height, width, 3):
                    raise ValueError(
                        f"frames[{index}] is {pixels.dtype} of shape {pixels.shape}; every frame must be "
                        f"uint8 of shape ({height}, {width}, 3), as the first is"
                    )
                try:
                    encoder.stdin.write(pixels.data)
                except BrokenPipeError:
                    break  # the encoder has stopped: its exit status says why
            encoder.stdin.close()
            status = encoder.wait()
            if status != 0:
                raise RuntimeError(
                    f"ffmpeg exited with status {status} while writing {path} (see its output above)"
                )
        finally:
            if encoder.poll() is None:  # an error or an interrupt: nothing of this file is kept
                encoder.kill()
                encoder.wait()

    return write_atomically(path, encode, force)
