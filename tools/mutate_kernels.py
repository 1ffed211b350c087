"""Mutation-test the compiled kernels: mutmut on a copy of the tree whose kernels run as Python.

    python tools/mutate_kernels.py [--keep DIR]

mutmut leaves decorated functions alone, so it never reached an ``@njit`` kernel. This copies the
tracked files to a scratch folder, removes the ``@njit(...)`` lines of the files ``[tool.mutmut]``
mutates (with ``NUMBA_DISABLE_JIT=1`` numba returns the Python function anyway, so the code that runs
is the same), compiles the broadcasting ufuncs into the copy's cache (numba cannot build them with the
JIT off), and runs ``mutmut run`` there with the JIT off. It prints the counts and every survivor
(``cd DIR && mutmut show NAME`` shows one).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]
DECORATOR = re.compile(r"^@njit\(.*\)\s*(#.*)?$")


def stripped_copy(folder: Path) -> list[str]:
    """Copy the tracked files into ``folder``; strip ``@njit`` lines from the mutated files; their names."""
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True)
    for name in tracked.stdout.splitlines():
        target = folder / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if (ROOT / name).is_file():
            shutil.copy2(ROOT / name, target)
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["mutmut"]
    for name in config["only_mutate"]:
        path = folder / name
        lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
        path.write_text(
            "".join(line for line in lines if not DECORATOR.match(line.strip())), encoding="utf-8"
        )
    return config["only_mutate"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--keep", type=Path, default=None, help="scratch folder to use and keep")
    args = parser.parse_args()
    folder = args.keep or Path(tempfile.mkdtemp(prefix="arm-nav-mutants-"))
    folder.mkdir(parents=True, exist_ok=True)
    files = stripped_copy(folder)
    print(f"mutating {', '.join(files)} in {folder} (numba's JIT off)", flush=True)
    # numba cannot build the broadcasting ufuncs (geometry, kinematics) with the JIT off: compile them into
    # the copy's cache first, with it on.
    warm = {**os.environ, "NUMBA_DISABLE_JIT": "0", "PYTHONPATH": str(folder)}
    prepare = (
        "import arm_nav_env; from arm_nav_env.compiled import compile_lazy_ufuncs; compile_lazy_ufuncs()"
    )
    subprocess.run([sys.executable, "-c", prepare], cwd=folder, env=warm, check=True)
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1", "PYTHONPATH": str(folder)}
    mutmut = [sys.executable, "-m", "mutmut"]

    subprocess.run([*mutmut, "run"], cwd=folder, env=env, check=False)
    results = subprocess.run([*mutmut, "results", "--all", "true"], cwd=folder, env=env, capture_output=True,
                             text=True, check=False).stdout  # fmt: skip
    statuses = [line.rsplit(": ", 1)[-1] for line in results.splitlines() if ": " in line]
    counts = {status: statuses.count(status) for status in sorted(set(statuses))}
    detected = counts.get("killed", 0) + counts.get("timeout", 0)
    print(
        f"\n{counts}; killed or timed out: {detected} of {len(statuses)} = {detected / max(len(statuses), 1):.1%}"
    )
    for line in results.splitlines():
        if line.endswith(": survived"):
            print(line.strip())


if __name__ == "__main__":
    main()
