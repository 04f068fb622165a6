"""The tyre-model table: every name a scenario accepts drives both worlds alike."""

from __future__ import annotations

import numpy as np
import pytest

from mrcap_env.scenario.config import TRACTIONS
from mrcap_env.scenario.presets import make_scenario
from mrcap_env.world.batch import BatchWorld
from mrcap_env.world.physics import World
from mrcap_env.world.traction import MODELS, traction_model


def test_the_scenario_accepts_exactly_the_tables_models() -> None:
    assert TRACTIONS == tuple(MODELS)
    with pytest.raises(ValueError, match="traction"):
        make_scenario("open", traction="nope")


@pytest.mark.parametrize("name", list(MODELS))
def test_each_model_moves_the_team_the_same_in_both_worlds(name: str) -> None:
    model = traction_model(name)
    assert model.acts_on in ("control_velocity", "robot_force")
    sc = make_scenario("open", n_robots=2, traction=name)
    single = World(sc, np.array(sc.start), np.zeros((0, 3)))
    batch = BatchWorld([sc])
    batch.reset_team(0, np.array(sc.start), np.zeros((0, 3)))
    wheels = np.full((2, 2), 0.5 * sc.robot.max_wheel_speed)
    for _ in range(20):
        single.step(wheels)
        batch.step(wheels[None])
    moved = single.state().payload_pose[:2] - np.asarray(sc.start)[:2]
    assert np.hypot(*moved) > 0.1
    np.testing.assert_array_equal(batch.state().payload_pose[0], single.state().payload_pose)
