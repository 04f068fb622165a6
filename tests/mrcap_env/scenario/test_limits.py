"""Values that cannot run, or cannot mean what they say, are refused at validation, naming the
field; hostile files are refused before they are built."""

from __future__ import annotations

import json
import re
import time

import pytest

from mrcap_env.errors import UsageError
from mrcap_env.scenario.config import (
    MAX_COORDINATE_M,
    MAX_EVENTS,
    MAX_GOAL_TOLERANCE_M,
    MAX_HEADING_RAD,
    MAX_OBSTACLES,
    MAX_ROBOTS,
    Disturbance,
    RobotFailure,
)
from mrcap_env.scenario.files import MAX_DOCUMENT_DEPTH, MAX_DOCUMENT_NODES, load_scenario
from mrcap_env.scenario.presets import make_scenario
from training.common.scenarios import MAX_PLANNER_N, read_scenario

FIELDS = [
    ("start", (0.0, 0.0, 1e17), "start"),
    ("start", (0.0, 0.0, -MAX_HEADING_RAD * 1.01), "start"),
    ("goal", (5.0, 0.0, 1e9), "goal"),
    ("goal", (1e7, 0.0, 0.0), "goal"),
    ("start", (0.0, -MAX_COORDINATE_M * 2, 0.0), "start"),
    ("n_robots", MAX_ROBOTS + 1, "n_robots"),
    ("n_robots", 10**9, "n_robots"),
    ("obstacles", ((1e6, 0.0, 0.1),), "obstacles[0]"),
    ("obstacles", ((3.0, 0.0, 1e5),), "obstacles[0]"),
    ("payload_size", (1e9, 1.0), "payload_size"),
    ("system_radius", 1e12, "system_radius"),
    ("time_limit", 1e12, "time_limit"),
    ("dt", 1e-9, "dt"),
    ("start_jitter", 1e9, "start_jitter"),
    ("n_obstacle_obs", 10**7, "n_obstacle_obs"),
    ("formation", ((1e9, 0.0), (1e9, 1.5), (1e9, 3.0), (1e9, 4.5)), "formation"),
    ("formation", ((1.0, 1e17), (1.0, 1.5), (1.0, 3.0), (1.0, 4.5)), "formation"),
    ("length", 1e6, "robot.length"),
    ("wheel_radius", 1e4, "robot.wheel_radius"),
    ("events", (RobotFailure(time=1.0, robot=0), RobotFailure(time=2.0, robot=0)), "events"),
    ("events", (RobotFailure(time=1.0, robot=1), RobotFailure(time=1.0, robot=1,
                                                              mode="unpowered")), "events"),
]  # fmt: skip


@pytest.mark.parametrize("field, value, named", FIELDS)
def test_absurd_values_are_refused_naming_the_field(field, value, named) -> None:
    with pytest.raises(ValueError, match=named.replace(".", r"\.").replace("[", r"\[")):
        make_scenario("exp1", **{field: value})


@pytest.mark.parametrize("kwargs", [{"dx": 1e9}, {"dy": -1e7}, {"impulse": (1e9, 0.0)},
                                    {"impulse": (0.0, -1e5)}])  # fmt: skip
def test_absurd_disturbances_are_refused(kwargs) -> None:
    with pytest.raises(ValueError, match="disturbance"):
        Disturbance(time=1.0, **kwargs)


def test_largest_allowed_values_still_build() -> None:
    make_scenario("open", start=(0.0, 0.0, MAX_HEADING_RAD), goal=(MAX_COORDINATE_M - 5, 0, 0))


PLANNERS = [
    ({"N": MAX_PLANNER_N + 1}, "planner.N"),
    ({"N": 100000}, "planner.N"),
    ({"N": 600}, "N x robots"),
    ({"max_iterations": 10**9}, "planner.max_iterations"),
]


@pytest.mark.parametrize("planner, message", PLANNERS)
def test_planners_that_would_explode_are_refused(planner, message, tmp_path) -> None:
    path = tmp_path / "s.yaml"
    robots = 512 if "x robots" in message else 4
    path.write_text(f"name: s\ngoal: [5, 0]\nrobots: {{count: {robots}, formation: ring}}\n"
                    f"planner: {json.dumps(planner)}\n")  # fmt: skip
    with pytest.raises(UsageError) as info:
        read_scenario(str(path))
    assert message in str(info.value).replace("(robots + obstacles)", "robots")


def _bomb(levels: int, width: int = 10) -> str:
    lines = ["a0: &a0 [" + ", ".join(["1"] * width) + "]"]
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    return "\n".join(lines) + f"\nname: *a{levels - 1}\n"


DOCUMENTS = [
    ("bomb.yaml", _bomb(9), "expands to more than"),
    ("bomb6.yaml", _bomb(7, 8), "expands to more than"),
    ("self.yaml", "name: &a [*a]\n", "alias refers to"),
    ("loop.yaml", "obstacles: &o {a: [*o]}\n", "alias refers to"),
    ("deep.yaml", "name: " + "[" * (MAX_DOCUMENT_DEPTH + 5) + "]" * (MAX_DOCUMENT_DEPTH + 5),
     "nested deeper"),
    ("deeper.yaml", "name: " + "[" * 20000 + "]" * 20000, "nested"),
    ("deep.json", '{"name": ' + "[" * 100000 + "]" * 100000 + "}", "nested deeper"),
    ("map.json", '{"name": ' + '{"a": ' * 200 + "1" + "}" * 200 + "}", "nested deeper"),
]  # fmt: skip


@pytest.mark.parametrize("name, text, message", DOCUMENTS, ids=[d[0] for d in DOCUMENTS])
def test_hostile_documents_are_refused_naming_the_file(name, text, message, tmp_path) -> None:
    from training.experiments.sweep.space_file import load_space

    path = tmp_path / name
    path.write_text(text)
    for reader in (load_scenario, load_space):
        with pytest.raises(UsageError) as info:
            reader(path)
        assert message in str(info.value) and str(path) in str(info.value)
        assert "\n" not in str(info.value)


def test_documents_within_the_limits_are_read(tmp_path) -> None:
    path = tmp_path / "ok.yaml"
    path.write_text("anchor: &p [1.0, 0.0]\nname: ok\ngoal: [5, 0]\nobstacles: [*p]\n")
    with pytest.raises(UsageError, match="anchor"):  # an unknown key, so it was read
        load_scenario(path)
    assert MAX_DOCUMENT_NODES >= 10_000


TINY_POSITIVE = [
    ("length", 1e-300, "robot.length"),
    ("wheel_radius", 1e-300, "robot.wheel_radius"),
    ("mass", 1e-300, "robot.mass"),
    ("payload_size", (1e-300, 1e-300), "payload_size"),
    ("payload_mass", 1e-300, "payload_mass"),
    ("obstacles", ((3.0, 3.0, 1e-300),), "obstacles[0]"),
]


@pytest.mark.parametrize("field, value, named", TINY_POSITIVE)
def test_tiny_positive_sizes_and_masses_are_refused(field, value, named) -> None:
    with pytest.raises(ValueError, match=named.replace(".", r"\.").replace("[", r"\[")):
        make_scenario("tiny", **{field: value})


def test_goal_tolerance_is_bounded() -> None:
    with pytest.raises(ValueError, match="goal_tolerance.*MAX_GOAL_TOLERANCE_M"):
        make_scenario("exp1", goal_tolerance=1e300)
    assert make_scenario("exp1", goal_tolerance=MAX_GOAL_TOLERANCE_M).goal_tolerance == 1.0


WRONG_KINDS = [
    ("robot", 5, "scenario.robot=5: expected a RobotSpec"),
    ("layout", 5, "scenario.layout=5: expected a RandomLayout"),
    ("events", 5, "scenario.events=5: expected a list"),
    ("events", [5], "scenario.events=(5,): expected a list"),
    ("planner", 5, "scenario.planner=5: expected a mapping"),
    ("start", None, "scenario.start=None: expected"),
    ("goal", "far", "scenario.goal='far': expected"),
    ("n_robots", 2.5, "scenario.n_robots=2.5: expected an integer"),
    ("obstacles", [[1, 2]], "scenario.obstacles=((1.0, 2.0),): expected"),
    ("reward", 5, "scenario.reward=5: expected a RewardWeights"),
    ("formation", 5, "scenario.formation=5: expected text or a list"),
    ("dt", "fast", "scenario.dt='fast': expected a number"),
    ("mass", "heavy", "robot.mass='heavy': expected a number"),
    ("robot", {"mas": 3.0}, "unknown robot field 'mas'; did you mean 'mass'"),
    ("layout", {"aera": [0, 0, 9, 9]}, "unknown layout field 'aera'; did you mean 'area'"),
]


@pytest.mark.parametrize("field, value, message", WRONG_KINDS)
def test_a_field_of_the_wrong_kind_is_named(field, value, message) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        make_scenario("tiny", **{field: value})


def test_nested_fields_take_mappings() -> None:
    scenario = make_scenario(
        "tiny",
        robot={"mass": 3.0},
        layout={"area": [-1.0, -4.0, 12.0, 4.0]},
        events=[{"time": 1.0, "dy": 0.1}, {"time": 2.0, "robot": 1}],
    )
    assert scenario.robot.mass == 3.0 and scenario.layout.area == (-1.0, -4.0, 12.0, 4.0)
    assert [type(e) for e in scenario.events] == [Disturbance, RobotFailure]


def test_the_envs_name_the_field_too() -> None:
    import gymnasium as gym

    import mrcap_env  # noqa: F401

    with pytest.raises(ValueError, match=r"scenario\.robot=5"):
        gym.make("mrcap/Transport-v0", scenario="tiny", robot=5)
    env = gym.make("mrcap/Transport-v0", scenario="tiny", robot={"mass": 2.5})
    assert env.unwrapped.scenario.robot.mass == 2.5
    for seed in (1.5, -1, "1", True):
        with pytest.raises(ValueError, match=r"reset\(seed\)="):
            env.reset(seed=seed)
    with pytest.raises(ValueError, match=r"num_envs=1000000: at most 4096 teams"):
        gym.make_vec("mrcap/Transport-v0", scenario="tiny", num_envs=10**6)
    vec = gym.make_vec("mrcap/Transport-v0", scenario="tiny", num_envs=2)
    with pytest.raises(ValueError, match=r"reset\(seed\)\[1\]=2.5"):
        vec.reset(seed=[1, 2.5])


@pytest.mark.parametrize("field, limit", [("obstacles", MAX_OBSTACLES), ("events", MAX_EVENTS)])
def test_long_lists_are_refused_by_their_length_first(field, limit) -> None:
    row = (50.0, 50.0, 0.05) if field == "obstacles" else Disturbance(time=1.0)
    with pytest.raises(ValueError, match=f"scenario.{field}: {limit + 1:,} entries"):
        make_scenario("tiny", **{field: (row,) * (limit + 1)})


def test_a_file_of_100000_disturbances_is_refused_at_once(tmp_path) -> None:
    path = tmp_path / "d.yaml"
    path.write_text("goal: [5, 0]\ndisturbance:\n" + "  - {time: 1, dx: 0.01}\n" * 100_000)
    began = time.monotonic()
    with pytest.raises(UsageError, match=r"d\.yaml: the scenario file is .* bytes, above"):
        load_scenario(path)
    assert time.monotonic() - began < 1.0
    text = "goal: [5, 0]\nplanner: {Ts: 1.0}\ndisturbance:\n" + "  - {time: 1}\n" * (MAX_EVENTS + 1)
    with pytest.raises(UsageError, match=f"events: {MAX_EVENTS + 1:,} entries"):
        load_scenario(text)


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_integers_of_thousands_of_digits_are_refused_naming_the_file(suffix, tmp_path) -> None:
    path = tmp_path / f"s{suffix}"
    path.write_text(json.dumps({"goal": [5, 0], "n_robots": int("9" * 4000)}))
    with pytest.raises(UsageError, match=f"s\\{suffix}.*4000 digits.*MAX_INTEGER_DIGITS"):
        load_scenario(path)


def test_a_layout_no_draw_satisfies_is_a_one_line_usage_error() -> None:
    import numpy as np

    from mrcap_env.scenario.presets import sample_layout

    with pytest.raises(ValueError, match=r"layout\.area.*cannot hold a start and a goal"):
        make_scenario("random", layout={"area": [0.0, 0.0, 4.0, 4.0]})
    crowded = make_scenario("random", layout={"area": [0.0, 0.0, 7.0, 7.0],
                                              "n_obstacles": [40, 40],
                                              "obstacle_radius": [0.4, 0.5]})  # fmt: skip
    with pytest.raises(UsageError, match="layout: no feasible random layout"):
        sample_layout(crowded, np.random.default_rng(0))
