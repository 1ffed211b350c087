"""Spread of the PPO learning test's probe over seeds and torch thread counts.

    python benchmarks/learning_test_spread.py [--seeds 10] [--threads 1 2 4]

Runs the test's own training (``tests/test_sb3_adapter.py::train_briefly``) and
prints the cosine and covered fraction before and after, so the margins of its
thresholds (cosine > 0.8, covered > 0.15) can be re-measured. Needs the
``train`` and ``dev`` extras.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from test_sb3_adapter import train_briefly


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2, 4])
    parser.add_argument(
        "--progress", type=float, default=1.0, help="progress weight; -1 for the negative control"
    )
    args = parser.parse_args()
    print("| kind | threads | seed | cosine before | cosine after | covered before | covered after |")
    print("|---|---|---|---|---|---|---|")
    for seed in range(args.seeds):
        for threads in args.threads:
            torch.set_num_threads(threads)
            for kind in ("native", "dummy"):
                (cos_0, cov_0), (cos_1, cov_1) = train_briefly(kind, progress=args.progress, seed=seed)
                print(
                    f"| {kind} | {threads} | {seed} | {cos_0:.3f} | {cos_1:.3f} | {cov_0:.3f} | {cov_1:.3f} |"
                )


if __name__ == "__main__":
    main()
