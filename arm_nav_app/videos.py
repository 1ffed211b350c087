"""Side-by-side videos of two policies on the same scenarios."""

from __future__ import annotations

import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from arm_nav_app.episodes import run_single_episode

STOP_WAIT_S = 30.0
"""How long an interrupted run waits for its video thread to stop (it stops at the next frame or episode)."""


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


class BackgroundVideos:
    """:func:`write_videos` in a thread of its own, beside the episodes.

    :meth:`result` waits for it and raises its error. :meth:`stop` cancels it and waits at most
    :data:`STOP_WAIT_S`: the thread is a daemon, so an interrupted run ends even if the thread cannot
    (a library's lock that the interrupt left held, say), and the process does not wait for it at exit.
    """

    def __init__(self, *args: Any) -> None:
        # What the thread imports is imported here first: an interrupt that lands in the main thread's import
        # of a module can leave that module's import lock held, and a thread importing it then waits forever.
        import imageio_ffmpeg  # noqa: F401
        import pygame  # noqa: F401

        import arm_nav_env.rendering  # noqa: F401
        import arm_nav_harness.video  # noqa: F401

        self.cancelled = threading.Event()
        # Waited on, not Thread.join alone: on Python 3.11 a join that a signal interrupts marks the thread stopped.
        self._done = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, args=args, name="arm-nav-videos", daemon=True)
        self._thread.start()

    def _run(self, *args: Any) -> None:
        try:
            write_videos(*args, cancelled=self.cancelled)
        except BaseException as error:  # handed to the caller by result()
            self._error = error
        finally:
            self._done.set()

    def result(self) -> None:
        """Wait for the videos; raise the thread's error, if any."""
        self._done.wait()
        self._finish()
        if self._error is not None:
            raise self._error

    def stop(self) -> bool:
        """Cancel the videos and wait for the thread to stop (at most :data:`STOP_WAIT_S`); whether it did."""
        self.cancelled.set()
        if not self._done.wait(STOP_WAIT_S):
            return False
        self._finish()
        return True

    def _finish(self) -> None:
        # Past its event the thread only unwinds; let it end before the caller does, for a daemon thread still
        # running when the interpreter finalizes can abort the process.
        self._thread.join(STOP_WAIT_S)


class VideosCancelled(Exception):
    """The videos were cancelled (see :func:`write_videos`)."""


def _stop_if(cancelled: threading.Event | None) -> None:
    if cancelled is not None and cancelled.is_set():
        raise VideosCancelled
