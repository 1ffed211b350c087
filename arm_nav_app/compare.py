"""``arm-nav compare``: the policies on the paper's presets and a random (or user) scenario set."""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import json
import math
import multiprocessing
import os
import pickle
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from arm_nav_app.policies import make_policy
from arm_nav_app.reports import bar_chart, csv_text, json_default, markdown_table, summary_csv
from arm_nav_app.videos import STOP_WAIT_S, BackgroundVideos
from arm_nav_harness.outputs import check_output_folder, output_folder

RANDOM_SET_SEED = 2026
"""Seed of the default scenario sets of ``arm-nav compare`` (each family's own stream, see :func:`family_rng`)."""
PRESET_SETS = ("paper-sim1", "paper-ex1", "paper-ex2")
POLICY_PROCESSES = 2
"""Policies ``arm-nav compare`` runs at once, each in a process of its own (at most one per CPU)."""
PROCESSES_MIN_EPISODES = 1000
"""Episodes per policy from which the policies run in processes: below it, starting a process (an
interpreter, the compiled kernels, a network) costs more than it saves."""


@dataclasses.dataclass(frozen=True)
class Comparison:
    """What one ``arm-nav compare`` runs: named policies on named scenario sets, and what the results record."""

    policies: dict[str, Any]
    policy_specs: list[str]
    """The ``--policy`` values, in the order of :attr:`policies`."""
    sets: dict[str, list[Any]]
    env_kwargs: dict[str, dict[str, Any]]
    """Env arguments of the sets that need their own (Assumption 1 lifted)."""
    families: list[str]
    seed: int
    scenario_file: str | None
    file_set: str | None
    """The name of the scenario file's set, if one was given."""
    batch_size: int
    progress: bool
    command: str
    address: str | None = None
    """Ray cluster whose tasks run the episodes (:mod:`arm_nav_app.distributed`); None: this process."""
    models: dict[Path, Any] = dataclasses.field(default_factory=dict)
    """The SB3 models the policies loaded, by path (see :func:`arm_nav_app.policies.make_policy`)."""


def compare(args: argparse.Namespace, argv: list[str]) -> dict[str, Any]:
    """Evaluate policies on the paper's presets and the scenario families (or a user's scenario file).

    ``argv`` is the command line after ``arm-nav`` (recorded so that the
    results say how to make them again). Policies, scenarios and the output
    folder are checked before any episode runs; the folder is built aside and
    moved into place complete (:func:`arm_nav_harness.outputs.output_folder`). The planner
    plans every scenario once: whether it is solvable and its optimal time.
    """
    import gymnasium as gym

    check_output_folder(args.out, args.force)  # before anything is loaded or run
    if args.address is not None:
        from arm_nav_app.distributed import address_problem

        problem = address_problem(args.address)
        if problem is not None:
            raise SystemExit(f"arm-nav compare: {problem}")
    written = written_files(args, say=True)
    env = gym.make("TwoLinkArmObstacles-v0")
    sets, env_kwargs, file_set = _scenario_sets(args, env.unwrapped.params)
    models: dict[Path, Any] = {}
    comparison = Comparison(
        policies=_named_policies(args.policy, env, models),
        policy_specs=list(args.policy),
        sets=sets,
        env_kwargs=env_kwargs,
        families=list(args.family),
        seed=args.seed,
        scenario_file=None if args.scenarios is None else str(args.scenarios),
        file_set=file_set,
        batch_size=args.batch_size,
        progress=not args.no_progress,
        command=shlex.join(["arm-nav", *argv]),
        address=args.address,
        models=models,
    )
    with output_folder(args.out, args.force) as out:
        results, contradictions = _run_and_write(comparison, env, out, written, args.videos)
    print(f"\nwrote {args.out}/: {', '.join(written)}")
    if contradictions:  # after the files are written: they are the evidence
        raise SystemExit(
            f"arm-nav compare: {len(contradictions)} episode(s) succeeded on scenarios the planner proved "
            f"unsolvable, a bug in the proof or in the env: {', '.join(contradictions[:10])} "
            f"(rows of {args.out}/episodes.csv with verdict 'unsolvable' and outcome 'success')"
        )
    return results


def _named_policies(specs: list[str], env: Any, loaded: dict[Path, Any]) -> dict[str, Any]:
    """The ``--policy`` values built for ``env``, by name; two with one name are refused. ``loaded``: the
    SB3 models loaded so far, by path; each is loaded once (``ppo`` and ``ppo+filter`` share one)."""
    policies: dict[str, Any] = {}
    for spec in specs:
        name, policy = make_policy(spec, env, loaded)
        if name in policies:
            raise SystemExit(
                f"arm-nav compare: two policies are named {name!r} (--policy {spec}); give each a distinct one"
            )
        policies[name] = policy
    return policies


def _scenario_sets(
    args: argparse.Namespace, params: Any
) -> tuple[dict[str, list[Any]], dict[str, dict[str, Any]], str | None]:
    """``(sets, env_kwargs, file_set)``: the presets, each family's seeded draw and the scenario file's set
    (checked against the arm), and the env arguments of the sets beyond Assumption 1."""
    import arm_nav_env
    from arm_nav_env.scenario import family, family_rng

    sets: dict[str, list[Any]] = {name: [arm_nav_env.PRESETS[name]] for name in PRESET_SETS}
    env_kwargs: dict[str, dict[str, Any]] = {}
    for name in args.family:
        sets[name] = params.draw([name] * args.episodes, family_rng(args.seed, name))
        if not family(name).assumption_1:
            env_kwargs[name] = {"enforce_assumption_1": False}
    if args.scenarios is None:
        return sets, env_kwargs, None
    file_set = Path(args.scenarios).stem
    if file_set in sets:  # a file named like a preset or a family must not replace its row
        file_set = f"{file_set} (file)"
    sets[file_set], lifted = _scenario_file(args.scenarios, params)
    if lifted:
        env_kwargs[file_set] = {"enforce_assumption_1": False}
        print(f"{args.scenarios}: obstacles within link 1's reach; this set runs with Assumption 1 lifted")
    return sets, env_kwargs, file_set


def _scenario_file(path: str, params: Any) -> tuple[list[Any], bool]:
    """The scenarios of a file, each checked against the arm, and whether any lifts Assumption 1."""
    from arm_nav_env.scenario import in_link1_reach, read_scenario_file

    try:
        scenarios = read_scenario_file(path)
        # A file of scenarios beyond Assumption 1 (arm-nav scenarios --family unassumed) runs with it lifted.
        lifted = any(in_link1_reach(obstacle, params.l1) for s in scenarios for obstacle in s.obstacles)
        checker = dataclasses.replace(params, enforce_assumption_1=False) if lifted else params
        for index, scenario in enumerate(scenarios):
            checker.resolve(scenario, where=f"scenario file {path}: scenarios[{index}]")
    except ValueError as error:
        raise SystemExit(f"arm-nav compare: {error}") from None
    return scenarios, lifted


def _plan_ceiling(
    comparison: Comparison, planner: Any
) -> tuple[dict[str, dict[str, Any]], dict[str, list[Any]]]:
    """Plan every scenario once: per set the ceiling's summary and each scenario's plan; the plans are
    shared with the policies that follow them."""
    from arm_nav_baselines.certificate import VERDICTS

    ceiling: dict[str, dict[str, Any]] = {}
    planned: dict[str, list[Any]] = {}
    for set_name, scenarios in comparison.sets.items():
        began = time.perf_counter()
        plans = planner.plan_all(scenarios)
        seconds = time.perf_counter() - began
        planned[set_name] = plans
        for policy in comparison.policies.values():
            share = getattr(policy, "share_plans", None)
            if share is not None:
                share(scenarios, plans)
        solvable = [plan for plan in plans if plan.solvable]
        times = [plan.optimal_time for plan in solvable]
        gaps = [plan.optimal_time / plan.lower_bound - 1.0 for plan in solvable if plan.lower_bound > 0]
        ceiling[set_name] = {
            "scenarios": len(plans),
            **{verdict: sum(plan.verdict == verdict for plan in plans) for verdict in VERDICTS},
            "planning_seconds_per_scenario": seconds / len(plans),
            "optimal_time_median": float(np.median(times)) if times else math.nan,
            "optimal_time_p90": float(np.quantile(times, 0.9)) if times else math.nan,
            "bracket_gap_median": float(np.median(gaps)) if gaps else math.nan,
            "bracket_gap_p90": float(np.quantile(gaps, 0.9)) if gaps else math.nan,
        }
    return ceiling, planned


@dataclasses.dataclass(frozen=True)
class Batch:
    """Scenarios the harness steps together (:func:`arm_nav_harness.evaluation.run_episodes`): consecutive
    sets that share env arguments, in order."""

    parts: list[tuple[str, int]]
    """``(set name, scenarios)`` of each slice, in order."""
    scenarios: list[Any]
    env_kwargs: dict[str, Any] | None


def batches(comparison: Comparison) -> list[Batch]:
    """The batches every policy runs, locally and on a cluster alike (so each episode runs the same way
    in both): the sets with the same env arguments one after another, cut every ``batch_size``
    scenarios. Few large batches rather than one per set: the tail of a batch, where a handful of long
    episodes run on, costs each policy call about the same whatever the batch."""
    groups: dict[str, list[str]] = {}
    for set_name in comparison.sets:
        kwargs = comparison.env_kwargs.get(set_name)
        groups.setdefault(json.dumps(kwargs, sort_keys=True), []).append(set_name)
    out: list[Batch] = []
    for names in groups.values():
        labelled = [(name, scenario) for name in names for scenario in comparison.sets[name]]
        kwargs = comparison.env_kwargs.get(names[0])
        for first in range(0, len(labelled), comparison.batch_size):
            chunk = labelled[first : first + comparison.batch_size]
            parts: list[tuple[str, int]] = []
            for name, _ in chunk:
                if parts and parts[-1][0] == name:
                    parts[-1] = (name, parts[-1][1] + 1)
                else:
                    parts.append((name, 1))
            out.append(Batch(parts, [scenario for _, scenario in chunk], kwargs))
    return out


def split_runs(batch: Batch, results: list[Any], runs: dict[tuple[str, str], list[Any]], policy: str) -> None:
    """Append a batch's episode results to ``runs[(policy, set)]``, set by set."""
    first = 0
    for set_name, count in batch.parts:
        runs.setdefault((policy, set_name), []).extend(results[first : first + count])
        first += count


def run_policy(
    policy_name: str, policy: Any, work: list[Batch], progress: Any, *, single_threaded: bool = False
) -> dict[tuple[str, str], list[Any]]:
    """One policy's episodes on every batch of ``work``, by ``(policy, set)``; ``single_threaded``: numba's
    and torch's threads held to one (a process beside others on a few cores); neither changes a result."""
    from arm_nav_harness.evaluation import run_episodes

    if single_threaded:
        import numba

        numba.set_num_threads(1)
        if "torch" in sys.modules:  # loaded with the policy, if it has a network
            sys.modules["torch"].set_num_threads(1)
    runs: dict[tuple[str, str], list[Any]] = {}
    for batch in work:
        results = run_episodes(
            policy, batch.scenarios, env_kwargs=batch.env_kwargs, batch_size=len(batch.scenarios),
            progress=progress,
        )  # fmt: skip
        split_runs(batch, results, runs, policy_name)
    return runs


def _expected_cost(policy: Any) -> int:
    """A rank of how long a policy's episodes take, for the order processes take them in (never a result)."""
    from arm_nav_baselines import SafetyFilter

    inner = policy.policy if isinstance(policy, SafetyFilter) else policy
    return 2 * isinstance(policy, SafetyFilter) + (type(inner).__module__.startswith("arm_nav_train"))


def _stop_workers(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """End ``pool``'s processes now, whatever they run (Python 3.14's ``terminate_workers``; before it,
    the processes the executor keeps)."""
    terminate = getattr(pool, "terminate_workers", None)
    if terminate is not None:
        terminate()
        return
    for process in list(getattr(pool, "_processes", {}).values()):
        process.terminate()


def _picklable(policy: Any) -> bool:
    """Whether ``policy`` can be sent to another process."""
    try:
        pickle.dumps(policy)
    except Exception:  # pickling raises whatever a member's __reduce__ raises
        return False
    return True


def in_set_order(
    comparison: Comparison, runs: dict[tuple[str, str], list[Any]]
) -> dict[tuple[str, str], list[Any]]:
    """``runs`` by policy, then set, in the comparison's order (as the tables and ``episodes.csv`` list them)."""
    return {(p, s): runs.get((p, s), []) for p in comparison.policies for s in comparison.sets}


def _run_policies(
    comparison: Comparison, planned: dict[str, list[Any]]
) -> tuple[dict[str, dict[str, Any]], list[dict[str, Any]], dict[str, Any] | None]:
    """Every policy on every set: the summaries by policy and set, one row per episode, and where the
    episodes ran when a Ray cluster ran them."""
    from arm_nav_harness.evaluation import results_as_dicts, summarize

    total = len(comparison.policies) * sum(len(s) for s in comparison.sets.values())
    progress = _progress_bar(total, enabled=comparison.progress)
    placement = None
    if comparison.address is None:
        runs: dict[tuple[str, str], list[Any]] = {}
        work = batches(comparison)
        processes = min(POLICY_PROCESSES, os.cpu_count() or 1, len(comparison.policies))
        if processes == 1 or sum(len(batch.scenarios) for batch in work) < PROCESSES_MIN_EPISODES:
            for policy_name, policy in comparison.policies.items():
                runs.update(run_policy(policy_name, policy, work, progress.update))
        else:
            # Policies side by side in processes of their own: a batch's long tail runs on one core, and
            # a policy's steps are Python glue around compiled kernels, which threads would serialise on
            # the GIL. Each episode runs as it does in this process (tests/test_compare.py). The likely
            # longest first (a filter adds its own work to its policy's, a network is the costliest).
            context = multiprocessing.get_context("spawn")  # never fork a process with threads running
            ordered = sorted(comparison.policies.items(), key=lambda named: -_expected_cost(named[1]))
            # A policy that cannot travel to a process (a model whose zip holds a lambda) runs here meanwhile.
            staying = [(name, policy) for name, policy in ordered if not _picklable(policy)]
            kept = {name for name, _ in staying}
            pool = concurrent.futures.ProcessPoolExecutor(processes, mp_context=context)
            try:
                futures = [
                    pool.submit(run_policy, policy_name, policy, work, None, single_threaded=True)
                    for policy_name, policy in ordered
                    if policy_name not in kept
                ]
                for policy_name, policy in staying:
                    runs.update(run_policy(policy_name, policy, work, progress.update))
                for future in concurrent.futures.as_completed(futures):
                    runs.update(future.result())
                    progress.update(sum(len(batch.scenarios) for batch in work))
            except BaseException:  # an interrupt or an error: no policy runs on, none waiting starts
                _stop_workers(pool)
                raise
            finally:
                pool.shutdown(cancel_futures=True)
        runs = in_set_order(comparison, runs)
    else:
        from arm_nav_app.distributed import run_on_cluster

        runs, placement = run_on_cluster(comparison, progress.update)
    results: dict[str, dict[str, Any]] = {}
    episodes: list[dict[str, Any]] = []
    for (policy_name, set_name), policy_runs in runs.items():
        plans = planned[set_name]
        results.setdefault(policy_name, {})[set_name] = summarize(
            policy_runs, [plan.optimal_time for plan in plans], [plan.lower_bound for plan in plans]
        )
        for index, row in enumerate(results_as_dicts(policy_runs)):
            plan = plans[index]
            episodes.append(
                {
                    "policy": policy_name,
                    "set": set_name,
                    "index": index,
                    **row,
                    "verdict": plan.verdict,
                    "optimal_time_lower": plan.lower_bound,
                    "optimal_time_upper": plan.optimal_time,
                }
            )
    progress.close()
    return results, episodes, placement


def _metadata(comparison: Comparison, planner: Any) -> dict[str, Any]:
    """What ``results.json`` records of how the results were made."""
    family = set(comparison.families)
    return {
        "sets": {
            name: {
                "episodes": len(scenarios),
                "family": name if name in family else None,
                "seed": comparison.seed if name in family else None,
                "file": comparison.scenario_file if name == comparison.file_set else None,
                "enforce_assumption_1": name not in comparison.env_kwargs,
            }
            for name, scenarios in comparison.sets.items()
        },
        "policies": {
            name: _described(spec, policy)
            for (name, policy), spec in zip(comparison.policies.items(), comparison.policy_specs, strict=True)
        },
        "planner": repr(planner),
        "command": comparison.command,
    }


def _run_and_write(
    comparison: Comparison, env: Any, out: Path, written: list[str], videos: int
) -> tuple[dict[str, Any], list[str]]:
    """Plan, run, print the table and write every file of ``written`` into ``out``; the results, and the
    episodes (``policy/set/index``) that succeeded where the planner proved no motion can."""
    from arm_nav_baselines import Planner

    planner = Planner.from_env(env)
    ceiling, planned = _plan_ceiling(comparison, planner)
    sets = comparison.sets
    video_set = comparison.families[0] if comparison.families else comparison.file_set
    videos_written = None
    if "videos" in written:
        # In a thread while the episodes run: those leave a core mostly idle (their batches' long tails run
        # on one), and the encoder is a process of its own. Its policies are its own (a filter's or the
        # random policy's state is not shared between threads), following the plans just made.
        video_policies = _named_policies(comparison.policy_specs[:2], env, comparison.models)
        for policy in video_policies.values():
            if (share := getattr(policy, "share_plans", None)) is not None:
                for name in ("paper-ex2", video_set):
                    if name in planned:
                        share(sets[name], planned[name])
        videos_written = BackgroundVideos(
            video_policies, sets.get(video_set, []), videos, out, sets, video_set or ""
        )
    try:
        return _run_and_write_tables(comparison, planner, ceiling, planned, out, written, videos_written)
    except BaseException:  # an interrupt too: the thread must be done before the caller removes `out`
        if videos_written is not None and not videos_written.stop():
            print(
                f"the video thread did not stop within {STOP_WAIT_S:.0f} s; ending without it",
                file=sys.stderr,
            )
        raise


def _run_and_write_tables(
    comparison: Comparison, planner: Any, ceiling: dict[str, Any], planned: dict[str, list[Any]], out: Path,
    written: list[str], videos_written: Any,
) -> tuple[dict[str, Any], list[str]]:  # fmt: skip
    """The episodes, the tables and the chart, then the videos' thread finished; see :func:`_run_and_write`."""
    from arm_nav_baselines.certificate import UNSOLVABLE
    from arm_nav_harness.outputs import write_text

    sets = comparison.sets
    results, episodes, placement = _run_policies(comparison, planned)
    table = markdown_table(results, ceiling)
    print(table)
    meta = _metadata(comparison, planner)
    if placement is not None:
        meta["cluster"] = placement
    body = {"meta": meta, "ceiling": ceiling, "results": results}
    write_text(out / "results.json", json.dumps(body, indent=1, default=json_default) + "\n", force=True)
    write_text(out / "results.csv", summary_csv(results), force=True)
    write_text(out / "episodes.csv", csv_text(episodes), force=True)
    write_text(out / "table.md", table + "\n", force=True)
    if "outcomes.png" in written:
        chart_sets = [name for name in sets if name not in PRESET_SETS]
        bar_chart(results, chart_sets or list(sets), out / "outcomes.png")
    if videos_written is not None:
        videos_written.result()  # its error, if any, is raised here
    contradictions = [
        f"{e['policy']}/{e['set']}/{e['index']}"
        for e in episodes
        if e["verdict"] == UNSOLVABLE and e["outcome"] == "success"
    ]
    return results, contradictions


def written_files(args: argparse.Namespace, say: bool = False) -> list[str]:
    """What a run writes: the tables always, the figure with the ``plot`` extra, videos (``--videos``) with
    ``render`` and ``video``; with ``say``, one line names each part left out and the extra it needs."""
    from arm_nav_env.extras import needs_message

    files = ["results.json", "results.csv", "episodes.csv", "table.md"]
    optional = [("outcomes.png", ("plot",), True), ("videos", ("render", "video"), args.videos > 0)]
    for name, extras, wanted in optional:
        if not wanted:
            continue
        message = next((m for extra in extras if (m := needs_message(extra, name)) is not None), None)
        if message is None:
            files.append(name)
        elif say:
            print(
                f"arm-nav compare: left out {message.replace(' needs ', ': it needs ', 1)}", file=sys.stderr
            )
    return files


def _described(spec: str, policy: Any) -> str:
    """What ``results.json`` records of a policy: a model's path, else its parameters (``repr``)."""
    from arm_nav_app.policies import FILTER_SUFFIX, SHIPPED_GATED, SHIPPED_MODELS, shipped_gate, shipped_model

    base = spec.removesuffix(FILTER_SUFFIX)
    suffix = spec[len(base) :]
    if base in SHIPPED_MODELS:
        return str(shipped_model(base)) + suffix
    if base in SHIPPED_GATED:
        return f"{shipped_model(SHIPPED_GATED[base])} behind the gate {shipped_gate()}{suffix}"
    return spec if Path(base).exists() else repr(policy)


class _NoProgress:
    def update(self, _n: int = 1) -> None: ...

    def close(self) -> None: ...


def _progress_bar(total: int, enabled: bool) -> Any:
    if not enabled:
        return _NoProgress()
    try:
        from tqdm import tqdm
    except ImportError:
        return _NoProgress()
    return tqdm(total=total, unit="episode", desc="compare", file=sys.stderr)
