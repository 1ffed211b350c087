"""Bad input everywhere a user can give it: a clear one-line error naming the field and the rule, no traceback,
nothing created and nothing lost.

The fuzz runs every command line (``arm-nav compare|rollout|scenarios|reproduce|train``, ``python -m
arm_nav_train.ppo|arm_nav_train.imitate|arm_nav_train.rllib_ppo|arm_nav_train.curve|arm_nav_train.her``) in this process over generated bad values of each of
its options: each must exit through ``SystemExit`` (argparse's code 2, or our one-line message), print no
traceback, and leave the folder it ran in as it was. The other tests take the constructors, the env's
``step``/``reset``, the policies, scenario files and output paths one class of bad input at a time.
"""

import importlib
import math
import os
import signal
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from extras import needs
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import arm_nav_env
from arm_nav_env.scenario import FAMILIES, ScenarioMixture, scenarios_from_json
from arm_nav_harness import outputs as files
from arm_nav_harness.outputs import OutputExistsError, OutputPathError, check_output_folder, output_folder

# -- generated bad values ---------------------------------------------------------------------------

NOT_NUMBERS = st.sampled_from(["", "abc", "1,5", "0x", "--", "1e", "one", "\u00e9", "[1]", "{}"])
NEGATIVE = st.integers(max_value=-1).map(str)
HUGE = st.integers(min_value=2**64, max_value=2**400).map(str)
NOT_FINITE = st.sampled_from(["nan", "inf", "-inf", "NaN", "1e999"])
BAD_COUNT = st.one_of(NOT_NUMBERS, NEGATIVE, NOT_FINITE, st.sampled_from(["1.5", "0.5"]))
BAD_POSITIVE = st.one_of(BAD_COUNT, st.just("0"))
BAD_SEED = st.one_of(NOT_NUMBERS, NEGATIVE, NOT_FINITE)
BAD_TRAINING_SEED = st.one_of(BAD_SEED, HUGE)  # numpy's legacy seeding, which SB3 calls, takes < 2**32
BAD_FLOAT = st.one_of(NOT_NUMBERS, NOT_FINITE)
BAD_FAMILY = st.text(min_size=1, max_size=12).filter(lambda s: s not in FAMILIES and not s.startswith("-"))
BAD_POLICY = st.one_of(
    st.sampled_from(
        ["lyapunov+filter+filter", "+filter", "PPO", "plan", "missing.zip", "nowhere/", "lyapunov+"]
    ),
    st.text(alphabet="abcxyz_-", min_size=1, max_size=10).filter(lambda s: not s.startswith("-")),
)
ENV_KEYS = st.sampled_from(
    ["l1", "l2", "dt", "v_max", "max_obstacles", "singularity_margin", "reward_weights"]
)
BAD_ENV_VALUES = st.sampled_from(["abc", "-1", "0", "nan", "1e300", "[1, 2]", "{a: 1}", "true", "''"])
BAD_ENV_KWARG = st.one_of(
    st.tuples(ENV_KEYS, BAD_ENV_VALUES).map(lambda kv: f"{kv[0]}={kv[1]}"),
    st.sampled_from(["bogus=1", "=1", "l1", "num_threads=0", "num_threads=-3", "scenario=nowhere", "l1=["]),
)


def bad_hyperparams(tmp: Path) -> st.SearchStrategy[str]:
    """Hyperparameter files that are missing, folders, not YAML, without the env's key, or not zoo-format."""
    (tmp / "bad.yml").write_text("a: [\n")
    (tmp / "other.yml").write_text("CartPole-v1: {n_timesteps: 10}\n")
    (tmp / "odd.yml").write_text("TwoLinkArmObstacles-v0: {policy_kwargs: 'dict(net_arch=nope)'}\n")
    return st.sampled_from(
        [str(tmp / n) for n in ("bad.yml", "other.yml", "odd.yml", "missing.yml", "a-file")] + [str(tmp)]
    )


def bad_paths(tmp: Path) -> st.SearchStrategy[str]:
    """Output paths that cannot or must not be written (made inside ``tmp`` where they need a file)."""
    (tmp / "a-file").write_text("mine")
    for name in ("dangling", "dangling.mp4"):
        if not (tmp / name).is_symlink():
            (tmp / name).symlink_to(tmp / "nowhere" / "at-all")
    dangling = tmp / "dangling"
    return st.sampled_from(
        [
            "/proc/arm-nav-x",
            "/sys/arm-nav-x",
            ".",
            str(tmp / "a-file"),
            str(dangling),
            str(tmp / ("n" * 300)),
            "/",
        ]
    )


def _commands(tmp: Path) -> dict[str, tuple[callable, list[str], dict[str, st.SearchStrategy[str]]]]:
    """Each entry point: its main, the arguments a run needs, and a strategy of bad values per option."""
    from arm_nav_app.cli import main as arm_nav

    def entry(module: str) -> callable:
        def run(argv):
            return importlib.import_module(module).main(argv)

        return run

    ppo, imitate, rllib_ppo, curve, her = (
        entry(f"arm_nav_train.{name}") for name in ("ppo", "imitate", "rllib_ppo", "curve", "her")
    )
    out = str(tmp / "out")
    paths = bad_paths(tmp)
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
    return {
        "arm-nav compare": (
            arm_nav,
            ["compare", *quick, "--out", out],
            {
                "--episodes": BAD_COUNT,
                "--seed": BAD_SEED,
                "--videos": BAD_COUNT,
                "--batch-size": BAD_POSITIVE,
                "--family": BAD_FAMILY,
                "--policy": BAD_POLICY,
                "--scenarios": st.sampled_from([str(tmp / "missing.json"), str(tmp), str(tmp / "a-file")]),
                "--out": paths,
            },
        ),
        "arm-nav rollout": (
            arm_nav,
            ["rollout"],
            {
                "--seed": BAD_SEED,
                "--policy": BAD_POLICY,
                "--scenario": BAD_FAMILY,
                "--plot": st.sampled_from(["/proc/arm-nav.png", str(tmp / "x.jpeg"), str(tmp / "a-file")]),
                "--video": st.sampled_from(
                    ["/proc/arm-nav.mp4", str(tmp / "x.avi"), str(tmp / "dangling.mp4")]
                ),
            },
        ),
        "arm-nav scenarios": (
            arm_nav,
            ["scenarios", "--out", str(tmp / "s.json")],
            {"--count": BAD_POSITIVE, "--seed": BAD_SEED, "--family": BAD_FAMILY, "--out": paths},
        ),
        "arm-nav reproduce": (arm_nav, ["reproduce", "--out", out], {"--out": paths}),
        "arm-nav dataset": (
            arm_nav,
            ["dataset", "--episodes", "2", "--policy", "lyapunov", "--out", str(tmp / "datasets")],
            {
                "--episodes": BAD_COUNT,
                "--seed": BAD_SEED,
                "--batch-size": BAD_POSITIVE,
                "--family": BAD_FAMILY,
                "--policy": BAD_POLICY,
                "--dataset-id": st.sampled_from(["", "no-version", "a b-v0", "arm-nav/", "../up-v0x"]),
                # A root is a folder written into, not replaced: "." and "/" are fine roots.
                "--out": paths.filter(lambda path: path not in (".", "/")),
            },
        ),
        "arm_nav_train.ppo": (
            ppo,
            ["--out", out, "--total-timesteps", "64"],
            {
                "--seed": BAD_TRAINING_SEED,
                "--n-envs": BAD_POSITIVE,
                "--total-timesteps": BAD_POSITIVE,
                "--eval-freq": BAD_POSITIVE,
                "--checkpoint-freq": BAD_COUNT,
                "--torch-threads": BAD_COUNT,
                "--device": st.sampled_from(["nonsense", "gpu", "cuda:x", "cpu:-1", ""]),
                "--env-id": st.sampled_from(["CartPole-v1", "TwoLinkArmObstaclesGoal-v0", "x"]),
                "--hyperparams": bad_hyperparams(tmp),
                "--resume": st.sampled_from([str(tmp / "a-file"), str(tmp / "missing.zip"), str(tmp)]),
                "--env-kwarg": BAD_ENV_KWARG,
                "--out": paths,
            },
        ),
        "arm_nav_train.her": (
            her,
            ["--out", out, "--total-timesteps", "64"],
            {
                "--seed": BAD_TRAINING_SEED,
                "--total-timesteps": BAD_POSITIVE,
                "--eval-freq": BAD_POSITIVE,
                "--eval-episodes": BAD_POSITIVE,
                "--torch-threads": BAD_POSITIVE,
                "--hyperparams": bad_hyperparams(tmp),
                "--env-kwarg": st.one_of(
                    BAD_ENV_KWARG, st.sampled_from(["failure_penalty=-1", "target_radius=0"])
                ),
                "--out": paths,
            },
        ),
        "arm_nav_train.imitate": (
            imitate,
            ["--out", out, "--demo-scenarios", "2"],
            {
                "--seed": BAD_TRAINING_SEED,
                "--rounds": BAD_COUNT,
                "--demo-scenarios": BAD_POSITIVE,
                "--min-random-obstacles": st.one_of(BAD_COUNT, st.integers(5, 99).map(str)),
                "--log-std": BAD_FLOAT,
                "--learning-rate": st.one_of(BAD_FLOAT, st.just("0"), st.just("-1")),
                "--demo-margin": st.one_of(BAD_FLOAT, st.just("-1")),
                "--family": BAD_FAMILY,
                "--hyperparams": bad_hyperparams(tmp),
                "--env-kwarg": st.one_of(BAD_ENV_KWARG, st.just("max_obstacles=4")),
                "--demonstrations": st.sampled_from(["no-version", "arm-nav/absent-v0", "a b-v0"]),
                "--save-demonstrations": st.sampled_from(["no-version", "x y-v0", "arm-nav/"]),
                "--out": paths,
            },
        ),
        "arm_nav_train.rllib_ppo": (
            rllib_ppo,
            ["--out", out, "--iterations", "1"],
            {
                "--seed": BAD_TRAINING_SEED,
                "--learning-rate": st.one_of(BAD_FLOAT, st.just("0")),
                "--iterations": BAD_POSITIVE,
                "--num-env-runners": BAD_COUNT,
                "--address": st.sampled_from(["127.0.0.1:1", "garbage", "host:", ":80", "127.0.0.1:99999"]),
                "--env-kwarg": BAD_ENV_KWARG,
                "--out": paths,
            },
        ),
        "arm_nav_train.curve": (
            curve,
            [str(tmp), "--out", str(tmp / "curve.png")],
            {
                "--episodes": BAD_POSITIVE,
                "--family": BAD_FAMILY,
                "--out": st.sampled_from(["/proc/c.png", str(tmp)]),
            },
        ),
    }


def _snapshot(folder: Path) -> set[str]:
    return {str(path.relative_to(folder)) for path in folder.rglob("*")}


@pytest.mark.parametrize(
    "command",
    ["arm-nav compare", "arm-nav rollout", "arm-nav scenarios", "arm-nav dataset", "arm-nav reproduce", "arm_nav_train.ppo", "arm_nav_train.imitate",
     "arm_nav_train.rllib_ppo", "arm_nav_train.curve", "arm_nav_train.her"],
)  # fmt: skip
def test_every_command_refuses_generated_bad_values_in_one_line_and_creates_nothing(
    command, tmp_path_factory, capsys
):
    needs(
        *{"arm-nav compare": ["plot"], "arm-nav reproduce": ["plot"], "arm-nav dataset": ["dataset"]}.get(
            command, []
        )
    )
    if command.startswith("arm_nav_train."):
        needs("train")
    tmp = tmp_path_factory.mktemp("fuzz")
    work = tmp / "work"
    work.mkdir()
    main, base, options = _commands(tmp)[command]
    before = _snapshot(tmp)

    @settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck), database=None)
    @given(st.sampled_from(sorted(options)).flatmap(lambda flag: st.tuples(st.just(flag), options[flag])))
    def refused(case):
        flag, value = case
        argv = [*base, flag, value]
        cwd = os.getcwd()
        os.chdir(work)
        try:
            with pytest.raises(SystemExit) as exit_:
                main(argv)
        finally:
            os.chdir(cwd)
        error = capsys.readouterr().err
        code = exit_.value.code
        message = code if isinstance(code, str) else error
        assert code == 2 or isinstance(code, str), (argv, code)
        assert "Traceback" not in error, (argv, error)
        assert message.strip() and len(message.strip().splitlines()[-1]) > 10, (argv, message)
        assert _snapshot(tmp) == before, (argv, _snapshot(tmp) - before)

    refused()


# -- the env and its constructors ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (np.array([1 + 2j, 0]), "action must be real numbers, got ndarray of complex128"),
        ({"x": 1}, "action must be real numbers, got dict"),
        ([[1, 2], [3]], "action must be real numbers, got list"),
        ("ab", "action must be real numbers"),
        ([np.nan, 0.0], "action must be finite"),
        ([1.0, 2.0, 3.0], r"action must have shape \(2,\)"),
    ],
)
def test_a_bad_action_is_named_and_changes_nothing(action, message):
    env = gym.make("TwoLinkArmObstacles-v0", scenario="paper-ex1")
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)
    np.testing.assert_array_equal(env.step(np.zeros(2))[0][:4], obs[:4])  # the arm had not moved
    vec = gym.make_vec("TwoLinkArmObstacles-v0", num_envs=2, vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    vector_message = message.split(", got")[0].replace("action", "actions").replace(r"\(2,\)", r"\(2, 2\)")
    with pytest.raises(ValueError, match=vector_message):
        vec.step([action, action])


@pytest.mark.parametrize("options", [["scenario"], "scenario", 3, ("a", 1)])
def test_reset_options_that_are_not_a_dict_are_named_in_every_shell(options):
    message = "reset options must be a dict"
    with pytest.raises(ValueError, match=message):
        gym.make("TwoLinkArmObstacles-v0").reset(options=options)
    vec = gym.make_vec("TwoLinkArmObstacles-v0", num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match=message):
        vec.reset(options=options)


@pytest.mark.parametrize("options", [["scenario"], "scenario", 3])
def test_the_sb3_adapter_names_reset_options_that_are_not_a_dict(options):
    needs("train")
    from arm_nav_env.sb3 import make_sb3_vec_env

    with pytest.raises(ValueError, match="reset options must be a dict"):
        make_sb3_vec_env(2).set_options(options)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"l1": 1e300, "l2": 1e300}, "l1 must be <= 10000 m"),
        ({"l1": 10**400}, "l1 must be finite"),
        ({"max_obstacles": 10**6}, "max_obstacles must be <= 256"),
        ({"l1": 100.0, "l2": 0.3, "singularity_margin": 0.25}, "random scenarios need room"),
        ({"scenario": {"random": 10**400}}, r"scenario\['random'\] must be a finite weight >= 0, got 1000"),
        ({"l1": "6"}, "l1 must be a real number, got '6'"),
        ({"max_obstacles": 2.7}, "max_obstacles must be an int, got 2.7"),
    ],
)
def test_extreme_env_arguments_are_refused_with_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make("TwoLinkArmObstacles-v0", **kwargs)


def test_huge_mixture_weights_are_scaled_not_overflowed():
    mixture = ScenarioMixture.of({"random": 1e308, "clutter": 1e308})
    assert mixture.probabilities == (0.5, 0.5)
    env = gym.make("TwoLinkArmObstacles-v0", scenario={"random": 1e308, "clutter": 1e308})
    env.reset(seed=0)


# -- the policies --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda b: b.LyapunovPolicy("6"), "LyapunovPolicy needs the env's EnvParams .* got str"),
        (lambda b: b.LyapunovPolicy(v0=-1.0), "v0 must be > 0.0, got -1.0"),
        (lambda b: b.LyapunovPolicy(v0="1"), "v0 must be a real number, got '1'"),
        (lambda b: b.LyapunovPolicy(d_max=math.nan), "d_max must be finite"),
        (lambda b: b.Planner(resolution="0.05"), "resolution must be a real number, got '0.05'"),
        (lambda b: b.Planner(refinements=True), "refinements must be a whole number >= 0, got True"),
        (lambda b: b.Planner(certify="yes"), "certify must be True or False, got 'yes'"),
        (lambda b: b.Planner(polish=1), "polish must be True or False, got 1"),
        (lambda b: b.Planner(l1=True), "l1 must be a real number, got True"),
        (lambda b: b.Planner(singularity_margin=0.0), "singularity_margin must be finite and > 0"),
        (lambda b: b.PlannerPolicy(b.Planner(), {"dt": 0}), "PlannerPolicy needs the env's EnvParams"),
        (lambda b: b.PlannerPolicy("planner"), "planner must be a Planner, got str"),
        (
            lambda b: b.LyapunovPolicy.from_env(gym.make("CartPole-v1")),
            "from_env needs a TwoLinkArmObstacles env",
        ),
        (
            lambda b: b.PlannerPolicy.from_env(gym.make("CartPole-v1")),
            "from_env needs a TwoLinkArmObstacles env",
        ),
        (
            lambda b: b.SafetyFilter.from_env(b.LyapunovPolicy(), gym.make("CartPole-v1")),
            "from_env needs a TwoLinkArmObstacles env",
        ),
    ],
)
def test_policy_constructors_refuse_bad_arguments_with_the_field(build, message):
    import arm_nav_baselines

    with pytest.raises(ValueError, match=message):
        build(arm_nav_baselines)


def test_policies_refuse_a_nan_observation_naming_the_entry_and_stop_where_the_law_is_undefined():
    from arm_nav_baselines import LyapunovPolicy, PlannerPolicy, SafetyFilter

    env = gym.make("TwoLinkArmObstacles-v0", scenario="paper-ex1")
    obs, _ = env.reset(seed=0)
    broken = obs.copy()
    broken[arm_nav_env.observation.ARM_FIELDS.index("end_effector_x")] = np.nan
    law = LyapunovPolicy.from_env(env)
    for policy in (law, PlannerPolicy.from_env(env), SafetyFilter.from_env(law, env)):
        with pytest.raises(ValueError, match=r"observation must be finite .*\(end_effector_x\) is nan"):
            policy.predict(broken)
    # At the target's centre the law's direction is undefined: it stands still instead of returning NaN.
    fields = arm_nav_env.unpack_observation(obs)
    at_target = obs.copy()
    for name in ("target_x", "target_y"):
        at_target[arm_nav_env.observation.HEAD_FIELDS.index(name)] = getattr(
            fields, name.replace("target", "end_effector")
        )
    action, _ = law.predict(at_target)
    assert np.isfinite(action).all()


def test_the_filter_stops_an_arm_whose_position_it_cannot_know():
    from arm_nav_env.safety import FilterParams, filter_actions

    env = gym.make("TwoLinkArmObstacles-v0", scenario="paper-ex1")
    env.reset(seed=0)
    state = env.unwrapped._require_reset()
    positions = np.array([[np.nan, 1.0]])
    filtered, _ = filter_actions(FilterParams(), state.batch.table, positions, [[0.5, 0.5]])
    np.testing.assert_array_equal(filtered, [[0.0, 0.0]])


def test_a_broken_rllib_checkpoint_is_named(tmp_path):
    needs("rllib")
    from arm_nav_train.rllib_ppo import MODULE_PATH, RLlibPolicy

    module = tmp_path.joinpath("checkpoint", *MODULE_PATH)
    module.mkdir(parents=True)
    for content in (b"", b"garbage", b"\x80\x04\x95"):
        for name in ("module_state.pkl", "class_and_ctor_args.pkl"):
            (module / name).write_bytes(content)
        with pytest.raises(ValueError, match="is not a readable RLlib checkpoint"):
            RLlibPolicy(tmp_path / "checkpoint")


# -- scenario files ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('[{"start": [' + "9" * 400 + ', 1], "target": [1, 1]}]', "scenario.start must be finite"),
        ('[{"start": [1' + "0" * 5000 + ', 1], "target": [1, 1]}]', "is not a scenario file"),
        ("[" * 100_000, "nested too deeply"),
        ('[{"start": [6, 7], "target": [8, -6], "target_radius": 1e999}]', "target_radius must be finite"),
    ],
)
def test_hostile_scenario_json_is_named(text, message):
    with pytest.raises(ValueError, match=message):
        scenarios_from_json(text)


def test_a_byte_order_mark_is_read():
    assert len(scenarios_from_json('\ufeff[{"start": [6, 7], "target": [8, -6]}]')) == 1


# -- output paths --------------------------------------------------------------------------------------


def test_output_paths_that_cannot_or_must_not_be_written_are_refused_up_front(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "mine.txt").write_text("mine")
    for path, message in [
        ("/proc/arm-nav-x", "cannot write /proc/arm-nav-x"),
        ("/sys/arm-nav-x", "cannot write /sys/arm-nav-x"),
        (".", "it is the folder you are in"),
        ("sub/..", "it is the folder you are in"),
        (str(tmp_path.parent), "a folder holding the folder you are in"),
        (str(Path.home()), "your home folder"),
        ("n" * 300, "longer than 255 bytes"),
    ]:
        with pytest.raises(OutputPathError, match=message):
            check_output_folder(path, force=True)
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "missing")
    with pytest.raises(OutputPathError, match=r"is a symlink to .*missing, which does not exist"):
        check_output_folder(dangling, force=True)
    assert (tmp_path / "sub" / "mine.txt").read_text() == "mine"


def test_a_long_legal_name_and_a_symlinked_folder_are_written_and_the_link_stays(tmp_path):
    long = tmp_path / ("r" * 250)
    with output_folder(long, force=False) as building:
        (building / "results.json").write_text("{}")
    assert (long / "results.json").exists()
    real = tmp_path / "real"
    real.mkdir()
    (real / "old.txt").write_text("old")
    link = tmp_path / "link"
    link.symlink_to(real)
    with pytest.raises(OutputExistsError):
        check_output_folder(link, force=False)
    with output_folder(link, force=True) as building:
        (building / "new.txt").write_text("new")
    assert link.is_symlink() and (link / "new.txt").read_text() == "new" and not (real / "old.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["link", "r" * 250, "real"])


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_a_signal_during_the_final_swap_leaves_the_finished_results_and_no_old_folder(tmp_path, monkeypatch):
    target = tmp_path / "out"
    target.mkdir()
    (target / "old.txt").write_text("old")
    real_replace = os.replace

    def replace_and_signal(source, destination):
        os.kill(os.getpid(), signal.SIGTERM)  # held back until the swap is done
        real_replace(source, destination)

    with output_folder(target, force=True) as building:
        (building / "new.txt").write_text("new")
        monkeypatch.setattr(files.os, "replace", replace_and_signal)
    monkeypatch.setattr(files.os, "replace", real_replace)
    assert sorted(p.name for p in target.iterdir()) == ["new.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no hidden old or lock file left


def test_env_kwarg_values_read_exponents_as_numbers():
    needs("train")
    from arm_nav_train.options import yaml_value

    assert yaml_value("1e300") == 1e300 and yaml_value("5E-3") == 5e-3 and yaml_value("-2e2") == -200.0
    assert yaml_value("1.5") == 1.5 and yaml_value("7") == 7 and yaml_value("abc") == "abc"
    assert yaml_value("{collision: 1e2}") == {"collision": 100.0}


def test_rollout_of_a_family_that_lifts_assumption_1_runs(tmp_path, monkeypatch, capsys):
    from arm_nav_app.cli import main

    monkeypatch.chdir(tmp_path)
    main(["rollout", "--scenario", "unassumed", "--seed", "3"])
    assert "lyapunov on unassumed (seed 3):" in capsys.readouterr().out
    assert list(tmp_path.iterdir()) == []
