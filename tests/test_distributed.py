"""``arm-nav compare --address``: on a two-node Ray cluster on this machine, the same results, metric for
metric and episode for episode, as the local run, with tasks on both nodes."""

import json

import pytest
from extras import needs

needs("rllib", "train")

from arm_nav_app.cli import main

ARGS = ["compare", "--family", "random", "--family", "tiny", "--episodes", "12", "--batch-size", "4",
        "--policy", "lyapunov", "--policy", "planner", "--policy", "random", "--policy", "lyapunov+filter",
        "--policy", "ppo", "--videos", "0", "--no-progress"]  # fmt: skip


@pytest.fixture(scope="module")
def two_nodes():
    from ray.cluster_utils import Cluster

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    cluster.add_node(num_cpus=1)  # one CPU each: tasks must go to both
    cluster.wait_for_nodes()
    yield cluster
    cluster.shutdown()


def test_compare_on_two_nodes_gives_the_local_results(two_nodes, tmp_path):
    main([*ARGS, "--out", str(tmp_path / "local")])
    main([*ARGS, "--address", two_nodes.address, "--out", str(tmp_path / "cluster")])
    local, cluster = (
        json.loads((tmp_path / run / "results.json").read_text()) for run in ("local", "cluster")
    )
    assert cluster["results"] == local["results"]
    for ceiling in (local["ceiling"], cluster["ceiling"]):
        for row in ceiling.values():
            row.pop("planning_seconds_per_scenario")  # a timing
    assert cluster["ceiling"] == local["ceiling"]
    assert (tmp_path / "cluster" / "episodes.csv").read_text() == (
        tmp_path / "local" / "episodes.csv"
    ).read_text()
    placement = cluster["meta"]["cluster"]
    # The sets share env arguments, so 3 presets + 12 + 12 scenarios run in batches of 4: 7 per policy.
    # 4 batched policies x 7 tasks + the random policy's one task.
    assert placement["nodes_alive"] == 2 and placement["tasks"] == 4 * 7 + 1
    assert len(placement["tasks_per_node"]) == 2 and sum(placement["tasks_per_node"].values()) == 29
    assert "cluster" not in local["meta"]


def test_an_address_that_does_not_answer_is_refused_before_anything_runs(tmp_path, capsys):
    with pytest.raises(SystemExit, match=r"--address 127\.0\.0\.1:9: "):
        main([*ARGS, "--address", "127.0.0.1:9", "--out", str(tmp_path / "x")])
    assert not (tmp_path / "x").exists()


def test_rllib_training_places_two_env_runners_on_the_two_nodes(two_nodes, tmp_path, capsys):
    from arm_nav_train.rllib_ppo import main as rllib_main

    rllib_main(["--address", two_nodes.address, "--num-env-runners", "2", "--num-envs-per-runner", "4",
                "--iterations", "2", "--train-batch-size", "512", "--minibatch-size", "128",
                "--out", str(tmp_path / "rllib")])  # fmt: skip
    out = capsys.readouterr().out
    assert "2 env runners on 2 node(s)" in out and "iteration 2: " in out
    assert (tmp_path / "rllib" / "checkpoint").is_dir()
