"""Scenarios: presets, the random generator's guarantees, validation errors, JSON round trip."""

import math

import numpy as np
import pytest

from arm_nav_env.geometry import segment_circle_gap, singularity_free_radii
from arm_nav_env.scenario import (
    PRESETS,
    RandomScenarioConfig,
    Scenario,
    arm_clearance_at,
    random_scenario,
    scenarios_from_json,
    scenarios_to_json,
    validate_scenario,
)

ARM = {"l1": 6.0, "l2": 6.0, "singularity_margin": 0.25}


def validate(scenario, **overrides):
    validate_scenario(scenario, **{**ARM, "max_obstacles": 8, **overrides})


def test_presets_are_the_papers_tables():
    assert PRESETS["paper-sim1"] == Scenario(start=(6, 7), target=(8, -6))
    assert PRESETS["paper-ex1"] == Scenario(start=(8, -5), target=(5, 8), obstacles=((6, 4, 0.8),))
    assert PRESETS["paper-ex2"].start == (-7.0, 8.0) and PRESETS["paper-ex2"].target == (8.0, 7.0)
    for scenario in PRESETS.values():
        validate(scenario)
        assert scenario.target_radius == 0.2


def test_random_scenarios_keep_their_promises():
    rng = np.random.default_rng(123)
    config = RandomScenarioConfig()
    low, high = singularity_free_radii(6.0, 6.0, 0.25)
    counts = set()
    for _ in range(300):
        scenario = random_scenario(rng, **ARM, config=config)
        validate(scenario)
        counts.add(len(scenario.obstacles))
        for point in (scenario.start, scenario.target):
            assert low + config.edge_margin - 1e-9 <= math.hypot(*point) <= high - config.edge_margin + 1e-9
            assert arm_clearance_at(point, scenario.obstacles, 6.0, 6.0) >= config.arm_clearance
        assert math.dist(scenario.start, scenario.target) >= config.min_start_target_distance
        for ox, oy, r in scenario.obstacles:
            assert math.hypot(ox, oy) > 6.0 + r  # Assumption 1
        # The first obstacle blocks the straight start-to-target path.
        ox, oy, r = scenario.obstacles[0]
        assert segment_circle_gap(*scenario.start, *scenario.target, ox, oy, r)[0] < 0.0
    assert counts == {1, 2, 3, 4}


def test_random_scenarios_are_seeded():
    first = [random_scenario(np.random.default_rng(5), **ARM) for _ in range(3)]
    again = [random_scenario(np.random.default_rng(5), **ARM) for _ in range(3)]
    assert first == again
    assert random_scenario(np.random.default_rng(6), **ARM) != first[0]


def test_obstacle_breaking_assumption_1_is_rejected_unless_allowed():
    scenario = Scenario(start=(8, -5), target=(5, 8), obstacles=((-6.5, -1.0, 0.8),))
    with pytest.raises(ValueError, match=r"obstacles\[0\].*Assumption 1"):
        validate(scenario)
    validate(scenario, enforce_assumption_1=False)


def test_unreachable_start_is_rejected():
    with pytest.raises(ValueError, match=r"scenario.start.*unreachable"):
        validate(Scenario(start=(12.5, 0.0), target=(5, 8)))


def test_unreachable_target_is_rejected():
    with pytest.raises(ValueError, match=r"scenario.target.*unreachable"):
        validate(Scenario(start=(8, -5), target=(10.0, 10.0)))


def test_target_too_near_a_singularity_is_rejected():
    with pytest.raises(ValueError, match=r"scenario.target.*singularity"):
        validate(Scenario(start=(8, -5), target=(11.999, 0.0)))


def test_start_too_near_the_folded_singularity_is_rejected():
    with pytest.raises(ValueError, match=r"scenario.start.*singularity"):
        validate(Scenario(start=(0.1, 0.0), target=(5, 8)))


def test_arm_in_collision_at_start_is_rejected():
    with pytest.raises(ValueError, match=r"scenario.start.*collision"):
        validate(Scenario(start=(8, -5), target=(5, 8), obstacles=((8.2, -5.0, 0.5),)))


def test_arm_in_collision_at_target_is_rejected():
    with pytest.raises(ValueError, match=r"scenario.target.*collision"):
        validate(Scenario(start=(8, -5), target=(5, 8), obstacles=((5.0, 8.3, 0.5),)))


def test_start_inside_the_target_disk_is_rejected():
    with pytest.raises(ValueError, match=r"scenario.start.*inside the target disk"):
        Scenario(start=(5.0, 8.1), target=(5.0, 8.0))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"start": (math.nan, 1.0), "target": (5, 8)}, "start"),
        ({"start": (8, -5), "target": (5, math.inf)}, "target"),
        ({"start": (8, -5), "target": (5, 8), "target_radius": math.nan}, "target_radius"),
        ({"start": (8, -5), "target": (5, 8), "obstacles": ((6, 4, math.nan),)}, r"obstacles\[0\]"),
    ],
)
def test_non_finite_numbers_are_rejected(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Scenario(**kwargs)


def test_negative_radii_are_rejected():
    with pytest.raises(ValueError, match=r"obstacles\[1\] radius must be > 0"):
        Scenario(start=(8, -5), target=(5, 8), obstacles=((6, 4, 0.8), (0, 9, -1.0)))
    with pytest.raises(ValueError, match="target_radius"):
        Scenario(start=(8, -5), target=(5, 8), target_radius=-0.2)


def test_more_obstacles_than_slots_are_rejected():
    obstacles = tuple((9.0 * math.cos(a), 9.0 * math.sin(a), 0.2) for a in np.linspace(0, 1, 3))
    with pytest.raises(ValueError, match="max_obstacles=2"):
        validate(Scenario(start=(-8, -5), target=(-5, -8), obstacles=obstacles), max_obstacles=2)


def test_json_round_trip():
    rng = np.random.default_rng(0)
    scenarios = [*PRESETS.values(), *(random_scenario(rng, **ARM) for _ in range(5))]
    assert scenarios_from_json(scenarios_to_json(scenarios)) == scenarios
    with pytest.raises(ValueError, match="unknown fields"):
        Scenario.from_dict({"start": [8, -5], "target": [5, 8], "speed": 3})
    with pytest.raises(ValueError, match="format"):
        scenarios_from_json('{"format": "other", "scenarios": []}')


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"start": "85"}, r"scenario\.start must be a pair \(x, y\) of numbers, got '85'"),
        ({"start": (8, True)}, r"scenario\.start must be a pair"),
        ({"target_radius": True}, r"scenario\.target_radius must be a number, got True"),
        ({"target_radius": "0.2"}, r"scenario\.target_radius must be a number"),
        ({"obstacles": ((1.0, 2.0, "0.3"),)}, r"scenario\.obstacles\[0\] must be a triple"),
        ({"obstacles": ((1.0, 2.0),)}, r"scenario\.obstacles\[0\] must be a triple"),
    ],
)
def test_scenario_fields_are_strictly_typed(fields, message):
    with pytest.raises(ValueError, match=message):
        Scenario(**{"start": (8.0, -5.0), "target": (5.0, 8.0), **fields})


FAMILY_RULES = {
    # name: (obstacle counts, radius range, Assumption 1, obstacles within link 1's reach, near-start)
    "random": ({1, 2, 3, 4}, (0.4, 1.0), True, 0, False),
    "clutter": ({5, 6, 7, 8}, (0.4, 1.0), True, 0, False),
    "near-start": ({2, 3, 4, 5}, (0.4, 1.0), True, 0, True),
    "tiny": (set(range(1, 9)), (0.01, 0.2), True, 0, False),
    "unassumed": ({2, 3, 4, 5}, (0.4, 1.0), False, 1, False),
    "unassumed-wide": ({2, 3, 4, 5}, (0.15, 1.4), False, 1, False),
}


@pytest.mark.parametrize("name", sorted(FAMILY_RULES))
def test_each_family_keeps_its_rules(name):
    from test_collision import arm_gap

    from arm_nav_env.scenario import FAMILIES, family

    counts_allowed, (r_low, r_high), assumption_1, inner, near_start = FAMILY_RULES[name]
    scenarios = family(name).draw(np.random.default_rng(8), 400, **ARM)
    assert family(name).draw(np.random.default_rng(8), 400, **ARM) == scenarios  # seeded
    assert FAMILIES[name].assumption_1 is assumption_1
    counts = set()
    for scenario in scenarios:
        validate(scenario, enforce_assumption_1=assumption_1)
        counts.add(len(scenario.obstacles))
        radii = [r for _, _, r in scenario.obstacles]
        assert r_low <= min(radii) and max(radii) <= r_high
        within_link_1 = sum(math.hypot(ox, oy) <= 6.0 + r for ox, oy, r in scenario.obstacles)
        assert within_link_1 >= inner if inner else within_link_1 == 0
        start = np.array([scenario.start[0]]), np.array([scenario.start[1]])
        gaps = [float(arm_gap(*start, [obstacle])[0]) for obstacle in scenario.obstacles]
        if near_start:  # one obstacle 0.1-0.5 m from the arm (measured by the oracle)
            assert any(0.1 - 1e-9 <= gap <= 0.5 + 1e-9 for gap in gaps)
        else:
            assert min(gaps) >= 0.3 - 1e-9
    assert counts == counts_allowed


def test_an_unknown_family_is_named():
    from arm_nav_env.scenario import family

    with pytest.raises(ValueError, match=r"scenario family must be one of \['clutter', .*got 'crowded'"):
        family("crowded")


def test_family_rules_are_checked():
    with pytest.raises(
        ValueError, match="inner_obstacles=1 must be >= 0, and > 0 only with assumption_1=False"
    ):
        RandomScenarioConfig(inner_obstacles=1)
    with pytest.raises(ValueError, match="near_start_clearance range must satisfy 0 < low <= high"):
        RandomScenarioConfig(near_start_clearance=(0.5, 0.1))


def test_a_mixture_draws_each_family_with_its_weight():
    from arm_nav_env.core import EnvParams

    params = EnvParams(scenario={"random": 1, "clutter": 3})
    drawn = params.draw([params.scenario] * 2000, np.random.default_rng(0))
    counts = np.array([len(s.obstacles) for s in drawn])
    # random has 1-4 obstacles, clutter 5-8: the count says which family drew each scenario.
    assert counts.min() >= 1 and counts.max() <= 8
    assert abs(np.mean(counts >= 5) - 0.75) < 0.03  # binomial sd 0.0097
    assert drawn == params.draw([params.scenario] * 2000, np.random.default_rng(0))


def test_random_in_a_mixture_follows_the_envs_random_rules_and_names_pick_one_family():
    import gymnasium as gym

    import arm_nav_env  # noqa: F401
    from arm_nav_env.core import EnvParams

    params = EnvParams(scenario=["random", "near-start"], min_random_obstacles=0, max_random_obstacles=0)
    counts = [len(s.obstacles) for s in params.draw([params.scenario] * 400, np.random.default_rng(1))]
    assert 0 in counts  # random's rows: no obstacles at all
    assert max(counts) <= 5 and sum(c > 0 for c in counts) > 100  # near-start: 1-4 plus its near one
    env = gym.make("TwoLinkArmObstacles-v0", scenario="tiny")
    for seed in range(20):
        env.reset(seed=seed)
        assert all(r <= 0.2 for _, _, r in env.unwrapped.scenario.obstacles)


def test_bad_mixtures_are_named():
    from arm_nav_env.core import EnvParams

    for scenario, message in (
        ({"random": -1}, r"scenario\['random'\] must be a finite weight >= 0"),
        ({"random": 0, "tiny": 0}, "must not all be 0"),
        ({"bogus": 1}, "mixture family must be one of"),
        ([], "needs at least one family"),
        ({"unassumed": 1}, "break Assumption 1; pass enforce_assumption_1=False"),
        ("unassumed", "break Assumption 1"),
        (["tiny", "tiny"], "given twice"),
    ):
        with pytest.raises(ValueError, match=message):
            EnvParams(scenario=scenario)
    assert EnvParams(scenario={"unassumed": 1}, enforce_assumption_1=False).scenario.names == ("unassumed",)


@pytest.mark.parametrize(
    ("scenario", "max_obstacles", "family", "most"),
    [
        ("clutter", 4, "clutter", 8),
        ("tiny", 7, "tiny", 8),
        ("near-start", 4, "near-start", 5),
        ("unassumed", 4, "unassumed", 5),
        ({"random": 1, "clutter": 1}, 6, "clutter", 8),
    ],
)
def test_a_family_that_draws_more_obstacles_than_slots_is_refused_at_construction(
    scenario, max_obstacles, family, most
):
    import gymnasium as gym

    message = f"family '{family}' draws up to {most} obstacles, more than max_obstacles={max_obstacles}"
    with pytest.raises(ValueError, match=message):
        gym.make(
            "TwoLinkArmObstacles-v0",
            scenario=scenario,
            max_obstacles=max_obstacles,
            enforce_assumption_1=False,
        )
    env = gym.make(
        "TwoLinkArmObstacles-v0",
        max_obstacles=max_obstacles,
        max_random_obstacles=min(4, max_obstacles),
        enforce_assumption_1=False,
    )
    with pytest.raises(ValueError, match=message):
        env.reset(options={"scenario": scenario})
    # One more slot than needed is accepted, and every seed's episode fits.
    env = gym.make(
        "TwoLinkArmObstacles-v0", scenario=scenario, max_obstacles=most, enforce_assumption_1=False
    )
    for seed in range(20):
        env.reset(seed=seed)


def test_slots_beyond_the_limit_are_refused_before_anything_is_built():
    from arm_nav_env.core import MAX_OBSTACLE_SLOTS, EnvParams

    with pytest.raises(ValueError, match=f"max_obstacles must be <= {MAX_OBSTACLE_SLOTS}, got 1000000"):
        EnvParams(max_obstacles=10**6)
    assert EnvParams(max_obstacles=MAX_OBSTACLE_SLOTS).observation_size > 0


# Fingerprints of 300 scenarios per family at seed 11, recorded from the sampler before it was compiled
# (commit 1fa241e, numpy throughout): the obstacle count and a weighted sum of every coordinate. A change in
# which candidate the sampler keeps moves them far; an ulp of round-off does not.
SAMPLER_FINGERPRINTS = {
    "clutter": (1927, 2237207.047782),
    "near-start": (1066, 605565.861781),
    "random": (758, 1913805.375763),
    "tiny": (1347, -29812.065412),
    "unassumed": (1041, 1616616.071429),
}


@pytest.mark.parametrize("name", sorted(SAMPLER_FINGERPRINTS))
def test_the_compiled_sampler_draws_the_scenarios_it_drew_before(name):
    from arm_nav_env.core import EnvParams
    from arm_nav_env.scenario import family_rng

    scenarios = EnvParams(enforce_assumption_1=False).draw([name] * 300, family_rng(11, name))
    total = sum(
        (k + 1)
        * (
            s.start[0] + 2 * s.start[1] + 3 * s.target[0] + 5 * s.target[1]
            + sum(7 * ox + 11 * oy + 13 * r for ox, oy, r in s.obstacles)
        )
        for k, s in enumerate(scenarios)
    )  # fmt: skip
    count, expected = SAMPLER_FINGERPRINTS[name]
    assert sum(len(s.obstacles) for s in scenarios) == count
    assert total == pytest.approx(expected, abs=1e-4)


@pytest.mark.parametrize("name", sorted(FAMILY_RULES))
def test_drawn_scenarios_are_what_the_checked_constructor_builds(name):
    # The sampler builds its scenarios without Scenario's checks: each must pass them unchanged.
    from arm_nav_env.scenario import family

    for drawn in family(name).draw(np.random.default_rng(21), 500, **ARM):
        checked = Scenario(drawn.start, drawn.target, drawn.target_radius, drawn.obstacles)
        assert checked == drawn and hash(checked) == hash(drawn)
        numbers = [*drawn.start, *drawn.target, drawn.target_radius, *(v for o in drawn.obstacles for v in o)]
        assert all(type(v) is float for v in numbers)
        assert type(drawn.obstacles) is tuple and all(type(o) is tuple for o in drawn.obstacles)
        assert math.dist(drawn.start, drawn.target) > drawn.target_radius


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"target_radius": 0.0}, r"config.target_radius must be finite and > 0, got 0.0"),
        ({"target_radius": math.nan}, r"config.target_radius must be finite and > 0, got nan"),
        ({"target_radius": "0.2"}, r"config.target_radius must be finite and > 0, got '0.2'"),
        (
            {"min_start_target_distance": 0.2},
            r"config.min_start_target_distance=0.2 must exceed target_radius=0.2",
        ),
    ],
)
def test_sampler_rules_that_would_draw_invalid_scenarios_are_refused(changes, message):
    with pytest.raises(ValueError, match=message):
        random_scenario(np.random.default_rng(0), **ARM, config=RandomScenarioConfig(**changes))
    # An integer radius is a number like any other, and scenarios hold it as a float.
    drawn = random_scenario(np.random.default_rng(0), **ARM, config=RandomScenarioConfig(target_radius=1))
    assert type(drawn.target_radius) is float and drawn.target_radius == 1.0
