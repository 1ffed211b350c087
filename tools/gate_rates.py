"""How feasibility gates meet the planner's verdicts on seeded family sets: stops on solvable scenarios and
lets through those without a planned path.

    python tools/gate_rates.py train/models/gate runs/gate-raw --family unassumed-wide --family tiny

Each family's set is ``arm-nav compare``'s for the same ``--episodes`` and ``--seed`` (default 1,000 and
2026), labelled by the planner as the gate's training sets are (:func:`arm_nav_train.feasibility.labelled_set`).
A measurement, never a selection: the shipped gate's threshold is chosen by ``arm-nav gate`` on its own
validation set.
"""

from __future__ import annotations

import argparse

from arm_nav_app.compare import RANDOM_SET_SEED
from arm_nav_train.feasibility import HELD_OUT, labelled_set, load_gate, rates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("gates", nargs="+", help="gate folders (gate.pt beside config.json)")
    parser.add_argument(
        "--family", action="append", default=None, help=f"repeatable (default: {' '.join(HELD_OUT)})"
    )
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=RANDOM_SET_SEED)
    args = parser.parse_args()
    families = args.family or list(HELD_OUT)
    gates = {folder: load_gate(folder) for folder in args.gates}
    print(
        "| family | gate | threshold | solvable | stops on them % | without a planned path | lets them through % |"
    )
    print("|---|---|---|---|---|---|---|")
    for name in families:
        labelled = labelled_set([name], [args.episodes], args.seed)
        for folder, gate in gates.items():
            r = rates(gate.stops(labelled.observations), labelled.no_path)
            cells = [
                f"{100 * r[key]:.2f}" if r[key] == r[key] else "—"
                for key in ("stops_on_solvable", "passes_unsolvable")
            ]
            print(
                f"| {name} | {folder} | {gate.threshold} | {r['solvable']:,} | {cells[0]} | {r['unsolvable']:,} | {cells[1]} |"
            )


if __name__ == "__main__":
    main()
