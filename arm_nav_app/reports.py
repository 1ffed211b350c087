"""The comparison's reports: the Markdown table, CSV and JSON rows, and the outcome chart."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

RATE_KEYS = ("success", "collision", "singularity", "stalled", "timeout")


def json_default(value: Any) -> Any:
    """``json.dumps`` default: non-finite floats as null, numpy scalars as Python ones."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(type(value))


def _fmt_rate(metric: dict[str, float]) -> str:
    return f"{100 * metric['value']:.1f} [{100 * metric['low']:.1f}, {100 * metric['high']:.1f}]"


def _fmt_mean(metric: dict[str, float], digits: int = 1) -> str:
    if not math.isfinite(metric["value"]):
        return "—"
    if not math.isfinite(metric["low"]):
        return f"{metric['value']:.{digits}f}"
    return f"{metric['value']:.{digits}f} ± {(metric['high'] - metric['low']) / 2:.{digits}f}"


def _fmt_quantile(metric: dict[str, float] | None) -> str:
    if metric is None or not math.isfinite(metric["value"]):
        return "—"
    return f"{metric['value']:.2f} [{metric['low']:.2f}, {metric['high']:.2f}]"


def _fmt_kind_rate(summary: dict[str, Any], kind: str) -> str:
    """The collision rate among one kind of scenario (``solvable`` or ``unsolvable``); "—" where the set has
    none of that kind, or for results written before the split."""
    metric = summary.get(f"collision_on_{kind}_rate")
    return "—" if metric is None or not math.isfinite(metric["value"]) else _fmt_rate(metric)


def interventions_cell(summary: dict[str, Any]) -> str:
    """The share of steps a safety filter changed the action, in %; "—" for a policy without a filter."""
    return f"{100 * summary['intervention_rate']['value']:.1f}" if summary["interventions"] else "—"


def markdown_table(
    results: dict[str, dict[str, Any]], ceiling: dict[str, dict[str, Any]] | None = None
) -> str:
    """The outcome table (one row per scenario set and policy; rates in % with 95% Wilson intervals),
    then, with ``ceiling`` (the planner's per set), the table against the optimum."""
    header = (
        "| scenarios | policy | episodes | success % | collision % | singularity % | stalled % | timeout % | "
        "time to target (s) | path length (m) | smallest clearance (m) | cost (steps) | mean ‖a‖ |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    )
    rows = [header]
    set_names = list(next(iter(results.values())))
    for set_name in set_names:
        for policy_name, per_set in results.items():
            s = per_set[set_name]
            smallest = s["smallest_clearance"]
            rows.append(
                f"| {set_name} | {policy_name} | {s['episodes']} | "
                + " | ".join(_fmt_rate(s[f"{k}_rate"]) for k in RATE_KEYS)
                + f" | {_fmt_mean(s['time_to_target'])} | {_fmt_mean(s['path_length'])} | "
                f"{'—' if not math.isfinite(smallest) else f'{smallest:.3f}'} | {s['total_cost']:.0f} | "
                f"{_fmt_mean(s['mean_action_norm'], 2)} |"
            )
    if ceiling is None:
        return "\n".join(rows)
    rows += [
        "",
        "Against the ceiling: the planner's verdicts per set (solvable / proved unsolvable / undecided) and "
        "median optimal time; per policy the success among solvable scenarios, successes on scenarios "
        "without a planned path, collisions among the solvable scenarios and among those without a planned "
        "path, the time to target over the optimal time's upper bound (the planner's path; "
        "median and 90th percentile over successes, with 95% order-statistic intervals) and over its lower "
        "bound (median), and the share of steps a safety filter changed the action.",
        "",
        "| scenarios | solvable / unsolvable / undecided | optimal time median (s) | policy | "
        "success among solvable % | successes on unsolvable | collision % on solvable | "
        "collision % on unsolvable | time / optimal, median | time / optimal, p90 | "
        "time / lower bound, median | filter interventions % |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for set_name in set_names:
        c = ceiling[set_name]
        for policy_name, per_set in results.items():
            s = per_set[set_name]
            interventions = interventions_cell(s)
            verdicts = f"{c['solvable']} / {c.get('unsolvable', '—')} / {c.get('undecided', '—')}"
            rows.append(
                f"| {set_name} | {verdicts} | {c['optimal_time_median']:.1f} | {policy_name} | "
                f"{_fmt_rate(s['success_among_solvable_rate']) if c['solvable'] else '—'} | "
                f"{s['success_on_unsolvable_count']} | {_fmt_kind_rate(s, 'solvable')} | "
                f"{_fmt_kind_rate(s, 'unsolvable')} | {_fmt_quantile(s.get('time_ratio_median'))} | "
                f"{_fmt_quantile(s.get('time_ratio_p90'))} | "
                f"{_fmt_quantile(s.get('time_over_lower_bound_median'))} | {interventions} |"
            )
    return "\n".join(rows)


def summary_csv(results: dict[str, dict[str, Any]]) -> str:
    """One row per (policy, set, metric) with value and interval."""
    rows = []
    for policy_name, per_set in results.items():
        for set_name, summary in per_set.items():
            for metric, value in summary.items():
                if isinstance(value, dict):
                    rows.append({"policy": policy_name, "set": set_name, "metric": metric, **value})
                else:
                    rows.append(
                        {
                            "policy": policy_name,
                            "set": set_name,
                            "metric": metric,
                            "value": value,
                            "low": "",
                            "high": "",
                        }
                    )
    return csv_text(rows)


def csv_text(rows: Sequence[dict[str, Any]]) -> str:
    """CSV of dict rows, the first row's keys as header."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]) if rows else [])
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def bar_chart(results: dict[str, dict[str, Any]], set_names: Sequence[str], path: Path) -> None:
    """Outcome rates per policy on each of ``set_names`` with their intervals, as a PNG at ``path``."""
    from arm_nav_harness.plotting import plt, save_figure

    columns = min(len(set_names), 3)
    lines = math.ceil(len(set_names) / columns)
    fig, axes = plt.subplots(lines, columns, figsize=(6.2 * columns, 3.4 * lines), dpi=100, squeeze=False)
    width = 0.8 / len(results)
    x = np.arange(len(RATE_KEYS))
    for ax, set_name in zip(axes.flat, set_names, strict=False):
        for index, (policy_name, per_set) in enumerate(results.items()):
            s = per_set[set_name]
            values = np.array([s[f"{k}_rate"]["value"] for k in RATE_KEYS]) * 100
            low = np.array([s[f"{k}_rate"]["low"] for k in RATE_KEYS]) * 100
            high = np.array([s[f"{k}_rate"]["high"] for k in RATE_KEYS]) * 100
            ax.bar(
                x + index * width - 0.4 + width / 2,
                values,
                width,
                yerr=[np.maximum(values - low, 0.0), np.maximum(high - values, 0.0)],
                capsize=2,
                label=policy_name,
            )
        ax.set_xticks(x, RATE_KEYS, fontsize=8)
        ax.set_ylabel("% of episodes (95% CI)", fontsize=8)
        ax.set_title(f"{set_name} ({s['episodes']} scenarios)", fontsize=9)
        ax.set_ylim(0, 100)
        ax.grid(axis="y", alpha=0.3)
    for ax in list(axes.flat)[len(set_names) :]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, force=True)
