"""Minari datasets: recorded episodes agree with the harness's own episode metrics, survive the round trip to
disk bit for bit, recover their env, are written whole or not at all, and train imitation exactly as the
same demonstrations generated in memory do."""

import math
import subprocess
import sys

import numpy as np
import pytest
from extras import needs

needs("dataset")

import gymnasium as gym
import minari

import arm_nav_env  # noqa: F401
from arm_nav_baselines import LyapunovPolicy, PlannerPolicy
from arm_nav_env.core import EnvParams
from arm_nav_env.scenario import family_rng
from arm_nav_harness.dataset import load_dataset, read_dataset, write_dataset
from arm_nav_harness.evaluation import run_episodes
from arm_nav_harness.recording import record_episodes

FIELDS = ("observations", "actions", "rewards", "episode", "final_observations", "terminated", "truncated")


@pytest.fixture(scope="module")
def clutter_run():
    scenarios = EnvParams().draw(["clutter"] * 12, family_rng(7, "clutter"))
    env = gym.make("TwoLinkArmObstacles-v0", scenario="clutter")
    policy = LyapunovPolicy.from_env(env)
    return scenarios, record_episodes(policy, scenarios, batch_size=5), run_episodes(policy, scenarios)


def test_the_recording_is_the_episodes_the_harness_measures(clutter_run):
    scenarios, recording, results = clutter_run
    lengths = np.bincount(recording.episode, minlength=len(scenarios))
    assert lengths.tolist() == [result.steps for result in results]
    returns = np.bincount(recording.episode, weights=recording.rewards, minlength=len(scenarios))
    np.testing.assert_allclose(returns, [result.episode_return for result in results], rtol=1e-12)
    for index, result in enumerate(results):
        ended_in_a_terminal_state = result.outcome in ("success", "collision", "singularity")
        assert recording.terminated[index] == ended_in_a_terminal_state
        assert recording.truncated[index] == (not ended_in_a_terminal_state)
    # Each episode starts at its scenario's start and each row follows the previous one's action.
    starts = [rows.start for rows in recording.episode_rows()]
    env = gym.make("TwoLinkArmObstacles-v0", scenario="clutter")
    for index in (0, 5, 11):
        obs, _ = env.reset(options={"scenario": scenarios[index]})
        np.testing.assert_array_equal(obs, recording.observations[starts[index]])
        obs, *_ = env.step(recording.actions[starts[index]])
        np.testing.assert_array_equal(obs, recording.observations[starts[index] + 1])


def test_a_dataset_round_trips_bit_for_bit_and_recovers_its_env(clutter_run, tmp_path):
    _, recording, results = clutter_run
    write_dataset(recording, "arm-nav/clutter/lyapunov-v0", env_kwargs={"scenario": "clutter"}, root=tmp_path,
                  algorithm_name="lyapunov", description="test", ref_min_score=-3.0, ref_max_score=5.0)  # fmt: skip
    back = read_dataset("arm-nav/clutter/lyapunov-v0", root=tmp_path)
    for name in FIELDS:
        assert np.array_equal(getattr(back, name), getattr(recording, name)), name
    dataset = load_dataset("arm-nav/clutter/lyapunov-v0", root=tmp_path)
    assert dataset.total_episodes == 12 and dataset.total_steps == sum(r.steps for r in results)
    assert minari.get_normalized_score(dataset, np.array([1.0])).tolist() == [0.5]  # (1 - -3) / (5 - -3)
    env = dataset.recover_environment()
    assert env.spec.id == "TwoLinkArmObstacles-v0" and env.spec.kwargs["scenario"] == "clutter"
    env.reset(seed=3)
    assert 3 <= len(env.unwrapped.scenario.obstacles) <= 8  # the clutter family's draw
    env.step(env.action_space.sample())
    listed = subprocess.run(
        [sys.executable, "-m", "minari.cli", "list", "local"], capture_output=True, text=True,
        env={"MINARI_DATASETS_PATH": str(tmp_path), "PATH": "", "COLUMNS": "200"},
    )  # fmt: skip
    assert "arm-nav/clutter/lyapunov-v0" in listed.stdout, listed.stderr[-2000:]


def test_a_dataset_is_written_whole_or_not_at_all_and_replaced_only_when_asked(
    clutter_run, tmp_path, monkeypatch
):
    _, recording, _ = clutter_run
    args = {
        "env_kwargs": {"scenario": "clutter"},
        "root": tmp_path,
        "algorithm_name": "x",
        "description": "x",
    }
    write_dataset(recording, "arm-nav/one-v0", **args)
    with pytest.raises(ValueError, match="already exists and is not empty; pass --force"):
        write_dataset(recording, "arm-nav/one-v0", **args)

    def interrupted(*_args, **_kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(minari, "create_dataset_from_buffers", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_dataset(recording, "arm-nav/two-v0", **args)
    with pytest.raises(KeyboardInterrupt):
        write_dataset(recording, "arm-nav/one-v0", **args, force=True)
    monkeypatch.undo()
    assert sorted(p.name for p in (tmp_path / "arm-nav").iterdir()) == ["namespace_metadata.json", "one-v0"]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".arm-nav-")]  # no staging left behind
    assert read_dataset("arm-nav/one-v0", root=tmp_path).steps == recording.steps  # the old one, intact
    write_dataset(recording, "arm-nav/one-v0", **args, force=True)


@pytest.mark.parametrize(
    ("dataset_id", "message"),
    [
        ("no version", "not a Minari dataset id"),
        ("arm-nav/absent-v0", "no Minari dataset 'arm-nav/absent-v0'"),
    ],
)
def test_reading_names_a_bad_or_absent_id(tmp_path, dataset_id, message):
    with pytest.raises(ValueError, match=message):
        read_dataset(dataset_id, root=tmp_path)


def test_arm_nav_dataset_records_the_compare_set_with_reference_scores(tmp_path, monkeypatch):
    from arm_nav_app.cli import main

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    main(["dataset", "--policy", "lyapunov+filter", "--family", "tiny", "--episodes", "6", "--seed", "3"])
    dataset = load_dataset("arm-nav/tiny/lyapunov-filter-v0")
    scenarios = EnvParams().draw(["tiny"] * 6, family_rng(3, "tiny"))  # arm-nav compare's set, seed 3
    env = gym.make("TwoLinkArmObstacles-v0", scenario="tiny")
    first = next(dataset.iterate_episodes())
    obs, _ = env.reset(options={"scenario": scenarios[0]})
    np.testing.assert_array_equal(first.observations[0], obs)
    law = [r.episode_return for r in run_episodes(LyapunovPolicy.from_env(env), scenarios)]
    planner = [r.episode_return for r in run_episodes(PlannerPolicy.from_env(env), scenarios)]
    meta = dataset.storage.metadata
    assert meta["ref_min_score"] == pytest.approx(math.fsum(law) / 6, rel=1e-12)
    assert meta["ref_max_score"] == pytest.approx(math.fsum(planner) / 6, rel=1e-12)
    assert meta["ref_max_score"] > meta["ref_min_score"]
    with pytest.raises(SystemExit, match="already exists and is not empty; pass --force"):
        main(["dataset", "--policy", "lyapunov+filter", "--family", "tiny", "--episodes", "6"])


def test_imitation_from_a_dataset_of_its_own_demonstrations_is_the_same_run(tmp_path, monkeypatch):
    needs("train")
    import zipfile

    from arm_nav_app.cli import main

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))
    small = ["--rounds", "1", "--demo-scenarios", "24", "--round-scenarios", "12", "--eval-episodes", "6",
             "--epochs", "2", "--round-epochs", "1", "--torch-threads", "1"]  # fmt: skip
    main(["imitate", *small, "--save-demonstrations", "arm-nav/round0-v0", "--out", str(tmp_path / "memory")])
    main(["imitate", *small, "--demonstrations", "arm-nav/round0-v0", "--out", str(tmp_path / "dataset")])
    rows = {}
    for run in ("memory", "dataset"):
        lines = (tmp_path / run / "evaluations.csv").read_text().splitlines()
        header = lines[0].split(",")
        rows[run] = [
            {k: v for k, v in zip(header, line.split(","), strict=True) if k != "seconds"}
            for line in lines[1:]
        ]
    assert rows["memory"] == rows["dataset"] and len(rows["memory"]) == 2  # round 0 and a DAgger round
    weights = [
        zipfile.ZipFile(tmp_path / run / "model.zip").read("policy.pth") for run in ("memory", "dataset")
    ]
    assert weights[0] == weights[1]
