"""`Scenario.checks`: the kinematic world takes the layouts the authors' code runs."""

import numpy as np
import pytest

from mrcap_env.envs.transport import TransportEnv
from mrcap_env.scenario.files import load_scenario
from mrcap_env.scenario.presets import make_scenario
from policies.kinematic.pure_simulation import square_formation
from policies.kinematic.run import run_scenario
from training.common.scenarios import read_scenario

PAPER_LAYOUT = """
start: [-2, 0]
goal: [7, 0]
obstacles: [[1, 0.4], [2, -0.4], [3, -0.6], [4, 0.7], [5, 0.4], [-1.8, 0.3]]
robots: {count: 8, formation: stacked}
"""
"""Eight robots on the code's four points, and a pole under the team's footprint at start."""


def test_the_physics_checks_refuse_the_paper_layout() -> None:
    with pytest.raises(ValueError, match="robots 0 and 4"):
        load_scenario(PAPER_LAYOUT)
    with pytest.raises(ValueError, match="overlaps obstacle"):
        make_scenario("open", obstacles=((0.0, 0.3, 0.05),))


def test_the_kinematic_world_runs_it_and_says_which_checks_applied(tmp_path) -> None:
    path = tmp_path / "paper.yaml"
    path.write_text(PAPER_LAYOUT)
    scenario = read_scenario(str(path), "kinematic")
    assert scenario.checks == "kinematic"
    run = run_scenario(scenario, "fg")
    np.testing.assert_array_equal(run.task.formation, square_formation(8))
    assert run.record["steps"] == 20 and np.isfinite(run.record["distance_to_goal_m"])
    assert any("not applied" in note and "obstacle" in note for note in run.notes)


def test_a_physics_world_refuses_a_kinematic_only_scenario() -> None:
    scenario = load_scenario(PAPER_LAYOUT, checks="kinematic")
    with pytest.raises(ValueError, match="robots 0 and 4"):
        TransportEnv(scenario).reset(seed=0)
    overlapping = make_scenario("open", obstacles=((0.0, 0.3, 0.05),), checks="kinematic")
    with pytest.raises(ValueError, match="overlaps obstacle"):
        TransportEnv(overlapping).reset(seed=0)


def test_checks_are_validated_and_written_to_files() -> None:
    with pytest.raises(ValueError, match="scenario.checks"):
        make_scenario("open", checks="none")
    scenario = load_scenario(PAPER_LAYOUT, checks="kinematic")
    assert load_scenario("goal: [1, 0]\nchecks: kinematic\n").checks == "kinematic"
    from mrcap_env.scenario.files import dump_scenario

    assert load_scenario(dump_scenario(scenario)) == scenario
