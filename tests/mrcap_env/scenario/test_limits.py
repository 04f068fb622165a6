"""Values that cannot run, or cannot mean what they say, are refused at validation, naming the
field; hostile files are refused before they are built."""

from __future__ import annotations

import json

import pytest

from mrcap_env.errors import UsageError
from mrcap_env.scenario.config import (
    MAX_COORDINATE_M,
    MAX_HEADING_RAD,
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
