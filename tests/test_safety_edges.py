"""The safety filter and the planner where their guarantees are weakest: starts within a hair of contact.

Validation accepts any start whose clearance exceeds the env's contact tolerance
(:data:`arm_nav_env.collision.CONTACT_TOLERANCE`), so the starts here reach down to it, on either link, with
Assumption 1 lifted; the actions are adversarial (tangent to the obstacle at the nearest point, straight at
it, tiny, and huge up to 1e39). Both forms of the filter (the env wrapper on the float64 state, the policy
wrapper on the float32 observation) are run through the env's own exact step. The arm's geometry is built
here from ``test_collision``'s own kinematics, not the package's.
"""

import math
import os
import time

import gymnasium as gym
import numpy as np
import pytest
from extras import examples
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from test_collision import L1, L2, beside_link2, elbow_of

import arm_nav_env  # noqa: F401
from arm_nav_baselines import PlannerPolicy, SafetyFilter
from arm_nav_env.collision import CONTACT_TOLERANCE
from arm_nav_env.scenario import Scenario
from arm_nav_env.wrappers import SafetyFilterWrapper

STEP_SECONDS = 5.0 * (200 if os.environ.get("NUMBA_DISABLE_JIT") == "1" else 1)  # interpreted: far slower
"""A filtered step that took this long would be a hang (a step takes well under a millisecond)."""


@pytest.fixture(scope="module", autouse=True)
def compiled_filter():
    """One filtered step of each form first, so that no timed step includes numba's compilation (whatever
    order the tests run in)."""
    env = gym.make("TwoLinkArmObstacles-v0", scenario="paper-ex1")
    obs, _ = env.reset(seed=0)
    env.step(SafetyFilter.from_env(Constant([0.5, 0.5]), env).predict(obs)[0])
    wrapped = SafetyFilterWrapper(gym.make("TwoLinkArmObstacles-v0", scenario="paper-ex1"))
    wrapped.reset(seed=0)
    wrapped.step(np.array([0.5, 0.5], dtype=np.float32))


class Constant:
    """A policy that always wants the same action."""

    def __init__(self, action):
        self.action = np.asarray(action, dtype=np.float64)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.broadcast_to(self.action, (*np.shape(observation)[:-1], 2)).copy(), state


@st.composite
def near_contact(draw):
    """A start, one obstacle at a clearance from 1e-9 m (just above the contact tolerance) to 1e-3 m off a
    point of link 1 or link 2, and an adversarial action."""
    radius = draw(st.floats(1.5, 11.0))
    angle = draw(st.floats(-math.pi, math.pi))
    x, y = radius * math.cos(angle), radius * math.sin(angle)
    ex, ey = (float(v[0]) for v in elbow_of(np.array([x]), np.array([y])))
    on_link_2 = draw(st.booleans())
    lam = draw(st.floats(0.05, 1.0))
    ax, ay, bx, by = (ex, ey, x, y) if on_link_2 else (0.0, 0.0, ex, ey)
    px, py = ax + lam * (bx - ax), ay + lam * (by - ay)
    # The obstacle's centre off the link's side (perpendicular), so the clearance is the chosen one.
    length = math.hypot(bx - ax, by - ay)
    nx, ny = -(by - ay) / length, (bx - ax) / length
    side = draw(st.sampled_from([-1.0, 1.0]))
    r = draw(st.floats(0.05, 1.0))
    clearance = 10.0 ** draw(st.floats(-8.999, -3.0))
    centre = (px + side * (r + clearance) * nx, py + side * (r + clearance) * ny)
    kind = draw(st.sampled_from(["tangent", "towards", "random", "huge"]))
    if kind == "tangent":  # along the obstacle's surface at the nearest point, either way
        action = np.array([ny, -nx]) * draw(st.sampled_from([-1.0, 1.0]))
    elif kind == "towards":
        action = np.array([side * nx, side * ny])
    elif kind == "random":
        turn = draw(st.floats(-math.pi, math.pi))
        action = np.array([math.cos(turn), math.sin(turn)])
    else:
        action = np.array([draw(st.sampled_from([1e39, -1e39, 1e300, 3e38])), draw(st.floats(-1e39, 1e39))])
    if kind != "huge":
        action = action * 10.0 ** draw(st.floats(-6.0, 0.3))
    return (x, y), (*centre, r), action


def _scenario(case):
    start, obstacle, _ = case
    try:
        return Scenario(start=start, target=(-start[0] * 0.5, -start[1] * 0.5), obstacles=(obstacle,))
    except ValueError:
        return None


def _run(env, choose, steps=3):
    """Steps of ``choose(obs)``; the outcomes and the longest time one filtered action took."""
    obs, _ = env.reset(seed=0)
    reasons, longest = [], 0.0
    for _ in range(steps):
        began = time.perf_counter()
        action = choose(obs)
        obs, _, terminated, truncated, info = env.step(action)
        longest = max(longest, time.perf_counter() - began)
        reasons.append(info.get("termination_reason"))
        if terminated or truncated:
            break
    return reasons, longest


@settings(max_examples=examples(400), deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(near_contact())
def test_both_filters_keep_an_arm_a_hair_from_contact_out_of_collision(case):
    scenario = _scenario(case)
    assume(scenario is not None)
    action = case[2]
    kwargs = {"scenario": scenario, "enforce_assumption_1": False}
    try:
        env = gym.make("TwoLinkArmObstacles-v0", **kwargs)
        env.reset()
    except ValueError:  # validation refused the start (contact, singular)
        assume(False)
    policy = SafetyFilter.from_env(Constant(action), env)
    reasons, longest = _run(env, lambda obs: policy.predict(obs)[0])
    assert "collision" not in reasons and "singularity" not in reasons, (reasons, case)
    assert longest < STEP_SECONDS
    wrapped = SafetyFilterWrapper(gym.make("TwoLinkArmObstacles-v0", **kwargs))
    reasons, longest = _run(wrapped, lambda obs: action)
    assert "collision" not in reasons and "singularity" not in reasons, (reasons, case)
    assert longest < STEP_SECONDS


@settings(max_examples=examples(200), deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(near_contact())
def test_an_accepted_start_can_be_held_and_the_planners_first_step_from_it_is_safe(case):
    scenario = _scenario(case)
    assume(scenario is not None)
    try:
        env = gym.make("TwoLinkArmObstacles-v0", scenario=scenario, enforce_assumption_1=False)
        env.reset()
    except ValueError:
        assume(False)
    reasons, _ = _run(env, lambda obs: np.zeros(2, dtype=np.float32), steps=2)
    assert reasons == [None, None]
    planner = PlannerPolicy.from_env(env)
    reasons, _ = _run(env, lambda obs: planner.predict(obs)[0], steps=2)
    assert "collision" not in reasons and "singularity" not in reasons, (reasons, case)


def test_the_contact_tolerance_is_the_acceptance_rule():
    # An obstacle half a tolerance, then three tolerances, off the side of link 2's middle.
    start = (6.0, 6.0)

    def at(clearance):
        return Scenario(start=start, target=(-3.0, -3.0), obstacles=(beside_link2(start, clearance)[0],))

    with pytest.raises(ValueError, match=r"scenario\.start=.*contact tolerance 1e-09 m"):
        gym.make(
            "TwoLinkArmObstacles-v0", scenario=at(0.5 * CONTACT_TOLERANCE), enforce_assumption_1=False
        ).reset()
    env = gym.make("TwoLinkArmObstacles-v0", scenario=at(3.0 * CONTACT_TOLERANCE), enforce_assumption_1=False)
    env.reset()
    assert env.step(np.zeros(2, dtype=np.float32))[4].get("termination_reason") is None
    assert L1 == L2 == 6.0


def test_the_filter_reads_an_observation_with_its_present_slots_packed_first_and_grown_by_their_rounding():
    from arm_nav_env.core import OBSTACLE, TASK
    from arm_nav_env.safety import scenario_table_of_observations

    obs = np.zeros(19 + 4 * 7, dtype=np.float32)
    obs[4:6] = (8.0, -5.0)  # the end-effector
    slots = obs[19:].reshape(4, 7)
    slots[0, :4] = (6.0, 4.0, 0.8, 1.0)
    slots[1, :4] = (9.0, 9.0, 3.0, 0.0)  # an empty slot with numbers in it: never read as an obstacle
    slots[2, :4] = (-5.0, 7.0, 0.5, 1.0)
    table, positions, errors = scenario_table_of_observations(obs[None], 4)
    assert table.shape == (1, TASK.size + 4 * OBSTACLE.size)
    assert table[0, TASK.index.obstacle_count] == 2
    obstacles = table[0, TASK.size :].reshape(4, 3)
    assert obstacles[:2, :2].tolist() == [[6.0, 4.0], [-5.0, 7.0]]
    assert obstacles[2:].tolist() == [[0.0] * 3] * 2
    # Each radius grows by the rounding bound 2·2⁻²⁴ of its centre's norm and of itself.
    for (x, y, radius), grown in ((slots[0, :3], obstacles[0, 2]), (slots[2, :3], obstacles[1, 2])):
        expected = float(radius) + 2.0**-23 * (math.hypot(float(x), float(y)) + float(radius))
        assert grown == pytest.approx(expected, rel=1e-12) and grown > radius
    assert positions.tolist() == [[8.0, -5.0]]
    assert errors[0] == pytest.approx(2.0**-23 * math.hypot(8.0, 5.0), rel=1e-9)
    obs[19] = np.nan
    with pytest.raises(ValueError, match=r"observation must be finite .*slot_0\.x"):
        scenario_table_of_observations(obs[None], 4)


def test_the_filters_parameters_are_checked_by_name_and_stored_as_floats():
    from arm_nav_env.safety import FilterParams

    for kwargs, message in (
        ({"dt": 0.0}, "dt must be > 0.0, got 0.0"),
        ({"l2": -1.0}, "l2 must be > 0.0, got -1.0"),
        ({"margin": -0.1}, "margin must be >= 0.0, got -0.1"),
        ({"singularity_spare": "0.1"}, "singularity_spare must be a real number"),
        ({"gamma": 0.0}, "gamma must be > 0.0, got 0.0"),
        ({"gamma": 1.5}, r"gamma must lie in \(0, 1\], got 1.5"),
        ({"singularity_margin": 5.9, "singularity_spare": 0.2}, "singularity"),  # R0 can never exceed l2 = 6
    ):
        with pytest.raises(ValueError, match=message):
            FilterParams(**kwargs)
    params = FilterParams(gamma=np.float32(1.0), margin=np.float32(0.0), l1=np.float64(5.0))
    assert (params.gamma, params.margin, params.l1) == (1.0, 0.0, 5.0)
    assert all(type(value) is float for value in (params.gamma, params.margin, params.l1))
    assert FilterParams(singularity_margin=5.7, singularity_spare=0.2).singularity_spare == 0.2


def test_filter_actions_clips_huge_actions_sends_float32_and_stops_an_arm_within_its_position_error():
    from arm_nav_env import core
    from arm_nav_env.safety import FilterParams, filter_actions

    start = (8.0, -5.0)
    obstacle, (nx, ny) = beside_link2(start, 0.01)
    params = core.EnvParams(scenario=Scenario(start=start, target=(-3.0, -3.0), obstacles=(obstacle,)),
                            enforce_assumption_1=False)  # fmt: skip
    state = core.initial_at(params, [params.scenario])
    assert state.clearance[0] == pytest.approx(0.01, abs=1e-9)
    table, positions = state.batch.table, state.arm[:, [core.ARM.index.x, core.ARM.index.y]]
    filter_params = FilterParams.of_env(params)
    away = [[-nx, -ny]]  # link 2's middle moves away from the obstacle
    free, moved = filter_actions(filter_params, table, positions, away)
    assert free.dtype == np.float32 and np.hypot(*free[0]) > 0.1 and moved[0] < 1.0
    huge, _ = filter_actions(filter_params, table, positions, [[-nx * 1e31, -ny * 1e31]])
    assert huge.dtype == np.float32 and huge[0].tolist() == pytest.approx(free[0].tolist(), abs=1e-6)
    # An end-effector known only to within 1 mm: link points within 1 mm / sin_floor = 24 mm, beyond the
    # clearance, so only standing still is certain.
    stopped, moved = filter_actions(filter_params, table, positions, away, np.array([1e-3]))
    assert stopped.tolist() == [[0.0, 0.0]] and moved[0] == pytest.approx(1.0)


def test_the_filter_stops_an_arm_it_cannot_place_and_leaves_a_non_finite_action_for_the_env_to_refuse():
    from arm_nav_env import core
    from arm_nav_env.safety import FilterParams, filter_actions

    table = np.zeros((2, core.TASK.size + core.OBSTACLE.size))
    filtered, _ = filter_actions(
        FilterParams(), table, [[np.nan, 1.0], [8.0, -5.0]], [[0.5, 0.5], [np.nan, 0.2]]
    )
    assert filtered[0].tolist() == [0.0, 0.0]  # where the arm is, is unknown: only stopping is certain
    assert np.isnan(filtered[1, 0]) and filtered[1, 1] == pytest.approx(0.2)  # the env names it
