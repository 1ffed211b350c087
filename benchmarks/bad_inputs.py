"""The hostile-user table: bad inputs by family, each classified as a clean error, a traceback (or hang),
silently wrong (accepted, or a wrong answer), or lost (something a user wrote gone, or a folder left behind).

Runs on any commit of the project (it uses only the public API and the command lines), so the same table
can be printed before and after a change::

    python benchmarks/bad_inputs.py            # the table, in Markdown
    python benchmarks/bad_inputs.py --cases    # every case and its verdict

Command-line cases run as subprocesses (a traceback is read from stderr; a run past its time limit is a
hang); the API cases run here. ``clean`` means a ``ValueError`` (or ``SystemExit``) whose message names what
was wrong, in one line, with nothing created.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
import sys
import tempfile
import traceback
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import numpy as np

CLEAN, TRACEBACK, WRONG, LOST = "clean error", "traceback", "silently wrong", "lost"
ROOT = Path(__file__).resolve().parents[1]
RULE_WORDS = ("must", "needs", "exceed", "breaks", "draws up to", "unknown", "not a", "is not", "refus", "missing",
              "has no")  # fmt: skip
"""A clean message states a rule; numpy's own ("could not broadcast …", "probabilities do not sum to 1"),
raised from C inside one of our lines, states none."""


def api(call: Callable[[], object], bad_if_accepted: bool = True) -> str:
    """The verdict of ``call()``: a ``ValueError`` raised by the project is clean, any other exception (or one
    raised inside numpy or a library) a traceback, no exception silently wrong (``call`` may return a
    verdict itself, for answers that are checked)."""
    try:
        result = call()
    except ValueError as error:  # ours name the field; one raised deep inside numpy or a library does not
        raised_in = Path(traceback.extract_tb(error.__traceback__)[-1].filename).resolve()
        ours = ROOT in raised_in.parents and "site-packages" not in str(raised_in)
        rule = any(word in str(error) for word in RULE_WORDS)
        return CLEAN if ours and rule and len(str(error).splitlines()) <= 2 else TRACEBACK
    except Exception:  # what we measure
        return TRACEBACK
    if isinstance(result, str) and result in (CLEAN, TRACEBACK, WRONG, LOST):
        return result
    return WRONG if bad_if_accepted else CLEAN


def cli(
    args: list[str], cwd: Path, *, expect: str = "refuse", watch: Path | None = None,
    check: Callable[[Path], str | None] | None = None, failure: str = LOST, timeout: float = 90.0,
) -> str:  # fmt: skip
    """The verdict of a command line run in ``cwd``. ``expect="refuse"``: clean if it exits non-zero with no
    traceback, ``watch`` not created and ``check(cwd)`` (a verdict or None) finding nothing; ``"succeed"``
    (a legal input that was mishandled): clean if it exits 0 and ``check`` finds nothing, else ``failure``."""
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "PYTHONPATH": str(ROOT)}
    try:
        done = subprocess.run(
            [sys.executable, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env
        )
    except subprocess.TimeoutExpired:
        return TRACEBACK
    if "Traceback" in done.stderr:
        return TRACEBACK
    found = check(cwd) if check is not None else None
    if expect == "succeed":
        return CLEAN if done.returncode == 0 and found is None else failure
    if done.returncode == 0:
        return WRONG
    if watch is not None and (watch.exists() or watch.is_symlink()):
        return LOST
    return found or CLEAN


# -- the cases -------------------------------------------------------------------------------------------


def filter_cases() -> list[tuple[str, str]]:
    """Crafted near-contact starts (clearance 1e-9…1e-6 m on link 2, slow tangential actions) through both
    forms of the filter: one case per start, lost = a collision."""
    import gymnasium as gym

    import arm_nav_env  # noqa: F401
    from arm_nav_env import Scenario

    class Constant:
        def __init__(self, action):
            self.action = np.asarray(action, dtype=np.float32)

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.broadcast_to(self.action, (*np.shape(observation)[:-1], 2)).copy(), state

    rng = np.random.default_rng(23)
    cases = []
    while len(cases) < 200:
        radius, angle = rng.uniform(2.0, 11.0), rng.uniform(-math.pi, math.pi)
        x, y = radius * math.cos(angle), radius * math.sin(angle)
        theta2 = math.acos((72.0 - x * x - y * y) / 72.0)
        theta1 = math.atan2(y, x) + math.atan2(6 * math.sin(theta2), 6 - 6 * math.cos(theta2))
        ex, ey = 6 * math.cos(theta1), 6 * math.sin(theta1)
        lam, r, gap = rng.uniform(0.2, 1.0), rng.uniform(0.1, 0.8), 10 ** rng.uniform(-9, -6)
        length = math.hypot(x - ex, y - ey)
        nx, ny = -(y - ey) / length, (x - ex) / length
        px, py = ex + lam * (x - ex), ey + lam * (y - ey)
        obstacle = (px + (r + gap) * nx, py + (r + gap) * ny, r)
        try:
            scenario = Scenario(start=(x, y), target=(-x / 2, -y / 2), obstacles=(obstacle,))
            env = gym.make("TwoLinkArmObstacles-v0", scenario=scenario, enforce_assumption_1=False)
            env.reset(seed=0)
        except ValueError:
            continue
        action = np.array([ny, -nx]) * rng.choice([-1.0, 1.0]) * 10 ** rng.uniform(-4, -1)
        outcomes = [_filtered_steps(scenario, action, form, Constant) for form in ("policy", "wrapper")]
        cases.append(("+filter near contact (policy form)", outcomes[0]))
        cases.append(("+filter near contact (env wrapper)", outcomes[1]))
    return cases


def _filtered_steps(scenario: object, action: np.ndarray, form: str, constant: type) -> str:
    """Three steps of ``action`` through one form of the filter: lost if the arm collides."""
    import gymnasium as gym

    from arm_nav_baselines import SafetyFilter
    from arm_nav_env.wrappers import SafetyFilterWrapper

    try:
        env = gym.make("TwoLinkArmObstacles-v0", scenario=scenario, enforce_assumption_1=False)
        policy = SafetyFilter.from_env(constant(action), env)
        if form == "wrapper":
            env = SafetyFilterWrapper(env)
        obs, _ = env.reset(seed=0)
        for _ in range(3):
            sent = policy.predict(obs)[0] if form == "policy" else action.astype(np.float32)
            obs, _, terminated, truncated, info = env.step(sent)
            if terminated or truncated:
                break
    except Exception:
        return TRACEBACK
    return LOST if info.get("termination_reason") == "collision" else CLEAN


def api_cases() -> list[tuple[str, str, str]]:
    """``(family, case, verdict)`` of the constructors, the env, the goal env and the policies."""
    import gymnasium as gym
    import numba

    import arm_nav_env
    from arm_nav_baselines import LyapunovPolicy, Planner, PlannerPolicy, SafetyFilter
    from arm_nav_env import Scenario
    from arm_nav_env.goal_env import TwoLinkArmObstaclesGoalEnv

    make = lambda **kw: gym.make("TwoLinkArmObstacles-v0", **kw)  # noqa: E731

    def reset_then(**kw):
        env = make(**kw)
        for seed in range(10):
            env.reset(seed=seed)

    def start_at(clearance):
        # Link 2 of the arm at (6, 6) (elbow (0, 6)... measured), an obstacle `clearance` off its middle.
        x, y = 6.0, 6.0
        theta2 = math.acos((72.0 - 72.0) / 72.0)
        theta1 = math.atan2(y, x) + math.atan2(6 * math.sin(theta2), 6 - 6 * math.cos(theta2))
        ex, ey = 6 * math.cos(theta1), 6 * math.sin(theta1)
        length = math.hypot(x - ex, y - ey)
        nx, ny = -(y - ey) / length, (x - ex) / length
        mx, my = (ex + x) / 2, (ey + y) / 2
        return Scenario(
            start=(x, y),
            target=(-3.0, -3.0),
            obstacles=((mx + (0.5 + clearance) * nx, my + (0.5 + clearance) * ny, 0.5),),
        )

    def held(clearance):
        env = make(scenario=start_at(clearance), enforce_assumption_1=False)
        env.reset()
        info = env.step(np.zeros(2, dtype=np.float32))[4]
        return WRONG if info.get("termination_reason") == "collision" else CLEAN

    def planner_first_step(clearance):
        env = make(scenario=start_at(clearance), enforce_assumption_1=False)
        obs, _ = env.reset()
        info = env.step(PlannerPolicy.from_env(env).predict(obs)[0])[4]
        return LOST if info.get("termination_reason") == "collision" else CLEAN

    def huge_action():
        import time

        from arm_nav_env.wrappers import SafetyFilterWrapper

        wrapped = SafetyFilterWrapper(make(scenario="paper-ex2"))
        wrapped.reset(seed=0)
        began = time.perf_counter()
        wrapped.step(np.array([1e39, 0.0]))
        return TRACEBACK if time.perf_counter() - began > 5 else CLEAN

    def goal_radius():
        env = gym.make(
            "TwoLinkArmObstaclesGoal-v0",
            scenario=Scenario(start=(6.0, 7.0), target=(8.0, -6.0), target_radius=1.0),
        )
        goal, _ = env.reset(seed=0)
        while True:
            heading = goal["desired_goal"].astype(np.float64) - goal["achieved_goal"]
            goal, reward, terminated, truncated, info = env.step(
                (heading / np.linalg.norm(heading)).astype(np.float32)
            )
            if terminated or truncated:
                return WRONG if info["is_success"] and reward != 0 else CLEAN

    def goal_nan():
        reward = TwoLinkArmObstaclesGoalEnv().compute_reward(
            np.array([np.nan, 0.0]), np.array([0.0, 0.0]), {}
        )
        return WRONG if float(np.asarray(reward).reshape(-1)[0]) == 0.0 else CLEAN

    def threads():
        before = numba.get_num_threads()
        vec = arm_nav_env.TwoLinkArmObstaclesVectorEnv(num_envs=2, num_threads=1)
        vec.reset(seed=0)
        vec.step(np.zeros((2, 2), dtype=np.float32))
        changed = numba.get_num_threads() != before
        numba.set_num_threads(before)
        return WRONG if changed and before != 1 else CLEAN

    def nan_law():
        env = make(scenario="paper-ex1")
        obs, _ = env.reset(seed=0)
        obs = obs.copy()
        obs[6] = np.nan
        action, _ = LyapunovPolicy.from_env(env).predict(obs)
        return WRONG if not np.isfinite(action).all() else CLEAN

    def nan_filter():
        env = make(scenario="paper-ex1")
        obs, _ = env.reset(seed=0)
        obs = obs.copy()
        names = arm_nav_env.observation.ARM_FIELDS
        obs[names.index("end_effector_x")] = np.nan

        class Towards:
            def predict(self, observation, state=None, episode_start=None, deterministic=True):
                return np.array([0.6, 0.8], dtype=np.float32), state

        action, _ = SafetyFilter.from_env(Towards(), env).predict(obs)
        return WRONG if np.allclose(action, [0.6, 0.8]) else CLEAN

    cases = [
        ("validation", "start 5e-10 m from contact (held with a zero action)", lambda: held(5e-10)),
        ("validation", "planner's first step from a start 4e-9 m clear", lambda: planner_first_step(4e-9)),
        ("safety filter", "action [1e39, 0] through the filter", huge_action),
        (
            "validation",
            "clutter with max_obstacles=4",
            lambda: reset_then(scenario="clutter", max_obstacles=4),
        ),
        (
            "validation",
            "near-start with max_obstacles=4",
            lambda: reset_then(scenario="near-start", max_obstacles=4),
        ),
        ("validation", "l1 = l2 = 1e300", lambda: make(l1=1e300, l2=1e300)),
        ("validation", "mixture weight 10**400", lambda: make(scenario={"random": 10**400})),
        (
            "validation",
            "mixture weights 1e308",
            lambda: (reset_then(scenario={"random": 1e308, "clutter": 1e308}), CLEAN)[1],
        ),
        ("env", "complex action", lambda: (e := make(), e.reset(seed=0), e.step(np.array([1 + 1j, 0])))),
        ("env", "dict action", lambda: (e := make(), e.reset(seed=0), e.step({"a": 1}))),
        ("env", "reset(options=[...])", lambda: make().reset(options=["scenario"])),
        ("env", "num_threads=1 sets the process's threads", threads),
        ("policies", "LyapunovPolicy('6')", lambda: LyapunovPolicy("6")),
        ("policies", "Planner(resolution='0.05')", lambda: Planner(resolution="0.05")),
        ("policies", "Planner(refinements=True)", lambda: Planner(refinements=True)),
        ("policies", "Planner(l1=True)", lambda: Planner(l1=True)),
        ("policies", "LyapunovPolicy(v0=-1)", lambda: LyapunovPolicy(v0=-1.0)),
        ("policies", "LyapunovPolicy(v0='1')", lambda: LyapunovPolicy(v0="1")),
        (
            "policies",
            "LyapunovPolicy.from_env(CartPole)",
            lambda: LyapunovPolicy.from_env(gym.make("CartPole-v1")),
        ),
        ("policies", "NaN observation to the law", nan_law),
        ("policies", "NaN end-effector to SafetyFilter", nan_filter),
        ("goal env", "success with target_radius=1.0 rewarded", goal_radius),
        ("goal env", "NaN achieved goal", goal_nan),
        (
            "goal env",
            "compute_reward(info=None)",
            lambda: (TwoLinkArmObstaclesGoalEnv().compute_reward(np.zeros(2), np.ones(2), None), CLEAN)[1],
        ),
        (
            "goal env",
            "make_vec(goal env, vector_entry_point)",
            lambda: (
                gym.make_vec(
                    "TwoLinkArmObstaclesGoal-v0", num_envs=2, vectorization_mode="vector_entry_point"
                ),
                CLEAN,
            )[1],
        ),
    ]
    return [(family, name, api(call)) for family, name, call in cases]


def cli_cases(work: Path) -> list[tuple[str, str, str]]:
    """``(family, case, verdict)`` of the command lines, each in a fresh folder under ``work``."""
    found = []

    def run(family, name, args, setup=None, **kwargs):
        folder = Path(tempfile.mkdtemp(dir=work))
        if setup is not None:
            setup(folder)
        kwargs.setdefault("watch", folder / "out")
        found.append((family, name, cli(args, folder, **kwargs)))

    quick = [
        "--episodes",
        "2",
        "--videos",
        "0",
        "--no-progress",
        "--policy",
        "lyapunov",
        "--family",
        "random",
    ]
    compare = ["-m", "arm_nav_app.cli", "compare", *quick]
    ppo, imitate, rllib = (
        ["-m", "arm_nav_train.ppo"],
        ["-m", "arm_nav_train.imitate"],
        ["-m", "arm_nav_train.rllib_ppo"],
    )
    for name, extra in [
        ("--device nonsense", ["--device", "nonsense"]),
        ("--seed -1", ["--seed", "-1"]),
        ("--seed 2**70", ["--seed", str(2**70)]),
        ("--resume garbage.zip", ["--resume", "garbage.zip"]),
        ("--env-kwarg num_threads=0", ["--env-kwarg", "num_threads=0"]),
        ("--env-kwarg num_threads=99", ["--env-kwarg", "num_threads=99"]),
        ("--env-kwarg num_threads=abc", ["--env-kwarg", "num_threads=abc"]),
        ("--hyperparams missing", ["--hyperparams", "missing.yml"]),
        ("--hyperparams a folder", ["--hyperparams", "."]),
        ("--hyperparams bad YAML", ["--hyperparams", "bad.yml"]),
        ("--hyperparams no matching key", ["--hyperparams", "other.yml"]),
        ("--env-id CartPole-v1", ["--env-id", "CartPole-v1"]),
        ("--env-kwarg l1=1e300", ["--env-kwarg", "l1=1e300"]),
    ]:

        def setup(folder):
            (folder / "garbage.zip").write_bytes(b"not a zip")
            (folder / "bad.yml").write_text("a: [\n")
            (folder / "other.yml").write_text("CartPole-v1: {n_timesteps: 10}\n")

        run(
            "training options",
            f"arm_nav_train.ppo {name}",
            [*ppo, *extra, "--out", "out", "--total-timesteps", "64"],
            setup,
        )
    for name, extra in [
        ("--env-kwarg l1=abc", ["--env-kwarg", "l1=abc"]),
        ("--env-kwarg bogus=1", ["--env-kwarg", "bogus=1"]),
        ("--env-kwarg num_threads=1", ["--env-kwarg", "num_threads=1"]),
        ("--env-kwarg max_obstacles=4", ["--env-kwarg", "max_obstacles=4"]),
        ("--min-random-obstacles 9", ["--min-random-obstacles", "9"]),
        ("--log-std nan", ["--log-std", "nan"]),
        ("--hyperparams missing", ["--hyperparams", "missing.yml"]),
        ("--seed -1", ["--seed", "-1"]),
    ]:
        run("training options", f"arm_nav_train.imitate {name}", [*imitate, *extra, "--out", "out", "--demo-scenarios", "4",
            "--rounds", "0", "--epochs", "1", "--eval-episodes", "2"], timeout=180)  # fmt: skip
    for name, extra in [
        ("--learning-rate nan", ["--learning-rate", "nan"]),
        ("--address 127.0.0.1:1", ["--address", "127.0.0.1:1"]),
    ]:
        run(
            "training options",
            f"arm_nav_train.rllib_ppo {name}",
            [*rllib, *extra, "--out", "out", "--iterations", "1"],
            timeout=60,
        )

    def dangling(folder):
        (folder / "out").symlink_to(folder / "missing" / "deep")

    def user_file(folder):
        (folder / "mine.txt").write_text("mine")

    def linked(folder):
        (folder / "real").mkdir()
        (folder / "real" / "old.txt").write_text("old")
        (folder / "out").symlink_to(folder / "real")

    def mine_kept(folder):
        return None if (folder / "mine.txt").exists() else LOST

    def link_kept(folder):
        return None if (folder / "out").is_symlink() else LOST

    def no_hidden(folder):
        return LOST if any(p.name.startswith(".") for p in folder.iterdir()) else None

    run("output paths", "compare --out <dangling symlink>", [*compare, "--out", "out"], dangling, watch=None,
        check=lambda f: None if (f / "out").is_symlink() and not (f / "out").exists() else LOST)  # fmt: skip
    run("output paths", "compare --out <250-character name>", [*compare, "--out", "n" * 250], expect="succeed",
        check=lambda f: None if (f / ("n" * 250) / "results.json").exists() else LOST)  # fmt: skip
    run("output paths", "compare --out sub/.. --force", [*compare, "--out", "sub/..", "--force"], user_file,
        watch=None, check=lambda f: mine_kept(f) or no_hidden(f))  # fmt: skip
    run("output paths", "compare --out /proc/x", [*compare, "--out", "/proc/arm-nav-x"], watch=None)
    run("output paths", "compare --out /sys/x", [*compare, "--out", "/sys/arm-nav-x"], watch=None)
    run("output paths", "rollout --plot /proc/x.png", ["-m", "arm_nav_app.cli", "rollout", "--plot", "/proc/arm-nav-x.png"],
        watch=None)  # fmt: skip
    run("output paths", "compare --out . --force", [*compare, "--out", ".", "--force"], user_file, watch=None,
        check=mine_kept)  # fmt: skip
    run("output paths", "compare --out <symlink> --force", [*compare, "--out", "out", "--force"], linked,
        expect="succeed", check=link_kept)  # fmt: skip

    def scenario_file(text):
        return lambda folder: (folder / "s.json").write_text(text, encoding="utf-8")

    files = [*compare[:-2], "--scenarios", "s.json", "--out", "out"]
    run("scenario files", "compare --scenarios <a 400-digit integer>", files,
        scenario_file('[{"start": [' + "9" * 400 + ', 1], "target": [1, 1]}]'))  # fmt: skip
    run("scenario files", "compare --scenarios <100,000-deep nesting>", files, scenario_file("[" * 100_000))
    run("scenario files", "compare --scenarios <UTF-8 BOM>", files,
        scenario_file('\ufeff[{"start": [6, 7], "target": [8, -6]}]'), expect="succeed", failure=WRONG)  # fmt: skip
    run("validation", "max_obstacles=10**6 (a hang past 30 s counts as a traceback)",
        ["-c", "import sys, gymnasium as gym, arm_nav_env\ntry:\n    gym.make('TwoLinkArmObstacles-v0', "
         "max_obstacles=10**6).reset()\nexcept ValueError as error:\n    sys.exit(str(error))"],
        watch=None, timeout=30)  # fmt: skip
    run("smaller", "rollout --scenario unassumed", ["-m", "arm_nav_app.cli", "rollout", "--scenario", "unassumed"],
        expect="succeed", failure=WRONG)  # fmt: skip
    return found


def load_policy_cases(work: Path) -> list[tuple[str, str, str]]:
    """The plain shipped model's zip travelling without its config.json, or with one lacking ``resolved``."""
    try:
        import stable_baselines3  # noqa: F401
    except ImportError:
        return []
    from arm_nav_app.policies import shipped_model
    from arm_nav_train.policy import load_policy

    plain = shipped_model("ppo-plain")
    cases = []
    for name, config in [("zip without config.json", None), ("config.json without resolved", '{"args": {}}')]:
        folder = Path(tempfile.mkdtemp(dir=work))
        shutil.copy(plain / "TwoLinkArmObstacles-v0.zip", folder / "model.zip")
        if config is not None:
            (folder / "config.json").write_text(config)
        cases.append(
            ("model loading", f"load_policy: plain model, {name}", api(lambda f=folder: load_policy(f)))
        )
    return cases


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", action="store_true", help="list every case and its verdict")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="arm-nav-bad-inputs-"))
    try:
        rows = [("safety filter", name, verdict) for name, verdict in filter_cases()]
        rows += api_cases() + load_policy_cases(work) + cli_cases(work)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if args.cases:
        seen = Counter()
        for family, name, verdict in rows:
            seen[(family, name, verdict)] += 1
        for (family, name, verdict), count in seen.items():
            print(f"{family:18} | {name:60} | {verdict}" + (f" ×{count}" if count > 1 else ""))
        print()
    counts: dict[str, Counter] = {}
    for family, _, verdict in rows:
        counts.setdefault(family, Counter())[verdict] += 1
    print(f"| family | tried | {CLEAN} | {TRACEBACK} | {WRONG} | {LOST} |")
    print("|---|---|---|---|---|---|")
    for family, counter in [*counts.items(), ("all", sum(counts.values(), Counter()))]:
        print(
            f"| {family} | {sum(counter.values())} | "
            + " | ".join(str(counter[v]) for v in (CLEAN, TRACEBACK, WRONG, LOST))
            + " |"
        )


if __name__ == "__main__":
    main()
