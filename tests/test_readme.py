"""The README's Python example runs and prints what the README says."""

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def test_readme_python_example_runs():
    text = README.read_text(encoding="utf-8")
    block = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(block, "README.md", "exec"), {})
    reason, time = out.getvalue().split()
    assert reason == "success" and time.startswith("57.49")


def test_ci_runs_the_readme_test_command():
    command = 'python3 -m venv .venv && . .venv/bin/activate && pip install torch==2.13.0 && pip install -e ".[all]" && python -m pytest'
    assert command in README.read_text(encoding="utf-8")
    assert command in (README.parent / ".ci" / "run").read_text(encoding="utf-8")


def test_ci_runs_the_readme_rllib_test_command_on_the_gymnasium_ray_pins():
    command = 'python3 -m venv .venv-rllib && . .venv-rllib/bin/activate && pip install torch==2.13.0 && pip install -e ".[all,rllib]" && python -m pytest'
    assert command in README.read_text(encoding="utf-8")
    assert command in (README.parent / ".ci" / "run").read_text(encoding="utf-8")


def _generator():
    import importlib.util

    spec = importlib.util.spec_from_file_location("generated", README.parent / "docs/_scripts/generated.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    return script


def test_the_design_page_lists_every_module_with_its_docstring_job():
    script = _generator()
    listed = [
        tuple(cell.strip() for cell in line.split(" | ")[:2])
        for line in script.block(README.parent / "docs/design.md", "layout").splitlines()[2:]
    ]
    assert listed == [(f"| {module}", job) for module, job, _ in script.rows()]
    assert (
        "| `arm_nav_env/core/layout.py`",
        script.job(README.parent / "arm_nav_env/core/layout.py"),
    ) in listed


def test_the_env_page_holds_the_declarations_reward_and_info_tables():
    from arm_nav_env.core import tables

    page = _generator().block(README.parent / "docs/env.md", "env-reference")
    assert tables.reward_table() in page and tables.info_table() in page
    assert "| `reward_collision`   | 50" in page  # the default weight, in numbers
