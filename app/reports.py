"""The comparison's reports: the Markdown table, CSV and JSON rows, and the outcome chart."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

RATE_KEYS = ("success", "collision", "singularity", "timeout")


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


def markdown_table(results: dict[str, dict[str, Any]]) -> str:
    """One row per scenario set and policy; rates in % with 95% Wilson intervals."""
    header = (
        "| scenarios | policy | episodes | success % | collision % | singularity % | timeout % | "
        "time to target (s) | path length (m) | smallest clearance (m) | cost (steps) | mean ‖a‖ |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|"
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


def bar_chart(results: dict[str, dict[str, Any]], set_name: str, path: Path) -> None:
    """Outcome rates per policy on ``set_name`` with their intervals, as a PNG at ``path``."""
    from arm_nav_env.plotting import plt, save_figure

    fig, ax = plt.subplots(figsize=(7, 3.6), dpi=110)
    width = 0.8 / len(results)
    x = np.arange(len(RATE_KEYS))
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
            capsize=3,
            label=policy_name,
        )
    ax.set_xticks(x, RATE_KEYS)
    ax.set_ylabel("% of episodes (95% Wilson CI)")
    ax.set_title(f"Outcomes on {set_name} ({s['episodes']} scenarios)", fontsize=10)
    ax.set_ylim(0, 100)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, force=True)
