"""Rendering: frames show what the world-to-screen mapping says, videos decode, rollout writes files."""

import os
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from extras import needs

needs("render")
import pygame

import arm_nav_env  # noqa: F401
from arm_nav_env import TwoLinkArmObstaclesEnv
from arm_nav_env.kinematics import elbow_position


def colour_distance(pixel, colour):
    return float(np.abs(np.asarray(pixel, dtype=int) - np.asarray(colour)).max())


def test_frame_shows_obstacle_target_and_arm_where_the_mapping_puts_them():
    from arm_nav_env import rendering

    env = TwoLinkArmObstaclesEnv(scenario="paper-ex1", render_mode="rgb_array")
    assert env._renderer is None  # nothing pygame before the first render
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (600, 600, 3) and frame.dtype == np.uint8
    to_screen = env._renderer.to_screen
    column, row = to_screen(6.0, 4.0)  # obstacle centre
    assert colour_distance(frame[row, column], rendering.OBSTACLE) <= 2
    column, row = to_screen(5.0, 8.0)  # target centre
    assert colour_distance(frame[row, column], rendering.TARGET) <= 2
    theta1, _ = env.joint_angles
    elbow = elbow_position(theta1, 6.0)
    column, row = to_screen(elbow[0] / 2, elbow[1] / 2)  # middle of link 1
    assert colour_distance(frame[row, column], rendering.LINK1) <= 2
    x, y = env.end_effector
    column, row = to_screen((elbow[0] + x) / 2, (elbow[1] + y) / 2)  # middle of link 2
    assert colour_distance(frame[row, column], rendering.LINK2) <= 2
    column, row = to_screen(-11.0, -11.0)  # outside the reachable disk: background
    assert colour_distance(frame[row, column], rendering.BACKGROUND) <= 2
    # y points up: the target (y = 8) is drawn above the start (y = −5).
    assert to_screen(5.0, 8.0)[1] < to_screen(8.0, -5.0)[1]
    env.close()


def test_record_video_writes_an_mp4_with_one_frame_per_step(tmp_path):
    needs("video")
    import imageio.v3 as imageio

    needs("video")
    env = gym.make("TwoLinkArmObstacles-v0", scenario="paper-ex1", render_mode="rgb_array")
    env = gym.wrappers.RecordVideo(
        env, str(tmp_path / "videos"), episode_trigger=lambda _: True, disable_logger=True
    )
    env.reset(seed=0)
    steps = 0
    direction = np.array([6.0 - 8.0, 4.0 + 5.0]) / np.hypot(2.0, 9.0)
    while True:
        _, _, terminated, truncated, _ = env.step(direction.astype(np.float32))
        steps += 1
        if terminated or truncated:
            break
    env.close()
    videos = sorted((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1
    frames = imageio.imread(videos[0], plugin="pyav") if _has_pyav() else _ffmpeg_frames(videos[0])
    # RecordVideo records the reset frame and one per step; moviepy's ImageSequenceClip
    # samples frames by time and can drop the last one (our write_video does not).
    assert steps <= len(frames) <= steps + 1


def test_write_video_keeps_every_frame(tmp_path):
    needs("video")
    from arm_nav_harness.video import write_video

    frames = [np.full((64, 96, 3), 3 * i, dtype=np.uint8) for i in range(37)]
    path = write_video(tmp_path / "clip.mp4", frames, fps=10)
    decoded = _ffmpeg_frames(path)
    assert len(decoded) == 37
    assert decoded[-1].mean() == pytest.approx(3 * 36, abs=3)


def _encoders_writing_into(folder):
    """The processes whose command line names a file in ``folder`` (an ffmpeg left running); the writer
    names files by their resolved path (a temporary folder may sit behind a symlink)."""
    if not Path("/proc/self/cmdline").exists():
        pytest.skip("needs /proc to list processes")
    found, named = [], str(Path(folder).resolve()).encode()
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            if named in cmdline.read_bytes():
                found.append(cmdline.parent.name)
        except OSError:
            pass  # it ended while we looked
    return found


@pytest.mark.parametrize(
    "bad, message",
    [
        (
            np.zeros((64, 94, 3), np.uint8),
            r"frames\[5\] is uint8 of shape \(64, 94, 3\); every frame must be",
        ),
        (np.zeros((64, 96, 3), np.float32), r"frames\[5\] is float32 of shape \(64, 96, 3\)"),
    ],
)
def test_write_video_refuses_a_frame_unlike_the_first_and_leaves_no_file_and_no_encoder(
    tmp_path, bad, message
):
    needs("video")
    from arm_nav_harness.video import write_video

    frames = [np.zeros((64, 96, 3), np.uint8)] * 5 + [bad]
    with pytest.raises(ValueError, match=message):
        write_video(tmp_path / "clip.mp4", frames, fps=10)
    assert list(tmp_path.iterdir()) == [] and _encoders_writing_into(tmp_path) == []


@pytest.mark.parametrize(
    "first, message",
    [
        (np.zeros((63, 96, 3), np.uint8), "frames are 96×63 pixels; H.264 in yuv420p needs an even width"),
        (
            np.zeros((64, 96), np.uint8),
            r"frames\[0\] has shape \(64, 96\); frames must be \(height, width, 3\)",
        ),
    ],
)
def test_write_video_refuses_frames_h264_cannot_take_before_starting_ffmpeg(tmp_path, first, message):
    needs("video")
    from arm_nav_harness.video import write_video

    with pytest.raises(ValueError, match=message):
        write_video(tmp_path / "clip.mp4", [first], fps=10)
    assert list(tmp_path.iterdir()) == []


def test_write_video_stops_its_encoder_when_the_frames_fail(tmp_path):
    needs("video")
    from arm_nav_harness.video import write_video

    def frames():
        for i in range(12):
            yield np.full((64, 96, 3), i, np.uint8)
        raise ConnectionError("the camera went away")

    with pytest.raises(ConnectionError, match="the camera went away"):
        write_video(tmp_path / "clip.mp4", frames(), fps=10)
    assert list(tmp_path.iterdir()) == [] and _encoders_writing_into(tmp_path) == []


def test_write_video_runs_ffmpeg_in_a_session_of_its_own(tmp_path):
    """A Ctrl-C at the terminal reaches the program, which stops the encoder; ffmpeg must not get it too
    (it would end the file early). The session is made without running Python in the forked child."""
    needs("video")
    from arm_nav_harness.video import write_video

    sessions, encoder_pid = [], []

    def frames():
        yield np.zeros((64, 96, 3), np.uint8)
        # A process spawned by vfork shows its command line a moment after its parent runs on.
        deadline = time.monotonic() + 10
        while not (encoders := _encoders_writing_into(tmp_path)) and time.monotonic() < deadline:
            time.sleep(0.01)
        (pid,) = encoders
        encoder_pid.append(int(pid))
        sessions.append(os.getsid(int(pid)))
        yield np.zeros((64, 96, 3), np.uint8)

    write_video(tmp_path / "clip.mp4", frames(), fps=10)
    assert sessions and sessions[0] != os.getsid(0)
    assert sessions[0] == encoder_pid[0]  # ffmpeg leads a session of its own
    assert len(_ffmpeg_frames(tmp_path / "clip.mp4")) == 2


def _has_pyav():
    try:
        import av  # noqa: F401
    except ImportError:
        return False
    return True


def _ffmpeg_frames(path):
    import imageio.v2 as imageio_v2

    with imageio_v2.get_reader(path, format="ffmpeg") as reader:
        return [frame for frame in reader]


def test_missing_pygame_gives_the_install_hint():
    code = (
        "import sys; sys.modules['pygame'] = None\n"
        "from arm_nav_env import TwoLinkArmObstaclesEnv\n"
        "env = TwoLinkArmObstaclesEnv(render_mode='rgb_array'); env.reset(seed=0)\n"
        "try:\n    env.render()\nexcept Exception as e:\n    print(type(e).__name__, e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.startswith("DependencyNotInstalled") and "arm-nav-env[render]" in out


def test_rollout_command_writes_files_and_refuses_to_overwrite(tmp_path):
    from arm_nav_app.cli import main

    video, plot = tmp_path / "out.mp4", tmp_path / "out.png"
    args = [
        "rollout",
        "--policy",
        "lyapunov",
        "--scenario",
        "paper-sim1",
        "--seed",
        "0",
        "--video",
        str(video),
        "--plot",
        str(plot),
    ]
    main(args)
    assert video.stat().st_size > 10_000 and plot.stat().st_size > 10_000
    before = video.stat().st_mtime_ns
    with pytest.raises(SystemExit, match="already exists"):
        main(args)
    assert video.stat().st_mtime_ns == before
    main([*args, "--force"])
    assert video.stat().st_mtime_ns != before
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind


def test_rollout_takes_a_saved_model(tmp_path, capsys):
    needs("train")
    from arm_nav_app.cli import main
    from arm_nav_app.policies import shipped_model

    main(
        [
            "rollout",
            "--policy",
            str(shipped_model()),
            "--scenario",
            "paper-sim1",
            "--plot",
            str(tmp_path / "ppo.png"),
        ]
    )
    printed = capsys.readouterr().out
    assert printed.startswith("ppo on paper-sim1 (seed 0): success")
    assert (tmp_path / "ppo.png").stat().st_size > 10_000
    with pytest.raises(SystemExit, match="not 'lyapunov'"):
        main(["rollout", "--policy", str(tmp_path / "missing.zip")])


def test_human_mode_draws_to_a_window_and_returns_none():
    env = TwoLinkArmObstaclesEnv(scenario="paper-ex1", render_mode="human", dt=0.5)
    assert env.metadata["render_fps"] == 2
    env.reset(seed=0)  # human mode renders on reset and step
    assert env.render() is None
    assert pygame.display.get_surface() is not None
    env.close()


def test_vector_human_mode_shows_env_0_in_a_window_and_returns_none():
    from arm_nav_env import TwoLinkArmObstaclesVectorEnv

    vector = TwoLinkArmObstaclesVectorEnv(num_envs=3, scenario="paper-ex1", render_mode="human")
    vector.reset(seed=0)
    vector.step(np.zeros((3, 2)))
    assert vector.render() is None
    assert pygame.display.get_surface() is not None
    vector.close()


def test_pygame_is_pygame_ce_alone_and_gymnasiums_renderers_share_it():
    from importlib.metadata import PackageNotFoundError, distribution, distributions

    owners = sorted(
        d.metadata["Name"]
        for d in distributions()
        if any(str(f) == "pygame/__init__.py" for f in d.files or ())
    )
    assert owners == ["pygame-ce"]  # one distribution owns the pygame/ folder: Gymnasium's extras' choice
    with pytest.raises(PackageNotFoundError):
        distribution("pygame")
    ours = TwoLinkArmObstaclesEnv(scenario="paper-ex1", render_mode="rgb_array")
    ours.reset(seed=0)
    theirs = gym.make("CartPole-v1", render_mode="rgb_array")
    theirs.reset(seed=0)
    assert ours.render().shape == (600, 600, 3) and theirs.render().shape == (400, 600, 3)
    ours.close()
    theirs.close()


def test_human_mode_on_a_headless_machine_draws_offscreen_silently_and_without_waiting():
    # SDL alone would probe Wayland first and print "error: XDG_RUNTIME_DIR is invalid" on stderr, then
    # tick at 1/dt fps for nobody. The script counts the clock's ticks instead of timing them.
    script = (
        "import gymnasium as gym, arm_nav_env, pygame\n"
        "ticks = []\n"
        "class Clock:\n"
        "    def tick(self, fps): ticks.append(fps)\n"
        "pygame.time.Clock = Clock\n"
        "env = gym.make('TwoLinkArmObstacles-v0', scenario='paper-ex1', render_mode='human')\n"
        "env.reset(seed=0)\n"
        "for _ in range(20): env.step([0.0, 0.0])\n"
        "print(pygame.display.get_driver(), len(ticks))\n"
    )
    bare = {
        k: v
        for k, v in os.environ.items()
        if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER", "XDG_RUNTIME_DIR")
    }
    result = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, env=bare, timeout=300
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["offscreen", "0"]
    assert "XDG_RUNTIME_DIR" not in result.stderr and result.stderr == "", result.stderr


def test_a_renderer_reused_across_scenarios_draws_each_ones_obstacles():
    # The still layer (workspace, obstacles, target, start) is drawn once per scenario: an env reset into
    # another scenario must show that one's, exactly as a fresh env does, and come back to the first.
    from arm_nav_env import PRESETS

    env = gym.make("TwoLinkArmObstacles-v0", render_mode="rgb_array")
    frames = {}
    for name in ("paper-ex1", "paper-ex2", "paper-ex1"):
        env.reset(seed=0, options={"scenario": PRESETS[name]})
        frame = env.render()
        fresh = gym.make("TwoLinkArmObstacles-v0", render_mode="rgb_array", scenario=PRESETS[name])
        fresh.reset(seed=0)
        np.testing.assert_array_equal(frame, fresh.render())
        assert frame.flags.writeable and frame.shape == (600, 600, 3)
        frames.setdefault(name, frame)
    assert not np.array_equal(frames["paper-ex1"], frames["paper-ex2"])
