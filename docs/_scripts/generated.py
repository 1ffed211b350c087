"""Every generated block of the README and the docs pages, written from the code and the committed results,
never by hand: the env reference (from the env docstrings and the core's declaration), the scenario families,
the results tables (from each results folder's ``results.json``) and the project's layout.

``--write`` puts each block into its file between its markers; ``--check`` exits with status 1 naming every
block that differs (``tests/test_docs.py`` runs the same check); with neither, the blocks are printed.

    python docs/_scripts/generated.py [--write | --check]
"""

from __future__ import annotations

import argparse
import ast
import inspect
import itertools
import json
import math
import re
import sys
from collections.abc import Callable, Sequence
from functools import cache
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("arm_nav_env", "arm_nav_env/core", "arm_nav_harness", "baselines", "train", "arm_nav_app")


def markers(name: str) -> tuple[str, str]:
    """The start and end markers of the block ``name``."""
    return f"<!-- {name}:start (docs/_scripts/generated.py --write) -->", f"<!-- {name}:end -->"


# ---- the project's layout -------------------------------------------------------------------------------


def job(path: Path) -> str:
    """The first sentence of a module's docstring, on one line (RST markup as Markdown)."""
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
    text = " ".join(doc.split("\n\n")[0].split()).replace("``", "`")
    text = re.sub(r":\w+:`~?\.?([^`]+)`", r"`\1`", text)
    return text.replace("|", "\\|")


def rows() -> list[tuple[str, str, str]]:
    """``(module, job, lines)`` per package (its ``__init__``) and module, in the layers' order."""
    found = []
    for package in PACKAGES:
        folder = ROOT / package
        for path in [
            folder / "__init__.py",
            *sorted(p for p in folder.glob("*.py") if p.name != "__init__.py"),
        ]:
            name = f"{package}/" if path.name == "__init__.py" else f"{package}/{path.name}"
            lines = len(path.read_text(encoding="utf-8").splitlines())
            found.append((f"`{name}`", job(path), str(lines)))
    return found


def layout_table() -> str:
    """The Markdown table of :func:`rows`."""
    lines = ["| module | job | lines |", "|---|---|---|"]
    lines += [f"| {module} | {what} | {size} |" for module, what, size in rows()]
    return "\n".join(lines)


# ---- the env reference ----------------------------------------------------------------------------------


def env_reference(env_id: str = "TwoLinkArmObstacles-v0") -> str:
    """Gymnasium's env page: a header table of the spaces and the ``make`` call, then the env's docstring."""
    import gymnasium as gym

    import arm_nav_env  # noqa: F401  (registers the ids)

    env = gym.make(env_id)
    body = inspect.cleandoc(type(env.unwrapped).__doc__ or "")
    env.close()
    return header_table(env_id) + "\n\n" + body


def header_table(env_id: str) -> str:
    """Gymnasium's header table of an env page: the spaces, the ``make`` call, the vector env, the class."""
    import gymnasium as gym

    import arm_nav_env  # noqa: F401  (registers the ids)

    env = gym.make(env_id)
    unwrapped = env.unwrapped
    space = env.observation_space
    observation = (
        f"`Box(low, high, {space.shape}, {space.dtype})`"
        if isinstance(space, gym.spaces.Box)
        else f"`Dict({', '.join(f'{k}: Box({v.shape}, {v.dtype})' for k, v in space.spaces.items())})`"
    )
    header = [
        "| | |",
        "|---|---|",
        f"| Action Space | `{env.action_space}` |",
        f"| Observation Space | {observation} |",
        f'| import | `gymnasium.make("{env_id}")` |',
        f"| Vector env | `{type(gym.make_vec(env_id, 2, vectorization_mode='vector_entry_point').unwrapped).__name__}` "
        f'(`gymnasium.make_vec("{env_id}", N, vectorization_mode="vector_entry_point")`) |',
        f"| Class | `{type(unwrapped).__module__}.{type(unwrapped).__name__}` |",
    ]
    env.close()
    return "\n".join(header)


# ---- scenario families ----------------------------------------------------------------------------------


def families_table() -> str:
    """The scenario families: name, rules, what differs from ``random``, Assumption 1."""
    from arm_nav_env.scenario import FAMILIES

    lines = ["| family | obstacles | differs from `random` in | Assumption 1 |", "|---|---|---|---|"]
    for family in FAMILIES.values():
        changes = ", ".join(f"`{k}={v!r}`" for k, v in family.changes.items()) or "—"
        rule = "honoured" if family.assumption_1 else "lifted (`enforce_assumption_1=False`)"
        lines.append(
            f"| `{family.name}` | {family.description.replace('|', chr(92) + '|')} | {changes} | {rule} |"
        )
    return "\n".join(lines)


# ---- results --------------------------------------------------------------------------------------------


@cache
def results(folder: str) -> dict[str, Any]:
    """``docs/<folder>/results.json``, as ``arm-nav compare`` wrote it."""
    return json.loads((ROOT / "docs" / folder / "results.json").read_text(encoding="utf-8"))


def _percent(metric: dict[str, float] | None, interval: bool = True) -> str:
    if metric is None or not math.isfinite(metric["value"]):
        return "—"
    digits = 2 if 0 < 100 * metric["high"] < 1 else 1  # 0 of 10,000 has the interval [0, 0.04]
    value = f"{100 * metric['value']:.1f}"
    return f"{value} [{100 * metric['low']:.1f}, {100 * metric['high']:.{digits}f}]" if interval else value


def _ratio(metric: dict[str, float] | None) -> str:
    return "—" if metric is None or not math.isfinite(metric["value"]) else f"{metric['value']:.2f}"


def outcome_table(folder: str) -> str:
    """The whole ``table.md`` that ``arm-nav compare`` writes beside ``results.json``."""
    from arm_nav_app.reports import markdown_table

    data = results(folder)
    return markdown_table(data["results"], data["ceiling"])


def family_sets(data: dict[str, Any]) -> list[str]:
    """The scenario families a run's results hold, in the order of ``FAMILIES`` (the presets left out)."""
    from arm_nav_env.scenario import FAMILIES

    return [name for name in FAMILIES if name in data["ceiling"]]


def ceiling_table(folder: str, sets: Sequence[str] | None = None) -> str:
    """Per family and policy: success among solvable scenarios and collisions (%, 95% intervals; also apart
    on the solvable scenarios and on those without a planned path, where the results record them), stalls,
    time over the planner's optimal time (median, p90) and the filter's share of changed steps."""
    from arm_nav_app.reports import interventions_cell

    data = results(folder)
    sets = family_sets(data) if sets is None else sets
    lines = [
        "| family (solvable / scenarios) | policy | success among solvable % | collision % | "
        "collision % on solvable | on unsolvable | stalled % | time / optimal: median | p90 | "
        "filter interventions % |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for set_name in sets:
        ceiling = data["ceiling"][set_name]
        label = f"{set_name} ({ceiling['solvable']:,} / {ceiling['scenarios']:,})"
        for policy, per_set in data["results"].items():
            s = per_set[set_name]
            interventions = interventions_cell(s)
            lines.append(
                f"| {label} | {policy} | {_percent(s['success_among_solvable_rate'])} | "
                f"{_percent(s['collision_rate'])} | {_percent(s.get('collision_on_solvable_rate'))} | "
                f"{_percent(s.get('collision_on_unsolvable_rate'))} | {_percent(s['stalled_rate'], interval=False)} | "
                f"{_ratio(s.get('time_ratio_median'))} | {_ratio(s.get('time_ratio_p90'))} | {interventions} |"
            )
            label = ""
    return "\n".join(lines)


def verdict_table(folder: str, sets: Sequence[str] | None = None) -> str:
    """Per family: the planner's verdicts (undecided as a share too), the bracket's gap over the solvable
    scenarios, planning time, and the successes of all policies where no path was planned (unsolvable or
    undecided)."""
    data = results(folder)
    sets = family_sets(data) if sets is None else sets
    lines = [
        "| family | scenarios | solvable | unsolvable (proved) | undecided | undecided % | "
        "bracket gap: median % | p90 % | planning ms / scenario | successes with no planned path |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for set_name in sets:
        c = data["ceiling"][set_name]
        wrong = sum(per_set[set_name]["success_on_unsolvable_count"] for per_set in data["results"].values())
        lines.append(
            f"| {set_name} | {c['scenarios']:,} | {c['solvable']:,} | {c['unsolvable']:,} | {c['undecided']:,} | "
            f"{100 * c['undecided'] / c['scenarios']:.2f} | {100 * c['bracket_gap_median']:.2f} | "
            f"{100 * c['bracket_gap_p90']:.2f} | {1000 * c['planning_seconds_per_scenario']:.1f} | {wrong} |"
        )
    return "\n".join(lines)


def recheck_table(earlier: str, now: str, set_name: str, policies: dict[str, str]) -> str:
    """Per policy, one set run twice: successes and successes where no path was planned, ``earlier`` (its
    policy names the keys of ``policies``) beside ``now`` (the values), with each run's planner verdicts."""
    before, after = results(earlier), results(now)
    lines = [
        f"| policy (`docs/{earlier}/` → `docs/{now}/`) | successes | successes with no planned path |",
        "|---|---|---|",
    ]
    for old_name, new_name in policies.items():
        old, new = before["results"][old_name][set_name], after["results"][new_name][set_name]
        lines.append(
            f"| `{old_name}` → `{new_name}` | {old['success_count']:,} → {new['success_count']:,} | "
            f"{old['success_on_unsolvable_count']} → {new['success_on_unsolvable_count']} |"
        )
    solvable = [r["ceiling"][set_name]["solvable"] for r in (before, after)]
    lines.append(
        f"| the planner: solvable of {after['ceiling'][set_name]['scenarios']:,} | {solvable[0]:,} → {solvable[1]:,} | |"
    )
    return "\n".join(lines)


def headline_table(folder: str = "compare") -> str:
    """The README's one table: per family, each policy's success among solvable scenarios, collisions and
    median time over the optimal time."""
    data = results(folder)
    policies = list(data["results"])
    lines = [
        "| family (solvable) | " + " | ".join(f"`{p}`" for p in policies) + " |",
        "|---|" + "---|" * len(policies),
    ]
    for set_name in family_sets(data):
        ceiling = data["ceiling"][set_name]
        cells = []
        for policy in policies:
            s = data["results"][policy][set_name]
            cells.append(
                f"{_percent(s['success_among_solvable_rate'], False)} / {_percent(s['collision_rate'], False)}"
                f" / {_ratio(s.get('time_ratio_median'))}×"
            )
        lines.append(
            f"| {set_name} ({ceiling['solvable']}/{ceiling['scenarios']}) | " + " | ".join(cells) + " |"
        )
    return "\n".join(lines)


# ---- the planner's constants ---------------------------------------------------------------------------

PLANNER_CONSTANTS: dict[str, tuple[str, ...]] = {
    "baselines/planner.py": ("JOINT_STAGE_SPARE", "FINE_GRID_DIVISOR", "FINE_GRID_MARGIN"),
    "baselines/proof.py": ("BASE_CELLS", "PROOF_LEVELS", "MAX_MIXED", "PROOF_SLACK"),
    "baselines/channel.py": ("CHANNEL_LEVELS", "SPLIT_WEIGHTS", "MAX_ROUNDS", "MAX_VISITS", "CHAIN_STEP"),
    "baselines/certificate.py": ("LEVELS", "MAX_COMPONENT", "START_REACH"),
}
"""The joint stage's constants the planner's page names, by module."""


def constants(path: Path) -> dict[str, tuple[str, str]]:
    """``name -> (value as written, first paragraph of its docstring)`` for a module's documented constants."""
    text = path.read_text(encoding="utf-8")
    body = ast.parse(text).body
    found = {}
    for node, after in itertools.pairwise(body):
        if (
            isinstance(node, ast.Assign)
            and len(node.targets) == 1
            and isinstance(node.targets[0], ast.Name)
            and isinstance(after, ast.Expr)
            and isinstance(after.value, ast.Constant)
            and isinstance(after.value.value, str)
        ):
            doc = " ".join(after.value.value.split("\n\n")[0].split()).replace("``", "`")
            found[node.targets[0].id] = (ast.get_source_segment(text, node.value) or "", doc)
    return found


def constants_table() -> str:
    """The joint stage's constants: module, name, value and what it sets, from the code."""
    lines = ["| module | constant | value | what it sets |", "|---|---|---|---|"]
    for module, names in PLANNER_CONSTANTS.items():
        documented = constants(ROOT / module)
        for name in names:
            value, doc = documented[name]
            text = re.sub(r":\w+:`~?\.?([^`]+)`", r"`\1`", doc).replace("|", "\\|")
            lines.append(f"| `{module}` | `{name}` | `{value}` | {text} |")
    return "\n".join(lines)


HER_RUNS = {"obstacle-free": "her/obstacle-free", "random": "her/random"}
"""The SAC + HER runs the docs show, by what they trained on: their ``evaluations.csv`` folders under docs/."""


def her_table() -> str:
    """Success and failures on each run's held-out set against timesteps, from its ``evaluations.csv``."""
    import csv

    runs = {}
    for name, folder in HER_RUNS.items():
        with (ROOT / "docs" / folder / "evaluations.csv").open(newline="", encoding="utf-8") as handle:
            runs[name] = {int(row["timesteps"]): row for row in csv.DictReader(handle)}
    header = "| timesteps | " + " | ".join(
        f"{name}: success % | {name}: collision + singularity %" for name in runs
    )
    lines = [header + " |", "|---:|" + "---:|---:|" * len(runs)]
    for steps in sorted(set().union(*runs.values())):
        cells = []
        for rows in runs.values():
            row = rows.get(steps)
            failed = None if row is None else float(row["collision_rate"]) + float(row["singularity_rate"])
            cells += (
                ["—", "—"]
                if row is None
                else [f"{100 * float(row['success_rate']):.1f}", f"{100 * failed:.1f}"]
            )
        lines.append(f"| {steps:,} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def gate_table() -> str:
    """The shipped feasibility gate's record (``train/models/gate/config.json``): its training set, threshold
    and time, and per family of its validation set how often it stops on a solvable scenario and lets one
    without a planned path through."""
    import csv

    config = json.loads((ROOT / "train" / "models" / "gate" / "config.json").read_text(encoding="utf-8"))
    args, resolved = config["args"], config["resolved"]
    lines = [
        f"Trained on {', '.join(f'`{name}`' for name in args['family'])} ({args['train_scenarios']:,} scenarios of "
        f"each family that lifts Assumption 1, {args['train_solvable_scenarios']:,} of each other; seed "
        f"{resolved['train_seed']}), {args['epochs']} epochs; threshold {config['threshold']} chosen on the "
        f"validation set (seed {resolved['validation_seed']}); {resolved['seconds'] / 60:.1f} min on "
        f"{resolved['torch_threads']} threads, {resolved['labelling_seconds'] / 60:.1f} of them labelling with the "
        f"planner. Held out: {', '.join(f'`{name}`' for name in resolved['held_out'])}.",
        "",
        "| validation family | solvable | stops on them % | without a planned path | lets them through % |",
        "|---|---|---|---|---|",
    ]
    for name, rates in config["validation"].items():
        shares = [rates["stops_on_solvable"], rates["passes_unsolvable"]]
        stops, passes = ("—" if v is None or not math.isfinite(v) else f"{100 * v:.2f}" for v in shares)
        lines.append(f"| {name} | {rates['solvable']:,} | {stops} | {rates['unsolvable']:,} | {passes} |")
    lines += [
        "",
        "The curve (`evaluations.csv`: the whole validation set at the threshold 0.5):",
        "",
        "| epoch | seconds | training loss | stops on solvable % | lets through without a planned path % |",
        "|---:|---:|---:|---:|---:|",
    ]
    with (ROOT / "train" / "models" / "gate" / "evaluations.csv").open(
        newline="", encoding="utf-8"
    ) as handle:
        for row in csv.DictReader(handle):
            lines.append(
                f"| {row['epoch']} | {float(row['seconds']):.0f} | {float(row['train_loss']):.4f} | "
                f"{100 * float(row['stops_on_solvable']):.2f} | {100 * float(row['passes_unsolvable']):.2f} |"
            )
    return "\n".join(lines)


# ---- where each block goes ------------------------------------------------------------------------------

BLOCKS: dict[tuple[str, str], Callable[[], str]] = {
    ("README.md", "headline"): headline_table,
    ("docs/env.md", "env-reference"): env_reference,
    ("docs/env.md", "goal-header"): lambda: header_table("TwoLinkArmObstaclesGoal-v0"),
    ("docs/scenarios.md", "families"): families_table,
    ("docs/results.md", "compare-ceiling"): lambda: ceiling_table("compare"),
    ("docs/results.md", "compare-outcomes"): lambda: outcome_table("compare"),
    ("docs/results.md", "ceiling-1000"): lambda: ceiling_table("ceiling-1000"),
    ("docs/results.md", "filter-10000"): lambda: ceiling_table("filter-10000"),
    ("docs/results.md", "learned-1000"): lambda: ceiling_table("learned-1000"),
    ("docs/results.md", "gated-1000"): lambda: ceiling_table("gated-1000"),
    ("docs/results.md", "verdicts-10000"): lambda: verdict_table("compare-10000"),
    ("docs/results.md", "compare-10000"): lambda: ceiling_table("compare-10000"),
    ("docs/results.md", "recheck-10000"): lambda: recheck_table(
        "filter-10000",
        "unassumed-10000",
        "unassumed",
        {"lyapunov": "lyapunov", "ppo": "ppo-plain", "ppo+filter": "ppo-plain+filter"},
    ),
    ("docs/design.md", "layout"): layout_table,
    ("docs/baselines.md", "joint-stage-constants"): constants_table,
    ("docs/integrations.md", "her-curve"): her_table,
    ("docs/training.md", "gate"): gate_table,
}
"""``(file, block name)`` -> the function that writes the block."""


def block(path: Path, name: str) -> str:
    """The block ``name`` as it stands in ``path``."""
    start, end = markers(name)
    text = path.read_text(encoding="utf-8")
    if start not in text or end not in text:
        raise ValueError(f"{path.relative_to(ROOT)} has no block {name!r} (markers {start} … {end})")
    return text.split(start)[1].split(end)[0].strip()


def stale() -> list[str]:
    """``file: block`` for each block that differs from what its function writes."""
    return [
        f"{file}: {name}" for (file, name), write in BLOCKS.items() if block(ROOT / file, name) != write()
    ]


def write_all() -> None:
    """Replace every block with what its function writes."""
    for (file, name), write in BLOCKS.items():
        path = ROOT / file
        start, end = markers(name)
        before, rest = path.read_text(encoding="utf-8").split(start)
        path.write_text(f"{before}{start}\n{write()}\n{end}{rest.split(end)[1]}", encoding="utf-8")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--write", action="store_true", help="replace every generated block")
    mode.add_argument("--check", action="store_true", help="exit 1 if a block differs from what is generated")
    arguments = parser.parse_args()
    if arguments.write:
        write_all()
    elif arguments.check:
        differing = stale()
        if differing:
            sys.exit(
                "stale generated blocks (python docs/_scripts/generated.py --write):\n" + "\n".join(differing)
            )
    else:
        for (file, name), write in BLOCKS.items():
            print(f"## {file}: {name}\n\n{write()}\n")


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    main()
