"""Scenario files: one schema for YAML and JSON, round trips, and errors that name the field."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mrcap_env import PRESETS, Scenario, make_scenario
from mrcap_env.scenario.config import Disturbance, RobotFailure, RobotSpec
from mrcap_env.scenario.files import (
    POINT_OBSTACLE_RADIUS,
    ScenarioFileError,
    StepDisturbance,
    dump_scenario,
    load_scenario,
    plan_step_at,
    plan_step_time,
    scenario_from_dict,
    scenario_to_dict,
)

EXAMPLE = Path(__file__).parents[3] / "examples" / "my-slalom.yaml"


@pytest.mark.parametrize("name", PRESETS)
def test_every_preset_round_trips_through_yaml_and_json(name, tmp_path) -> None:
    preset = PRESETS[name]
    assert load_scenario(dump_scenario(preset)) == preset
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(scenario_to_dict(preset)))
    assert load_scenario(path) == preset


def test_dump_is_the_commented_form_of_the_issue() -> None:
    text = dump_scenario(PRESETS["hw-disturbance"])
    for line in (
        "name: hw-disturbance",
        "start: [0.0, 0.0, 0.0]  # x [m], y [m], heading [rad]",
        "  formation: hardware",
        "planner: {N: 10}",
        "disturbance: {time: 30.0, dx: 0.0, dy: 0.4}",
        "time_limit: ",
    ):
        assert line in text
    assert "Episode truncation time [s]" in text  # units come from the config docstrings


def test_the_example_file_reads_as_the_issue_describes() -> None:
    scenario = load_scenario(EXAMPLE)
    assert scenario.name == "my-slalom" and scenario.n_robots == 4
    assert scenario.start == (-2.0, 0.0, 0.0) and scenario.goal == (7.0, 0.0, 0.0)
    assert scenario.obstacles == ((1.0, 0.4, POINT_OBSTACLE_RADIUS),
                                  (2.0, -0.4, POINT_OBSTACLE_RADIUS))  # fmt: skip
    np.testing.assert_allclose(scenario.formation_offsets, np.abs(scenario.formation_offsets)
                               * np.sign([[1, 1], [-1, 1], [-1, -1], [1, -1]]))  # fmt: skip
    assert scenario.planner == {"N": 20, "Ts": 8.0}
    (event,) = scenario.events
    assert event == StepDisturbance(step=3, time=plan_step_time(3, 8.0), dx=0.0, dy=0.4)
    assert load_scenario(dump_scenario(scenario)) == scenario


def test_yaml_and_json_give_the_same_scenario(tmp_path) -> None:
    data = {"goal": [5, 1], "obstacles": [[2, 0.2], [3, -1, 0.3]], "planner": {"N": 8},
            "robots": {"formation": "ring", "count": 3, "mass": 2.5},
            "failure": {"time": 4, "robot": 2, "mode": "unpowered"}}  # fmt: skip
    path = tmp_path / "s.json"
    path.write_text(json.dumps(data))
    from_json = load_scenario(path)
    (tmp_path / "s.yaml").write_text(dump_scenario(from_json))
    assert load_scenario(tmp_path / "s.yaml") == from_json
    assert from_json.name == "s" and from_json.goal == (5.0, 1.0, 0.0)
    assert from_json.robot == RobotSpec(mass=2.5)
    assert from_json.events == (RobotFailure(time=4.0, robot=2, mode="unpowered"),)


def test_formation_by_list_sets_the_count_and_yaml_reads_exponents() -> None:
    scenario = load_scenario("goal: [4, 0]\nrobots: {formation: [[0.5, 0], [0.5, 3.1416]]}\n"
                             "dt: 1e-2\ncontrol_period: 1e-1\n")  # fmt: skip
    assert scenario.n_robots == 2 and scenario.dt == 0.01 and scenario.control_period == 0.1
    name = dataclasses.replace(scenario, name="1e3")
    assert load_scenario(dump_scenario(name)).name == "1e3"


def test_time_only_and_step_only_disturbances() -> None:
    timed = load_scenario("goal: [5, 0]\ndisturbance: {time: 30.0, dy: 0.4}\n")
    assert timed.events == (Disturbance(time=30.0, dy=0.4),)
    assert plan_step_at(30.0, 8.0) == 3 and plan_step_at(0.0, 8.0) == 0


@given(step=st.integers(0, 500), Ts=st.floats(1e-3, 100.0))
def test_plan_step_at_inverts_plan_step_time(step, Ts) -> None:
    assert plan_step_at(plan_step_time(step, Ts), Ts) == step


@st.composite
def scenarios(draw) -> Scenario:
    n = draw(st.integers(1, 6))
    coordinate = st.floats(-50, 50, allow_nan=False)
    formation = draw(
        st.one_of(
            st.sampled_from(["square", "ring", "grid"]),
            st.just(tuple((0.25 * n + 0.5, 2 * np.pi * i / n) for i in range(n))),
        )
    )
    far = [
        (x, abs(y) + 5.0, r)
        for x, y, r in draw(
            st.lists(st.tuples(coordinate, coordinate, st.floats(0.01, 1.0)), max_size=4)
        )
    ]
    events = draw(
        st.lists(
            st.one_of(
                st.builds(Disturbance, time=st.floats(0, 1e3), dx=coordinate, dy=coordinate),
                st.builds(StepDisturbance, step=st.integers(0, 30), time=st.floats(0, 1e3)),
                st.builds(RobotFailure, time=st.floats(0, 1e3), robot=st.integers(0, n - 1)),
            ),
            max_size=2,
        )
    )
    events.sort(key=lambda e: isinstance(e, RobotFailure))  # the order a file keeps
    failing = [e.robot for e in events if isinstance(e, RobotFailure)]
    if len(failing) != len(set(failing)):  # a robot fails once
        events = events[:-1]
    return make_scenario("open", name=draw(st.text(max_size=12)), n_robots=n,
                         formation=formation, obstacles=tuple(far), start=(0.0, -20.0, 1.0),
                         goal=(draw(coordinate), -20.0, 0.0), events=tuple(events),
                         payload_mass=draw(st.floats(0.1, 50.0)),
                         planner=draw(st.dictionaries(st.sampled_from(["N", "Ts"]),
                                                      st.integers(1, 50))))  # fmt: skip


@given(scenario=scenarios())
def test_any_scenario_round_trips(scenario) -> None:
    assert load_scenario(dump_scenario(scenario)) == scenario
    assert scenario_from_dict(json.loads(json.dumps(scenario_to_dict(scenario)))) == scenario


@pytest.mark.parametrize(("text", "message"), [
    ("start: [0, 0]\n", r"^scenario text: goal: missing"),
    ("goal: [5, 0]\nobstacles: [[0.3, 0.0]]\n", r"^scenario text: start=.*overlaps obstacle"),
    ("goal: [5, 0]\nrobots: {formation: [[0.1, 0.0], [0.1, 0.5]]}\n",
     r"robots\.formation: robots 0 and 1 are 0\.049 m apart"),
    ("goal: [5, 0]\nrobots: {count: 3, formation: [[0.6, 0], [0.6, 3]]}\n",
     r"robots\.formation has 2 entries but robots\.count=3"),
    ("goal: origin\n", r"goal: expected \[x, y\] or \[x, y, heading\].*got 'origin'"),
    ("goal: [5, 0]\nrobots: {count: 4.5}\n", r"robots\.count: expected an integer, got 4\.5"),
    ("goal: [5, 0]\npayload_mass: heavy\n", r"payload_mass: expected a number, got 'heavy'"),
    ("goal: [5, 0]\nobstacles: [[1.0]]\n", r"obstacles\[0\]: expected \[x, y\]"),
    ("goal: [5, 0]\nobstacle: [[1, 2]]\n", r"obstacle: unknown key; did you mean 'obstacles'\?"),
    ("goal: [5, 0]\nrobots: {cout: 4}\n", r"robots\.cout: unknown key; did you mean 'count'\?"),
    ("goal: [5, 0]\nrobots: {mass: -1}\n", r"robots\.mass=-1\.0: must be finite and > 0"),
    ("goal: [5, 0]\ngoal: [6, 0]\n", r"line 2, column 1: duplicate key 'goal'"),
    ("goal: [5, 0\n", r"not valid YAML at line 2"),
    ("goal: [5, 0]\ndisturbance: {dx: 0.1}\n", r"disturbance: give `step`.*and/or `time`"),
    ("goal: [5, 0]\ndisturbance: {step: 2}\n", r"disturbance\.time: missing.*planner\.Ts"),
    ("goal: [5, 0]\ndisturbance: [{time: 1}, {time: -2}]\n", r"disturbance\[1\]\.time=-2\.0"),
    ("goal: [5, 0]\nfailure: {time: 3, robot: 7}\n", r"failure\.robot=7: must be < robots"),
    ("goal: [5, 0]\nfailure: {time: 3, robot: 1, mode: x}\n", r"failure\.mode: expected one"),
    ("goal: [5, 0]\nlayout: {area: [0, 0, 1]}\n", r"layout\.area: expected a list of 4"),
    ("goal: [5, 0]\nplanner: [1, 2]\n", r"planner: expected a mapping"),
    ("- 1\n- 2\n", r"the top level: expected a mapping of scenario keys"),
])  # fmt: skip
def test_bad_files_name_the_field_in_one_line(text, message) -> None:
    with pytest.raises(ScenarioFileError, match=message) as error:
        load_scenario(text)
    assert "\n" not in str(error.value)


def test_file_errors_name_the_file(tmp_path) -> None:
    with pytest.raises(ScenarioFileError, match=r"nope\.yaml: cannot read"):
        load_scenario(tmp_path / "nope.yaml")
    path = tmp_path / "bad.json"
    path.write_text('{"goal": [5, 0], "goal": [1, 0]}')
    with pytest.raises(ScenarioFileError, match=r"bad\.json: not valid JSON: duplicate key"):
        load_scenario(path)


def test_the_env_layer_reads_files_without_the_policies() -> None:
    code = (
        "import sys, mrcap_env.scenario.files as f; f.load_scenario(sys.argv[1]); "
        "assert not [m for m in sys.modules if m.split('.')[0] in ('policies', 'training')]"
    )
    subprocess.run([sys.executable, "-c", code, str(EXAMPLE)], check=True)
