"""``arm-nav compare``: a smoke run with few episodes, its files, and refusal to overwrite."""

import csv
import json
from pathlib import Path

import pytest
from extras import needs

from arm_nav_app.cli import main

# compare always draws outcomes.png
needs("plot")
from arm_nav_env.scenario import scenarios_from_json


def test_compare_smoke_run_writes_its_files_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "cmp"
    args = [
        "compare",
        "--policy",
        "lyapunov",
        "--policy",
        "random",
        "--family",
        "random",
        "--episodes",
        "6",
        "--videos",
        "1",
        "--out",
        str(out),
        "--no-progress",
    ]
    main(args)
    printed = capsys.readouterr().out
    assert "| random | lyapunov |" in printed and "| paper-ex1 | random |" in printed
    body = json.loads((out / "results.json").read_text())
    results = body["results"]
    assert set(results) == {"lyapunov", "random"}
    assert set(results["lyapunov"]) == {"paper-sim1", "paper-ex1", "paper-ex2", "random"}
    random_set = results["lyapunov"]["random"]
    assert random_set["episodes"] == 6
    assert (
        sum(random_set[f"{k}_count"] for k in ("success", "collision", "singularity", "stalled", "timeout"))
        == 6
    )
    assert results["lyapunov"]["paper-sim1"]["success_count"] == 1
    low, high = random_set["success_rate"]["low"], random_set["success_rate"]["high"]
    assert 0.0 <= low <= random_set["success_rate"]["value"] <= high <= 1.0
    with (out / "episodes.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2 * (3 + 6)
    assert (out / "outcomes.png").stat().st_size > 10_000
    assert (out / "paper-ex2.mp4").stat().st_size > 10_000
    with pytest.raises(SystemExit, match="already exists"):
        main(args)
    main([*args, "--force", "--videos", "0"])


def test_compare_on_a_users_scenario_file(tmp_path, capsys):
    path = tmp_path / "mine.json"
    main(["scenarios", "--count", "4", "--seed", "9", "--out", str(path)])
    assert len(scenarios_from_json(path.read_text())) == 4
    with pytest.raises(SystemExit, match="already exists"):
        main(["scenarios", "--count", "4", "--out", str(path)])
    out = tmp_path / "cmp"
    main(
        [
            "compare",
            "--policy",
            "lyapunov",
            "--scenarios",
            str(path),
            "--videos",
            "0",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    results = json.loads((out / "results.json").read_text())["results"]["lyapunov"]
    assert results["mine"]["episodes"] == 4


def test_the_env_package_imports_neither_the_baselines_nor_the_harness_nor_training_nor_the_app():
    import subprocess
    import sys

    probe = (
        "import importlib, pkgutil, sys, arm_nav_env\n"
        "for module in pkgutil.walk_packages(arm_nav_env.__path__, 'arm_nav_env.'):\n"
        "    try:\n"
        "        importlib.import_module(module.name)\n"
        "    except ImportError as error:  # a module of an extra that is not installed (sb3.py)\n"
        "        if (error.name or '').split('.')[0] in ('arm_nav_baselines', 'arm_nav_train', 'arm_nav_app', 'arm_nav_harness'):\n"
        "            raise\n"
        "print(sorted({name.split('.')[0] for name in sys.modules} & {'arm_nav_baselines', 'arm_nav_train', 'arm_nav_app', 'arm_nav_harness'}))\n"
    )
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == "[]"


def test_the_shipped_model_is_found_through_the_installed_package():
    from importlib.resources import files

    from arm_nav_app.policies import shipped_model

    models = Path(str(files("arm_nav_train"))) / "models" / "ppo"
    assert shipped_model() == models / "TwoLinkArmObstacles-v0_2"
    assert shipped_model("ppo-plain") == models / "TwoLinkArmObstacles-v0_1"
    for folder in (shipped_model(), shipped_model("ppo-plain")):
        # rl-zoo3's layout: ENV.zip, and ENV/ holding the statistics and config.yml.
        assert (folder / "TwoLinkArmObstacles-v0.zip").is_file()
        assert (folder / "TwoLinkArmObstacles-v0" / "vecnormalize.pkl").is_file()
        assert (folder / "TwoLinkArmObstacles-v0" / "config.yml").is_file()


def test_compare_measures_every_policy_against_the_planners_ceiling(tmp_path, capsys):
    out = tmp_path / "cmp"
    policies = ["lyapunov", "planner", "lyapunov+filter", "random+filter"]
    families = ["--family", "tiny", "--family", "unassumed"]
    quick = ["--episodes", "12", "--videos", "0", "--out", str(out), "--no-progress"]
    main(["compare", *(f"--policy={p}" for p in policies), *families, *quick])
    body = json.loads((out / "results.json").read_text())
    results, ceiling = body["results"], body["ceiling"]
    assert list(results) == policies
    assert list(ceiling) == ["paper-sim1", "paper-ex1", "paper-ex2", "tiny", "unassumed"]
    assert body["meta"]["sets"]["unassumed"]["enforce_assumption_1"] is False
    assert body["meta"]["sets"]["tiny"] == {
        "episodes": 12, "family": "tiny", "seed": 2026, "file": None, "enforce_assumption_1": True
    }  # fmt: skip
    for set_name, best in ceiling.items():
        planner = results["planner"][set_name]
        # The planner reaches every solvable target, near its own optimal time, and stays put elsewhere.
        assert planner["success_count"] == best["solvable"] and planner["collision_count"] == 0
        assert planner["stalled_count"] == best["scenarios"] - best["solvable"]
        if best["solvable"]:
            assert 1.0 <= planner["time_ratio_median"]["value"] < 1.1
            assert planner["time_over_lower_bound_median"]["value"] >= planner["time_ratio_median"]["value"]
            assert 0.0 <= best["bracket_gap_median"] <= best["bracket_gap_p90"]
        assert best["solvable"] + best["unsolvable"] + best["undecided"] == best["scenarios"]
        for name in ("lyapunov+filter", "random+filter"):
            assert results[name][set_name]["collision_count"] == 0
            assert results[name][set_name]["singularity_count"] == 0
    assert results["lyapunov"]["paper-ex1"]["time_ratio_median"]["value"] > 3.0  # its exponential approach
    assert results["random+filter"]["tiny"]["interventions"] > 0
    with (out / "episodes.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 4 * (3 + 2 * 12)
    assert {"verdict", "optimal_time_lower", "optimal_time_upper", "interventions", "correction"} <= set(
        rows[0]
    )
    for row in rows:  # the bracket holds every success; no success where no motion can succeed
        if row["outcome"] == "success":
            assert row["verdict"] != "unsolvable"
            assert float(row["optimal_time_lower"]) <= float(row["time"]) + 1e-9
    assert ceiling["unassumed"]["unsolvable"] > 0  # 12 unassumed scenarios hold proved-unsolvable ones
    table = (out / "table.md").read_text()
    assert "Against the ceiling" in table and "| unassumed | " in table
    printed = capsys.readouterr().out
    assert "| tiny | planner | 12 | " in printed


def test_a_familys_set_is_the_same_whichever_families_run_beside_it(tmp_path):
    from arm_nav_env.scenario import FAMILIES, family_rng

    path = tmp_path / "unassumed.json"
    main(["scenarios", "--family", "unassumed", "--count", "5", "--seed", "3", "--out", str(path)])
    written = scenarios_from_json(path.read_text())
    drawn = FAMILIES["unassumed"].draw(family_rng(3, "unassumed"), 5, l1=6.0, l2=6.0, singularity_margin=0.25)
    assert written == drawn
    # Its obstacles break Assumption 1, so compare runs that file with the assumption lifted.
    out = tmp_path / "cmp"
    main(["compare", "--policy", "lyapunov", "--scenarios", str(path), "--videos", "0", "--out", str(out)])
    meta = json.loads((out / "results.json").read_text())["meta"]
    assert meta["sets"]["unassumed"]["enforce_assumption_1"] is False


def test_policies_by_name_and_with_the_filter():
    needs("train")  # the shipped model is among the names
    import gymnasium as gym

    from arm_nav_app.policies import make_policy
    from arm_nav_baselines import LyapunovPolicy, PlannerPolicy, SafetyFilter

    env = gym.make("TwoLinkArmObstacles-v0")
    name, policy = make_policy("ppo+filter", env)
    assert name == "ppo+filter" and isinstance(policy, SafetyFilter)
    assert type(policy.policy).__name__ == "NormalizedPolicy"
    assert isinstance(make_policy("planner", env)[1], PlannerPolicy)
    name, policy = make_policy("lyapunov+filter", env)
    assert name == "lyapunov+filter" and isinstance(policy.policy, LyapunovPolicy)
    with pytest.raises(SystemExit, match="already filtered"):
        make_policy("lyapunov+filter+filter", env)
    with pytest.raises(
        SystemExit, match=r"not 'lyapunov', .*'ppo', 'ppo-plain', 'ppo-gated' or an existing model path"
    ):
        make_policy("nope+filter", env)
    assert make_policy("ppo-plain", env)[0] == "ppo-plain"


def test_compare_on_a_cluster_without_ray_names_the_extra_and_creates_nothing(tmp_path):
    from arm_nav_env.extras import missing

    if missing("rllib", only="ray") is None:
        pytest.skip(
            "the 'rllib' extra is installed here: tests/test_distributed.py runs --address on two nodes"
        )
    out = tmp_path / "cluster"
    with pytest.raises(SystemExit, match=r"--address needs the 'rllib' extra \(.*\): ray is not installed"):
        main(["compare", "--address", "auto", "--policy", "lyapunov", "--episodes", "2", "--out", str(out)])
    assert not out.exists()


def test_sets_with_the_same_env_arguments_run_in_shared_batches_cut_at_the_batch_size():
    from arm_nav_app.compare import Comparison, batches

    sets = {"a": ["a0", "a1"], "lifted": ["u0", "u1", "u2"], "b": ["b0", "b1", "b2"], "c": ["c0"]}
    comparison = Comparison(
        policies={}, policy_specs=[], sets=sets, env_kwargs={"lifted": {"enforce_assumption_1": False}},
        families=[], seed=0, scenario_file=None, file_set=None, batch_size=4, progress=False, command="",
    )  # fmt: skip
    cut = [(batch.parts, batch.scenarios, batch.env_kwargs) for batch in batches(comparison)]
    assert cut == [
        ([("a", 2), ("b", 2)], ["a0", "a1", "b0", "b1"], None),
        ([("b", 1), ("c", 1)], ["b2", "c0"], None),
        ([("lifted", 3)], ["u0", "u1", "u2"], {"enforce_assumption_1": False}),
    ]


def test_policies_in_processes_give_the_episodes_of_one_process(tmp_path, monkeypatch):
    # Above PROCESSES_MIN_EPISODES the policies run side by side in spawned processes (one thread of
    # numba and torch each); every episode must be the one a single process runs, to the last digit,
    # the random policy's stream and the filter's interventions among them.
    import arm_nav_app.compare as compare

    args = ["compare", "--policy", "lyapunov", "--policy", "random", "--policy", "lyapunov+filter"]
    args += [
        "--family",
        "random",
        "--family",
        "unassumed",
        "--episodes",
        "5",
        "--videos",
        "0",
        "--no-progress",
    ]
    monkeypatch.setattr(compare, "POLICY_PROCESSES", 1)
    main([*args, "--out", str(tmp_path / "one")])
    monkeypatch.setattr(compare, "POLICY_PROCESSES", 2)
    monkeypatch.setattr(compare.os, "cpu_count", lambda: 2)  # processes on a one-CPU machine too
    monkeypatch.setattr(compare, "PROCESSES_MIN_EPISODES", 1)
    started = []
    spawn = compare.multiprocessing.get_context("spawn")
    monkeypatch.setattr(compare.multiprocessing, "get_context", lambda name: started.append(name) or spawn)
    # A policy that cannot be pickled runs in this process meanwhile: here the random one.
    from arm_nav_harness.evaluation import RandomPolicy

    monkeypatch.setattr(compare, "_picklable", lambda policy: not isinstance(policy, RandomPolicy))
    main([*args, "--out", str(tmp_path / "two")])
    assert started == ["spawn"]
    one, two = ((tmp_path / name / "episodes.csv").read_text() for name in ("one", "two"))
    assert one == two and len(one.splitlines()) == 1 + 3 * (3 + 5 + 5)
    assert "lyapunov+filter,unassumed" in one
