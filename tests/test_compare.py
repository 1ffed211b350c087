"""``arm-nav compare``: a smoke run with few episodes, its files, and refusal to overwrite."""

import csv
import json
from pathlib import Path

import pytest

from app.cli import main

# compare always draws outcomes.png
pytest.importorskip("matplotlib", reason="arm-nav compare needs the 'plot' extra")
from arm_nav_env.scenario import scenarios_from_json


def test_compare_smoke_run_writes_its_files_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "cmp"
    args = [
        "compare",
        "--policy",
        "lyapunov",
        "--policy",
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
    assert sum(random_set[f"{k}_count"] for k in ("success", "collision", "singularity", "timeout")) == 6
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


def test_the_env_package_imports_neither_the_baselines_nor_training_nor_the_app():
    import subprocess
    import sys

    probe = (
        "import importlib, pkgutil, sys, arm_nav_env\n"
        "for module in pkgutil.walk_packages(arm_nav_env.__path__, 'arm_nav_env.'):\n"
        "    importlib.import_module(module.name)\n"
        "print(sorted({name.split('.')[0] for name in sys.modules} & {'baselines', 'train', 'app'}))\n"
    )
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == "[]"


def test_the_shipped_model_is_found_through_the_installed_package():
    from importlib.resources import files

    from app.policies import shipped_model

    folder = shipped_model()
    assert folder == Path(str(files("train"))) / "models" / "ppo"
    assert (folder / "model.zip").is_file() and (folder / "vecnormalize.pkl").is_file()
