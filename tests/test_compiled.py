"""The compiled kernels: a cache that works on a read-only installation, and pickles that load in a fresh process."""

from __future__ import annotations

import json
import os
import pickle
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

import arm_nav_env
from arm_nav_env.compiled import PARALLEL_MIN_ROWS
from arm_nav_env.env import TwoLinkArmObstaclesEnv

PACKAGE = Path(arm_nav_env.__file__).parent

# The child process refuses every file numba (or anyone) would create under the
# package or the home folder, as a read-only site-packages and home do; tests
# may run as root, for whom file permissions alone would not refuse it.
READ_ONLY = textwrap.dedent(
    """
    import os, sys, tempfile
    refused = tuple(os.path.realpath(p) for p in sys.argv[1:3])
    original_file, original_makedirs = tempfile.TemporaryFile, os.makedirs
    def guard(path):
        if os.path.realpath(str(path)).startswith(refused):
            raise PermissionError(13, "read-only file system", str(path))
    def temporary_file(*args, dir=None, **kwargs):
        guard(dir or "")
        return original_file(*args, dir=dir, **kwargs)
    def makedirs(path, *args, **kwargs):
        guard(path)
        return original_makedirs(path, *args, **kwargs)
    tempfile.TemporaryFile, os.makedirs = temporary_file, makedirs
    sys.path.insert(0, sys.argv[3])
    import numba, numpy as np, gymnasium as gym
    import arm_nav_env
    env = gym.make("TwoLinkArmObstacles-v0", scenario="paper-ex1")
    env.reset(seed=0)
    print(env.step(np.array([0.5, 0.5]))[1], numba.config.CACHE_DIR)
    """
)


def test_kernels_compile_and_cache_where_the_installation_and_home_are_read_only(tmp_path):
    copy = tmp_path / "site"
    shutil.copytree(PACKAGE, copy / "arm_nav_env", ignore=shutil.ignore_patterns("__pycache__"))
    home = tmp_path / "home"
    home.mkdir()
    environment = {
        **os.environ,
        "HOME": str(home),
        "XDG_CACHE_HOME": str(home / ".cache"),
        "PYTHONDONTWRITEBYTECODE": "1",
    }
    environment.pop("NUMBA_CACHE_DIR", None)
    result = subprocess.run(
        [sys.executable, "-c", READ_ONLY, str(copy), str(home), str(copy)],
        capture_output=True,
        text=True,
        env=environment,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    reward, cache = result.stdout.split()
    here = TwoLinkArmObstaclesEnv("paper-ex1")
    here.reset(seed=0)
    assert float(reward) == here.step(np.array([0.5, 0.5]))[1]
    assert not (copy / "arm_nav_env" / "__pycache__").exists() and not any(home.iterdir())  # nothing written
    assert Path(cache).is_dir() and any(Path(cache).rglob("*.nbi"))


PICKLED_STEPS = textwrap.dedent(
    """
    import pickle, sys
    import numpy as np
    env = pickle.loads(sys.stdin.buffer.read())
    out = [env.step(np.array([0.5, 0.2], dtype=np.float32)) for _ in range(20)]
    sys.stdout.buffer.write(pickle.dumps([(o[0], o[1], o[2], o[3]) for o in out]))
    """
)


def test_an_env_pickled_mid_episode_continues_identically_in_a_fresh_process():
    env = TwoLinkArmObstaclesEnv()
    env.reset(seed=5)
    for _ in range(7):
        env.step(np.array([0.3, -0.4], dtype=np.float32))
    result = subprocess.run(
        [sys.executable, "-c", PICKLED_STEPS], input=pickle.dumps(env), capture_output=True, timeout=600
    )
    assert result.returncode == 0, result.stderr.decode()[-2000:]
    there = pickle.loads(result.stdout)
    here = [env.step(np.array([0.5, 0.2], dtype=np.float32)) for _ in range(20)]
    assert len(there) == 20
    for (obs_there, *rest_there), (obs_here, *rest_here) in zip(there, here, strict=True):
        np.testing.assert_array_equal(obs_there, obs_here)
        assert tuple(rest_there) == tuple(rest_here[:3])


def test_parallel_and_serial_kernels_agree_bit_for_bit():
    from arm_nav_env.vector_env import TwoLinkArmObstaclesVectorEnv

    n = PARALLEL_MIN_ROWS + 44  # the default env steps on threads, num_threads=1 never does
    threaded = TwoLinkArmObstaclesVectorEnv(num_envs=n, max_random_obstacles=4)
    serial = TwoLinkArmObstaclesVectorEnv(num_envs=n, max_random_obstacles=4, num_threads=1)
    rng = np.random.default_rng(0)
    # A steady heading per env, so that episodes end (and autoreset) within the run.
    actions = rng.uniform(-1.5, 1.5, (1, n, 2)) + rng.uniform(-0.3, 0.3, (150, n, 2))
    for env in (threaded, serial):
        env.reset(seed=3)
    ended = 0
    for action in actions:
        a, b = threaded.step(action), serial.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        for x, y in zip(a[1:4], b[1:4], strict=True):
            np.testing.assert_array_equal(x, y)
        for key in ("distance", "clearance", "episode_return", "reward_progress", "termination_code"):
            assert (a[4][key] == b[4][key]).all()
        ended += int(a[2].sum())
    assert ended > 100  # autoresets happened on both


def test_the_fused_step_equals_transition_then_observation_and_info():
    from arm_nav_env import core

    params = core.EnvParams(max_random_obstacles=4)
    state = core.initial(params, ["random"] * 64, np.random.default_rng(1))
    actions = np.random.default_rng(2).uniform(-1, 1, (64, 2))
    for _ in range(30):
        fused, step, obs, measured = core.step(params, state, actions)
        alone, alone_step = core.transition(params, state, actions)
        np.testing.assert_array_equal(fused.arm, alone.arm)
        np.testing.assert_array_equal(step.rewards, alone_step.rewards)
        np.testing.assert_array_equal(obs, core.observation(params, alone))
        np.testing.assert_array_equal(measured, core.info_measurements(params, alone))
        state = fused


def test_a_thread_count_passed_to_run_rows_wins_over_the_processs():
    import threading

    import numba
    import pytest

    from arm_nav_env.compiled import run_rows

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs NUMBA_NUM_THREADS >= 2")
    seen: list[tuple[str, int, int]] = []

    def kernel(start: int, stop: int) -> int:  # a plain function stands in for a compiled kernel
        seen.append((threading.current_thread().name, start, stop))
        return stop - start

    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        assert run_rows(kernel, PARALLEL_MIN_ROWS, threads=2) == [PARALLEL_MIN_ROWS // 2] * 2
        assert sorted(start for _, start, _ in seen) == [0, PARALLEL_MIN_ROWS // 2]
        assert len({name for name, _, _ in seen}) == 2  # two threads ran them
        seen.clear()
        numba.set_num_threads(2)
        assert run_rows(kernel, PARALLEL_MIN_ROWS, threads=1) == [PARALLEL_MIN_ROWS]
        assert run_rows(kernel, PARALLEL_MIN_ROWS - 1) == [PARALLEL_MIN_ROWS - 1]  # too few rows for threads
        assert [name for name, _, _ in seen] == [threading.current_thread().name] * 2
    finally:
        numba.set_num_threads(before)


def test_thread_count_is_validated():
    import numba
    import pytest

    from arm_nav_env.vector_env import TwoLinkArmObstaclesVectorEnv

    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="num_threads"):
            TwoLinkArmObstaclesVectorEnv(num_envs=2, num_threads=bad)
    with pytest.raises(ValueError, match="NUMBA_NUM_THREADS"):
        TwoLinkArmObstaclesVectorEnv(num_envs=2, num_threads=numba.config.NUMBA_NUM_THREADS + 1)


def test_a_forked_child_steps_a_threaded_batch():
    # The parent's row threads do not survive a fork; the child must start its own, not wait on theirs.
    import multiprocessing

    import numba
    import pytest

    from arm_nav_env.vector_env import TwoLinkArmObstaclesVectorEnv

    if "fork" not in multiprocessing.get_all_start_methods() or numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs fork and NUMBA_NUM_THREADS >= 2 (the batch must step on two threads)")

    n = PARALLEL_MIN_ROWS + 44
    env = TwoLinkArmObstaclesVectorEnv(num_envs=n, max_random_obstacles=4, num_threads=2)
    env.reset(seed=1)
    action = np.full((n, 2), 0.3)
    env.step(action)  # the pool exists in the parent now
    expected = env.step(action)[0]
    env.reset(seed=1)
    env.step(action)
    context = multiprocessing.get_context("fork")
    with context.Pool(1) as pool:
        result = pool.apply_async(_step_in_child, (env, action))
        observation = result.get(timeout=120)
    np.testing.assert_array_equal(observation, expected)


def _step_in_child(env, action):
    return env.step(action)[0]


COMPILED_AT_START = textwrap.dedent(
    """
    import json
    from numba.core import event

    compiled = {"import": [], "first step": [], "vector": []}
    phase = "import"

    class Record(event.Listener):
        def on_start(self, ev):
            pass

        def on_end(self, ev):
            function = ev.data["dispatcher"].py_func
            compiled[phase].append(f"{function.__module__}.{function.__qualname__}")

    event.register("numba:compile", Record())
    import gymnasium as gym
    import numpy as np
    import arm_nav_env

    env = gym.make("TwoLinkArmObstacles-v0")
    phase = "first step"
    env.reset(seed=0)
    env.step(np.array([0.5, -0.5], dtype=np.float32))
    phase = "vector"
    vector = gym.make_vec("TwoLinkArmObstacles-v0", num_envs=512, vectorization_mode="vector_entry_point")
    vector.reset(seed=0)
    vector.step(np.zeros((512, 2), dtype=np.float32))
    print(json.dumps(compiled))
    """
)


def test_import_compiles_nothing_the_first_step_no_numpy_overload_and_the_vector_env_only_its_step(tmp_path):
    # The cold start (benchmarks/bench_compile.py): importing the package and making the env compile
    # nothing (a parameter check once compiled a function at import); the first reset and step compile
    # the project's kernels and numba's min, max and int, but no numpy function: the kernels allocate
    # nothing (the caller passes the arrays) and round with np.rint, whose lowering needs no compile.
    result = subprocess.run(
        [sys.executable, "-c", COMPILED_AT_START],
        capture_output=True,
        text=True,
        env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "NUMBA_DISABLE_JIT": "0"},  # mutation runs set 1
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    compiled = json.loads(result.stdout)
    assert compiled["import"] == []
    assert any(name.startswith("arm_nav_env.core.kernels.") for name in compiled["first step"])
    others = [name for name in compiled["first step"] if not name.startswith("arm_nav_env.")]
    # Which of numba's builtins compile as overloads varies by numba version; numpy's never may.
    assert all(name.startswith("numba.cpython.builtins.") for name in others), others
    # Both shells reset through the same compiled entry, so the vector env's first reset compiles
    # nothing more and its first step only its batched step (they compiled 0.2-0.5 s more before).
    assert compiled["vector"] == ["arm_nav_env.core.kernels.step_rows"]
