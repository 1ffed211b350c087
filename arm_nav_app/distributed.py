"""``arm-nav compare --address``: the episodes as Ray tasks on a cluster, with the local run's results.

Each (policy, batch) is one task, a batch being the scenarios the local run steps together
(:func:`arm_nav_app.compare.batches`), so every episode runs exactly as it does locally; the planner plans in the
driver, once, and its plans travel with the policies that follow them. A policy whose actions depend on
what it was asked before (``sequential``: the seeded random policy's stream) runs all its sets in one task,
in the local order. Every node needs the package installed (the same version) with the ``rllib`` extra.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from typing import Any

from arm_nav_app.compare import Batch, batches, in_set_order, split_runs


def address_problem(address: str) -> str | None:
    """The refusal of ``--address``: the extra Ray comes with, or a ``HOST:PORT`` that does not answer."""
    from arm_nav_env.extras import needs_message

    message = needs_message("rllib", "--address", only="ray")
    if message is not None:
        return message
    from arm_nav_train.rllib_ppo import address_problem as unreachable

    return unreachable(address)


def _run_unit(policy: Any, work: list[tuple[list[Any], dict[str, Any] | None]], batch_size: int) -> Any:
    """One task: the episodes of each ``(scenarios, env_kwargs)`` of ``work`` in order, and the node's id."""
    import ray

    from arm_nav_harness.evaluation import run_episodes

    runs = [
        run_episodes(policy, scenarios, env_kwargs=kwargs, batch_size=batch_size)
        for scenarios, kwargs in work
    ]
    return runs, ray.get_runtime_context().get_node_id()


def run_on_cluster(
    comparison: Any, progress: Callable[[int], None]
) -> tuple[dict[tuple[str, str], list[Any]], dict[str, Any]]:
    """The episodes of every (policy, set) of ``comparison`` run as Ray tasks on ``comparison.address``:
    the results in the local run's order, and where the tasks ran."""
    import ray

    ray.init(address=comparison.address, log_to_driver=False, configure_logging=False)
    try:
        task = ray.remote(num_cpus=1)(_run_unit)
        units: list[tuple[str, list[Batch], Any]] = []  # (policy, its batches, their future)
        for policy_name, policy in comparison.policies.items():
            shared = ray.put(policy)
            work = batches(comparison)
            groups = [work] if getattr(policy, "sequential", False) else [[batch] for batch in work]
            for group in groups:
                work_of = [(batch.scenarios, batch.env_kwargs) for batch in group]
                units.append((policy_name, group, task.remote(shared, work_of, comparison.batch_size)))
        by_future = {future: index for index, (_, _, future) in enumerate(units)}
        done: dict[int, Any] = {}
        pending = [future for _, _, future in units]
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            index = by_future[ready[0]]
            done[index] = ray.get(ready[0])
            progress(sum(len(batch.scenarios) for batch in units[index][1]))
        runs: dict[tuple[str, str], list[Any]] = {}
        nodes: Counter[str] = Counter()
        for index, (policy_name, group, _) in enumerate(units):
            results, node = done[index]
            nodes[node] += 1
            for batch, part in zip(group, results, strict=True):
                split_runs(batch, part, runs, policy_name)
        runs = in_set_order(comparison, runs)
        placement = {
            "address": comparison.address,
            "nodes_alive": sum(1 for node in ray.nodes() if node.get("Alive")),
            "tasks": len(units),
            "tasks_per_node": dict(sorted(nodes.items())),
        }
    finally:
        ray.shutdown()
    return runs, placement
