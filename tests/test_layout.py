"""The one declaration of the layouts and everything derived from it: indices, space bounds, unpacking,
the goal env's slice, constants, reward terms, info keys and the docstring tables."""

import inspect
import math
import re

import numpy as np
import pytest

from arm_nav_env import TwoLinkArmObstaclesEnv, unpack_observation
from arm_nav_env.core import (
    ARM,
    CONSTANT,
    INFO,
    OBSERVATION_HEAD,
    OBSERVATION_SLOT,
    REWARD,
    REWARD_ROWS,
    EnvParams,
    RewardWeights,
    tables,
)
from arm_nav_env.core.layout import Column, Layout
from arm_nav_env.goal_env import TwoLinkArmObstaclesGoalEnv
from arm_nav_env.observation import GOAL_DEPENDENT, HEAD_FIELDS, layout_table_rows
from arm_nav_env.scenario import Scenario


def test_a_layout_indexes_its_entries_in_order_and_refuses_repeated_or_unusable_names():
    layout = Layout("demo", (Column("a", "first"), Column("b", "second")))
    assert (layout.index.a, layout.index.b, layout.size, layout.names) == (0, 1, 2, ("a", "b"))
    with pytest.raises(ValueError, match="distinct identifiers"):
        Layout("demo", (Column("a", "first"), Column("a", "again")))
    with pytest.raises(ValueError, match="distinct identifiers"):
        Layout("demo", (Column("not a name", "first"),))


def test_the_documented_observation_indices_hold():
    # The numbers of the env's docstring table and the README, written out: a reordered declaration fails here.
    head = OBSERVATION_HEAD.index
    assert (head.cos_theta1, head.end_effector_x, head.distance, head.singularity_distance) == (0, 4, 8, 11)
    assert (head.elbow_y, head.target_x, head.start_x, head.target_radius) == (13, 14, 16, 18)
    assert (OBSERVATION_HEAD.size, OBSERVATION_SLOT.size) == (19, 7)
    assert (OBSERVATION_SLOT.index.x, OBSERVATION_SLOT.index.clearance, OBSERVATION_SLOT.index.away_y) == (
        0,
        4,
        6,
    )
    assert (ARM.index.x, ARM.index.outcome, ARM.index.episode_return, ARM.size) == (2, 6, 13, 14)


def test_the_observation_space_bounds_are_the_declared_ones_for_an_uneven_arm():
    env = TwoLinkArmObstaclesEnv(l1=5.0, l2=3.0, max_obstacles=2, max_random_obstacles=2)  # L = 8
    low, high = env.observation_space.low, env.observation_space.high
    assert low.shape == (19 + 2 * 7,)
    for i, entry in enumerate((*OBSERVATION_HEAD, *OBSERVATION_SLOT, *OBSERVATION_SLOT)):
        assert (low[i], high[i]) == pytest.approx(entry.bounds(5.0, 3.0)), entry.name
    # The same bounds in numbers: end-effector ±L, to-target ±2L, R0 up to l2, elbow ±l1, slot clearance −L..4L.
    assert (low[4], high[4], low[6], high[6], high[11], low[12], high[12]) == (-8, 8, -16, 16, 3, -5, 5)
    assert (low[19 + 4], high[19 + 4], high[19 + 7 + 6]) == (-8, 32, 32)


def test_unpacking_names_each_entry_where_the_kernels_write_it():
    env = TwoLinkArmObstaclesEnv(scenario="paper-ex1", max_obstacles=3, max_random_obstacles=3)
    obs, _ = env.reset(seed=0)
    fields = unpack_observation(obs, 3)
    x, y = env.end_effector
    theta1, theta2 = env.joint_angles
    scenario = env.scenario
    assert (fields.end_effector_x, fields.end_effector_y) == pytest.approx((x, y), abs=1e-5)
    assert (fields.cos_theta1, fields.sin_theta2) == pytest.approx((np.cos(theta1), np.sin(theta2)), abs=1e-6)
    assert (fields.elbow_x, fields.elbow_y) == pytest.approx(
        (6 * np.cos(theta1), 6 * np.sin(theta1)), abs=1e-5
    )
    assert (fields.target_x, fields.target_y, fields.target_radius) == pytest.approx((5, 8, 0.2))
    assert (fields.start_x, fields.start_y) == pytest.approx(scenario.start)
    assert fields.distance == pytest.approx(np.hypot(5 - x, 8 - y), abs=1e-5)
    assert fields.singularity_distance == pytest.approx(6 * abs(np.sin(theta2)), abs=1e-5)
    assert (fields.obstacle_x[0], fields.obstacle_y[0], fields.obstacle_radius[0]) == pytest.approx(
        (6, 4, 0.8)
    )
    assert fields.obstacle_present.tolist() == [1, 0, 0]
    assert fields.obstacle_clearance[1:] == pytest.approx([48, 48])  # empty slots report the cap, 4L
    # Each named field is the entry its index names, and every entry is named once.
    arange = np.arange(19 + 3 * 7, dtype=np.float32)
    named = unpack_observation(arange, 3)
    assert [float(getattr(named, name)) for name in HEAD_FIELDS] == list(range(19))
    assert named.obstacle_away_x.tolist() == [24, 31, 38]


def test_the_goal_dependent_entries_are_exactly_those_that_move_with_the_target():
    def observed(target):
        env = TwoLinkArmObstaclesEnv(scenario=Scenario(start=(8.0, -5.0), target=target, obstacles=()))
        return env.reset(seed=0)[0][:19]

    changed = np.flatnonzero(observed((5.0, 8.0)) != observed((-6.0, 7.5)))
    assert tuple(HEAD_FIELDS[i] for i in changed) == GOAL_DEPENDENT
    goal_env = TwoLinkArmObstaclesGoalEnv(scenario="paper-ex1")
    goal_obs, _ = goal_env.reset(seed=0)
    assert goal_obs["observation"].shape == (75 - len(GOAL_DEPENDENT),)


def test_the_constants_hold_each_parameter_under_its_name():
    params = EnvParams(l1=5.0, l2=4.0, dt=0.2, v_max=2.0, singularity_margin=0.5, safety_margin=0.3,
                       reward_weights={"time": 0.5, "proximity": 2.0})  # fmt: skip
    k = CONSTANT.index
    c = params.constants
    assert (c[k.l1], c[k.l2], c[k.dt], c[k.v_max], c[k.safety_margin]) == (5.0, 4.0, 0.2, 2.0, 0.3)
    assert c[k.sin_floor] == pytest.approx(0.125)  # singularity_margin / l2
    assert c[k.clearance_cap] == pytest.approx(36.0)  # 4 L
    # R0 = l2 sin θ2 = 0.5 at |P|² = l1² + l2² ± 2 l1 l2 cos θ2 with sin θ2 = 1/8.
    cos = np.sqrt(1 - 0.125**2)
    assert (c[k.r_low], c[k.r_high]) == pytest.approx((np.sqrt(41 - 40 * cos), np.sqrt(41 + 40 * cos)))
    assert (c[k.weight_time], c[k.weight_proximity], c[k.weight_success]) == (0.5, 2.0, 10.0)
    assert len(c) == CONSTANT.size


def test_reward_weights_and_rows_follow_the_reward_terms():
    assert RewardWeights() == RewardWeights(
        progress=1.0, success=10.0, collision=50.0, singularity=50.0, time=0.01, control=0.001, proximity=1.0
    )
    assert REWARD_ROWS.names == ("reward", *REWARD.names)
    env = TwoLinkArmObstaclesEnv(scenario="paper-sim1", reward_weights={"time": 0.25, "control": 0.5})
    env.reset(seed=0)
    _, reward, *_, info = env.step(np.array([0.6, 0.0], dtype=np.float32))
    assert info["reward_time"] == -0.25
    assert info["reward_control"] == pytest.approx(-0.5 * 0.36)
    # Progress: the start's distance to the target, |(8, −6) − (6, 7)| = √173, less the distance after.
    assert info["reward_progress"] == pytest.approx(math.sqrt(173.0) - info["distance"], abs=1e-9)
    assert reward == pytest.approx(sum(info[f"reward_{name}"] for name in REWARD.names))


def test_info_holds_every_declared_measurement():
    env = TwoLinkArmObstaclesEnv(scenario="paper-sim1")
    _, info = env.reset(seed=0)
    assert set(INFO.names) <= set(info)
    assert info["lyapunov"] == pytest.approx(0.5 * info["distance"] ** 2)
    assert info["time"] == 0.0 and info["episode_steps"] == 0


def _doc_table(section: str, columns: int) -> list[tuple[str, ...]]:
    doc = inspect.cleandoc(TwoLinkArmObstaclesEnv.__doc__)  # Python 3.13 dedents docstrings itself
    text = doc.split(f"\n## {section}")[1].split("\n## ")[0]
    rows = []
    for line in text.splitlines():
        cells = tuple(cell.strip().replace("\\|", "|") for cell in re.split(r"(?<!\\)\|", line.strip())[1:-1])
        if len(cells) == columns and not set(cells[0]) <= {"-"}:
            rows.append(cells)
    return rows[1:]  # without the header


def test_the_docstring_tables_are_the_declaration():
    assert _doc_table("Observation Space", 5) == layout_table_rows()
    assert [row[0] for row in _doc_table("Rewards", 4)] == [f"`reward_{name}`" for name in REWARD.names]
    assert [row[1] for row in _doc_table("Rewards", 4)] == [f"{term.default:g}" for term in REWARD]
    assert [row[0] for row in _doc_table("Episode End", 3)] == [f"`{name}`" for name in INFO.names]
    arguments = _doc_table("Arguments", 3)
    assert [row[0].strip("`") for row in arguments][:3] == ["scenario", "l1", "l2"]
    assert dict((row[0], row[1]) for row in arguments)["`max_obstacles`"] == "`8`"
    assert tables.markdown_table(("a",), [("x | y",)]).splitlines()[2] == "| x \\| y |"  # a cell's | escaped
