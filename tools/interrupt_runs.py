"""Interrupt many `arm-nav compare` runs at chance moments and count how each one ended.

    python tools/interrupt_runs.py [--runs 200] [--parallel 5] [--seed 0]
    PYTHONPATH=/path/to/another/checkout python tools/interrupt_runs.py   # that checkout's code instead

A measurement for the promise that an interrupted run ends at once and leaves the previous results as they
were, looked for where it is weakest: several runs at a time (a loaded machine moves every race), SIGINT or
SIGTERM drawn at random, sent a random delay after the tables are written, while the video thread renders and
encodes beside the main thread. Each run's output folder holds one earlier file; a run is ``stopped`` when it
exits with 130 / 143 and leaves that file alone with nothing hidden beside it. A run that has not exited
``--timeout`` seconds after its signal is ``hung``: it gets SIGABRT, and the Python stacks that faulthandler
prints are shown. The suite's own interrupt test is one such run; this is the same at scale.
"""

from __future__ import annotations

import argparse
import collections
import concurrent.futures
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RUN = [
    "compare", "--policy", "lyapunov", "--family", "random", "--episodes", "3", "--videos", "1",
    "--no-progress", "--batch-size", "8",
]  # fmt: skip
DELAYS_S = (0.0, 0.01, 0.1, 0.5, 0.8, 1.0, 1.5, 2.5)
"""After the tables appear: from the main thread's last writes to the middle of the video's encoding."""
PREVIOUS = b"the results of an earlier run\n"


def interrupted_run(index: int, seed: int, timeout: float) -> tuple[str, str]:
    """One run, interrupted: ``(how it ended, what it printed if that is not "stopped")``."""
    chance = random.Random(seed * 100_003 + index)
    delay, signum = chance.choice(DELAYS_S), chance.choice((signal.SIGINT, signal.SIGTERM))
    scratch = Path(tempfile.mkdtemp(prefix="interrupt-runs-"))
    out = scratch / "out"
    out.mkdir()
    (out / "previous.txt").write_bytes(PREVIOUS)
    command = [
        sys.executable,
        "-X",
        "faulthandler",
        "-m",
        "arm_nav_app.cli",
        *RUN,
        "--out",
        str(out),
        "--force",
    ]
    # Run from the scratch folder, so that the code measured is the installed one or PYTHONPATH's, never the
    # working folder's.
    process = subprocess.Popen(
        command, cwd=scratch, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + 300
        while not list(scratch.glob(".out.building-*/results.json")):
            if process.poll() is not None or time.monotonic() > deadline:
                return "ended before its tables", process.communicate()[1][-2000:]
            time.sleep(0.02)
        time.sleep(delay)
        process.send_signal(signum)
        try:
            _, stderr = process.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            process.send_signal(signal.SIGABRT)  # faulthandler prints every thread's stack
            try:
                stacks = process.communicate(timeout=30)[1]
            except subprocess.TimeoutExpired:
                process.kill()
                stacks = process.communicate()[1]
            return f"hung after {signum.name}", stacks[-6000:]
        files = {p.name: p.read_bytes() for p in out.iterdir()} if out.is_dir() else {}
        strays = sorted(p.name for p in scratch.iterdir() if p.name.startswith("."))
        if process.returncode in (0, -signum) and "results.json" in files:
            return "finished before its signal", ""
        if process.returncode == 128 + signum and files == {"previous.txt": PREVIOUS} and not strays:
            return "stopped", ""
        what = f"exit {process.returncode} after {signum.name} at +{delay} s; files {sorted(files)}, strays {strays}"
        return what, stderr[-3000:]
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        shutil.rmtree(scratch, ignore_errors=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--parallel", type=int, default=5, help="runs at a time (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="draws each run's signal and delay (default 0)")
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds after the signal (default 60)")
    args = parser.parse_args()
    if args.runs < 1 or args.parallel < 1 or args.timeout <= 0:
        parser.error("--runs and --parallel must be at least 1 and --timeout positive")
    started = time.monotonic()
    counts: collections.Counter[str] = collections.Counter()
    with concurrent.futures.ThreadPoolExecutor(args.parallel) as runs:
        futures = [runs.submit(interrupted_run, i, args.seed, args.timeout) for i in range(args.runs)]
        for future in concurrent.futures.as_completed(futures):
            outcome, printed = future.result()
            counts[outcome.split(";")[0]] += 1
            if outcome != "stopped" and outcome != "finished before its signal":
                print(f"--- {outcome}\n{printed}", flush=True)
    print(f"{args.runs} interrupted runs, {args.parallel} at a time, in {time.monotonic() - started:.0f} s")
    for outcome, count in counts.most_common():
        print(f"{count:5d}  {outcome}")
    sys.exit(0 if set(counts) <= {"stopped", "finished before its signal"} else 1)


if __name__ == "__main__":
    main()
