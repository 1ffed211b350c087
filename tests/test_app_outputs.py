"""The app's output folders: built aside, replaced whole, never mixed, never written by two runs at once.

Subprocess runs of ``arm-nav`` (exit code, message, and the folder's files and
their bytes before and after), including SIGINT and SIGTERM in the middle of
a run and two runs on one ``--out`` at once.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from extras import needs

needs("plot")


def quick(videos: int = 0) -> list[str]:
    """A compare run of three random scenarios with the law, writing ``videos`` videos."""
    return [
        "--policy", "lyapunov", "--family", "random", "--episodes", "3", "--videos", str(videos),
        "--no-progress", "--batch-size", "8",
    ]  # fmt: skip


QUICK = quick()


FILE_QUICK = [arg for arg in QUICK if arg not in ("--family", "random")]
"""QUICK for runs on a scenario file: no family beside it."""


def arm_nav(*args: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "arm_nav_app.cli", *args],
        capture_output=True,
        text=True,
        timeout=600,
        **kwargs,
    )


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def strays(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


@pytest.fixture(scope="module")
def previous(tmp_path_factory) -> tuple[Path, dict[str, bytes]]:
    """A finished compare run with a stale extra file in it, as a user's earlier results."""
    out = tmp_path_factory.mktemp("runs") / "out"
    result = arm_nav("compare", "--out", str(out), *QUICK)
    assert result.returncode == 0, result.stderr
    (out / "random-1.mp4").write_bytes(b"a video of an older run")
    return out, snapshot(out)


def test_results_record_a_command_that_reruns(previous):
    out, _ = previous
    command = json.loads((out / "results.json").read_text())["meta"]["command"]
    assert command.startswith("arm-nav compare --out ") and command.endswith(" ".join(QUICK))


def test_an_existing_folder_is_refused_without_force_and_nothing_changes(previous):
    out, before = previous
    result = arm_nav("compare", "--out", str(out), *QUICK)
    assert result.returncode != 0 and "already exists and is not empty; pass --force" in result.stderr
    assert "Traceback" not in result.stderr
    assert snapshot(out) == before and strays(out.parent) == []


def test_force_replaces_the_whole_folder(tmp_path, previous):
    out = tmp_path / "out"
    out.mkdir()
    (out / "random-1.mp4").write_bytes(b"stale")
    (out / "notes.txt").write_text("stale")
    result = arm_nav("compare", "--out", str(out), "--force", *QUICK)
    assert result.returncode == 0, result.stderr
    assert sorted(snapshot(out)) == [
        "episodes.csv",
        "outcomes.png",
        "results.csv",
        "results.json",
        "table.md",
    ]
    assert strays(tmp_path) == []


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_run_interrupted_while_writing_leaves_the_previous_results_byte_identical(
    tmp_path, previous, signum
):
    needs("render")
    needs("video")
    out = tmp_path / "out"
    out.mkdir()
    _, before = previous
    for name, data in before.items():
        (out / name).write_bytes(data)
    # The tables are written first and the video last: interrupt between the two.
    run = quick(videos=1)
    process = subprocess.Popen(
        [sys.executable, "-m", "arm_nav_app.cli", "compare", "--out", str(out), "--force", *run],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 300
    while not list(tmp_path.glob(".out.building-*/results.json")):
        assert process.poll() is None and time.monotonic() < deadline, process.stderr.read()
        time.sleep(0.02)
    process.send_signal(signum)
    process.wait(timeout=120)
    assert process.returncode != 0
    assert snapshot(out) == before  # not one new table next to the old ones
    assert strays(tmp_path) == []  # no building folder, no lock, no hidden temporary files


def test_a_video_thread_that_honours_the_cancel_stops_and_its_error_reaches_the_caller(monkeypatch):
    needs("render")
    needs("video")
    from arm_nav_app import videos

    def cancellable(*args, cancelled):
        assert cancelled.wait(60)
        raise videos.VideosCancelled

    monkeypatch.setattr(videos, "write_videos", cancellable)
    background = videos.BackgroundVideos()
    assert background.stop() is True
    with pytest.raises(videos.VideosCancelled):
        background.result()


STUCK_VIDEO_THREAD = """
import threading, time
from arm_nav_app import videos
videos.STOP_WAIT_S = 0.5
videos.write_videos = lambda *args, cancelled: threading.Event().wait()  # deaf to the cancel: stuck
background = videos.BackgroundVideos()
started = time.monotonic()
print(background.stop(), time.monotonic() - started)
"""


def test_a_stuck_video_thread_is_waited_for_a_bounded_time_and_does_not_keep_the_process_alive():
    """An interrupt must end the run: a video thread stuck for good (an import lock the interrupt left held
    in the main thread, a stuck encoder) is given up on after STOP_WAIT_S, and the process still exits."""
    needs("render")
    needs("video")
    started = time.monotonic()
    result = subprocess.run(
        [sys.executable, "-c", STUCK_VIDEO_THREAD], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    stopped, waited = result.stdout.split()
    assert stopped == "False" and 0.45 <= float(waited) < 10
    assert time.monotonic() - started < 60


INTERRUPTED_WAIT = """
import signal, threading, time
from arm_nav_app import videos
videos.write_videos = lambda *args, cancelled: time.sleep(5)  # finishes its episode before it looks
background = videos.BackgroundVideos()
signal.signal(signal.SIGALRM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt))
signal.setitimer(signal.ITIMER_REAL, 0.3)
try:
    background.result()
except KeyboardInterrupt:
    started = time.monotonic()
    print(background.stop(), time.monotonic() - started)
"""


def test_a_wait_for_the_videos_cut_short_by_a_signal_still_waits_for_the_thread_to_finish():
    """On Python 3.11 a ``Thread.join`` that a signal interrupts marks the thread finished while it runs on:
    the run would then remove the folder under a thread still writing into it."""
    needs("render")
    needs("video")
    result = subprocess.run(
        [sys.executable, "-c", INTERRUPTED_WAIT], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    stopped, waited = result.stdout.split()
    assert stopped == "True" and float(waited) > 1.0


def test_an_interrupt_that_a_library_turns_into_its_own_error_still_exits_as_the_interrupt(tmp_path):
    """matplotlib, interrupted inside savefig, raised "Invalid affine transformation matrix": the run exited 1
    with that message instead of 143 (once in 200 interrupted runs)."""
    from arm_nav_harness.outputs import output_folder

    out, handler = tmp_path / "out", signal.getsignal(signal.SIGTERM)
    with pytest.raises(SystemExit) as exit_, output_folder(out, force=False) as building:
        (building / "results.json").write_text("{}")
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)  # the handler raises here
        except SystemExit:
            raise ValueError("Invalid affine transformation matrix") from None
    assert exit_.value.code == 128 + signal.SIGTERM
    assert isinstance(exit_.value.__context__, ValueError)
    assert not out.exists() and strays(tmp_path) == []
    assert signal.getsignal(signal.SIGTERM) == handler  # the handlers are given back


def test_two_runs_on_one_folder_one_wins_and_the_other_is_refused(tmp_path):
    out = tmp_path / "out"
    slower = [
        "--policy",
        "lyapunov",
        "--family",
        "random",
        "--episodes",
        "3000",
        "--videos",
        "0",
        "--no-progress",
    ]
    first = subprocess.Popen(
        [sys.executable, "-m", "arm_nav_app.cli", "compare", "--out", str(out), *slower],
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 300
    while not (tmp_path / ".out.lock").exists():
        assert first.poll() is None and time.monotonic() < deadline, first.stderr.read()
        time.sleep(0.05)
    second = arm_nav("compare", "--out", str(out), "--force", *QUICK)
    first.wait(timeout=600)
    assert second.returncode != 0 and f"(pid {first.pid}) is writing" in second.stderr
    assert first.returncode == 0, first.stderr.read()
    results = json.loads((out / "results.json").read_text())
    assert results["meta"]["sets"]["random"]["episodes"] == 3000
    assert strays(tmp_path) == []


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["compare", "--episodes", "0"], "argument --episodes: 0 is below the smallest allowed, 1"),
        (["compare", "--episodes", "-5"], "argument --episodes: -5 is below the smallest allowed, 1"),
        (
            ["compare", "--episodes", "100000000"],
            "100,000,000 episodes would need about 139.7 GiB of memory",
        ),
        (["compare", "--batch-size", "0"], "argument --batch-size: 0 is below the smallest allowed, 1"),
        (["compare", "--seed", "-1"], "argument --seed: -1 is below the smallest allowed, 0"),
        (["compare", "--videos", "x"], "argument --videos: 'x' is not a whole number"),
        (["scenarios", "--count", "-3"], "argument --count: -3 is below the smallest allowed, 1"),
        (["compare", "--policy", "lyapunov", "--policy", "lyapunov"], "two policies are named 'lyapunov'"),
        (["rollout", "--video", "x.gif"], "--video x.gif must end in .mp4"),
        (["rollout", "--video", "a.mp4", "--plot", "a.mp4"], "--plot a.mp4 must end in .png or .pdf or .svg"),
    ],
)
def test_bad_flags_get_a_one_line_message_and_create_nothing(tmp_path, args, message):
    out = ["--out", str(tmp_path / "target")] if args[0] in ("compare", "scenarios") else []
    result = arm_nav(*args, *out, cwd=tmp_path)
    assert result.returncode != 0
    assert message in result.stderr and "Traceback" not in result.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_stale_lock_of_a_killed_run_is_taken_over(tmp_path):
    out = tmp_path / "out"
    (tmp_path / ".out.lock").write_text("999999999")  # no such process
    result = arm_nav("compare", "--out", str(out), *QUICK)
    assert result.returncode == 0, result.stderr
    assert strays(tmp_path) == [] and (out / "results.json").is_file()


def test_a_file_in_place_of_the_folder_is_refused(tmp_path):
    out = tmp_path / "out"
    out.write_text("mine")
    result = arm_nav("compare", "--out", str(out), "--force", *QUICK)
    assert result.returncode != 0 and "is a file, not a folder" in result.stderr
    assert out.read_text() == "mine"


def test_the_process_keeps_the_usual_modes(tmp_path):
    out = tmp_path / "out"
    result = arm_nav("compare", "--out", str(out), *QUICK)
    assert result.returncode == 0, result.stderr
    umask = os.umask(0)
    os.umask(umask)
    assert (out.stat().st_mode & 0o777) == 0o777 & ~umask


GOOD = {"start": [8.0, -5.0], "target": [5.0, 8.0]}


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "does not exist"),
        ("", "is empty"),
        ("{not json", "is not JSON"),
        (b"\x89PNG\x00\xff\xfe", "is not text"),
        ("[]", "holds no scenarios"),
        ('{"format": "other/2", "scenarios": []}', "format must be 'arm-nav-scenarios/1', got 'other/2'"),
        (json.dumps([GOOD, {"start": [8.0, -5.0]}]), "scenarios[1]: scenario.target is missing"),
        (
            json.dumps([{**GOOD, "start": "85"}]),
            "scenarios[0]: scenario.start must be a pair (x, y) of numbers, got '85'",
        ),
        (
            json.dumps([{**GOOD, "target_radius": True}]),
            "scenarios[0]: scenario.target_radius must be a number, got True",
        ),
        (
            json.dumps([GOOD, GOOD, {**GOOD, "obstacles": [[8.0, -5.0, 0.3]]}]),
            "scenarios[2].start=(8.0, -5.0) puts the arm in collision",
        ),
    ],
)
def test_a_bad_scenario_file_is_named_with_the_entry_and_the_field(tmp_path, content, message):
    path = tmp_path / "mine.json"
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    result = arm_nav("compare", "--scenarios", str(path), "--out", str(tmp_path / "out"), *FILE_QUICK)
    assert result.returncode != 0 and "Traceback" not in result.stderr
    assert f"scenario file {path}" in result.stderr and message in result.stderr
    assert not (tmp_path / "out").exists()


def test_a_folder_given_as_the_scenario_file_is_named(tmp_path):
    result = arm_nav("compare", "--scenarios", str(tmp_path), "--out", str(tmp_path / "out"), *FILE_QUICK)
    assert result.returncode != 0 and f"scenario file {tmp_path} is not a file" in result.stderr


def test_a_scenario_file_named_like_a_preset_keeps_the_presets_row(tmp_path):
    path = tmp_path / "paper-ex1.json"
    path.write_text(json.dumps([{"start": [6.0, 7.0], "target": [8.0, -6.0]}]))
    out = tmp_path / "out"
    result = arm_nav("compare", "--scenarios", str(path), "--out", str(out), *FILE_QUICK)
    assert result.returncode == 0, result.stderr
    results = json.loads((out / "results.json").read_text())["results"]["lyapunov"]
    assert set(results) == {"paper-sim1", "paper-ex1", "paper-ex2", "paper-ex1 (file)"}
    assert results["paper-ex1"]["smallest_clearance"] == pytest.approx(
        0.411, abs=1e-3
    )  # the preset's obstacle


def test_other_bad_input_gets_a_message_not_a_traceback(tmp_path):
    result = arm_nav("rollout", "--scenario", "nope", cwd=tmp_path)
    assert result.returncode != 0 and "Traceback" not in result.stderr
    # Only what the command line can pass is offered (no mixtures, no Scenario objects).
    assert "--scenario must be one of random, clutter" in result.stderr and "got 'nope'" in result.stderr
    assert "mixture" not in result.stderr
    folder = tmp_path / "done"
    folder.mkdir()
    (folder / "table.md").write_text("mine")
    result = arm_nav("reproduce", "--out", str(folder))
    assert result.returncode != 0 and "Traceback" not in result.stderr
    assert "already exists and is not empty; pass --force" in result.stderr
    assert (folder / "table.md").read_text() == "mine" and [p.name for p in folder.iterdir()] == ["table.md"]


def test_two_model_folders_of_one_name_are_refused_up_front(tmp_path):
    needs("train")  # the models are loaded (and named) before the refusal
    import shutil

    from arm_nav_app.policies import shipped_model

    for parent in ("a", "b"):
        shutil.copytree(shipped_model(), tmp_path / parent / "ppo", ignore=shutil.ignore_patterns("stage*"))
    started = time.monotonic()
    result = arm_nav(
        "compare", "--policy", str(tmp_path / "a" / "ppo"), "--policy", str(tmp_path / "b" / "ppo"),
        "--out", str(tmp_path / "out"), "--episodes", "3", "--videos", "0", "--no-progress",
    )  # fmt: skip
    assert result.returncode != 0 and "two policies are named 'ppo'" in result.stderr
    assert not (tmp_path / "out").exists() and time.monotonic() - started < 120


@pytest.mark.skipif(
    os.geteuid() == 0, reason="root may write anywhere, so a read-only folder cannot be simulated"
)
def test_a_read_only_output_location_is_refused_before_any_episode(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        result = arm_nav("compare", "--out", str(locked / "out"), *QUICK)
    finally:
        locked.chmod(0o755)
    assert result.returncode != 0 and "is not a writable folder" in result.stderr
    assert list(locked.iterdir()) == []


def test_reproduce_builds_its_folder_aside_and_force_replaces_it_whole(tmp_path):
    out = tmp_path / "reproduction"
    out.mkdir()
    (out / "stale.png").write_bytes(b"old")
    result = arm_nav("reproduce", "--out", str(out), "--force")
    assert result.returncode == 0, result.stderr
    assert sorted(snapshot(out)) == ["paper-ex1.png", "paper-ex2.png", "paper-sim1.png", "table.md"]
    assert strays(tmp_path) == []
