"""The reference shapes: each starts at the start, ends at the goal, with the expected extent."""

import numpy as np
import pytest

from mrcap_env import make_scenario
from mrcap_env.envs.transport import TransportEnv
from policies.expert import PlannerExpert
from policies.planning.references import (
    CIRCLE_RADIUS_M,
    SINE_AMPLITUDE_M,
    circle_path,
    shaped_reference,
    sine_path,
)
from training.experiments.rollout import run_episode

START, GOAL = np.array([1.0, -2.0]), np.array([5.0, 1.0])  # 5 m apart


def _offsets(path: np.ndarray) -> np.ndarray:
    """Signed distance of each pose to the start-goal line, left of travel positive [m]."""
    d = (GOAL - START) / np.linalg.norm(GOAL - START)
    rel = path - START
    return d[0] * rel[:, 1] - d[1] * rel[:, 0]


@pytest.mark.parametrize("shape", ["sine", "circle"])
def test_shape_runs_from_start_to_goal_evenly(shape: str) -> None:
    ref, u_ref = shaped_reference(shape, START, GOAL, 40, 2.0)
    assert ref.shape == (41, 2) and u_ref.shape == (40, 2)
    np.testing.assert_allclose(ref[0], START)
    np.testing.assert_allclose(ref[-1], GOAL)
    speeds = np.linalg.norm(u_ref, axis=1)
    np.testing.assert_allclose(speeds, speeds.mean(), rtol=0.05)


def test_sine_has_the_amplitude_on_both_sides() -> None:
    offsets = _offsets(sine_path(START, GOAL, 201))
    assert offsets.max() == pytest.approx(SINE_AMPLITUDE_M, abs=0.01)
    assert offsets.min() == pytest.approx(-SINE_AMPLITUDE_M, abs=0.01)
    assert np.argmax(offsets) < np.argmin(offsets)  # left first


def test_circle_is_the_half_circle_on_the_diameter() -> None:
    path = circle_path(START, GOAL, 201)
    centre = (START + GOAL) / 2
    np.testing.assert_allclose(np.linalg.norm(path - centre, axis=1), 2.5, atol=1e-3)
    assert _offsets(path).max() == pytest.approx(2.5, abs=0.01)
    assert _offsets(path).min() > -1e-9


def test_circle_without_distance_is_a_full_circle_back_to_the_start() -> None:
    path = circle_path(START, START, 101)
    np.testing.assert_allclose(path[0], START)
    np.testing.assert_allclose(path[-1], START, atol=1e-9)
    centre = START + [0.0, CIRCLE_RADIUS_M]
    np.testing.assert_allclose(np.linalg.norm(path - centre, axis=1), CIRCLE_RADIUS_M, atol=1e-3)
    assert path[:, 1].max() == pytest.approx(START[1] + 2 * CIRCLE_RADIUS_M, abs=1e-3)


def test_unknown_shape_suggests_the_closest() -> None:
    with pytest.raises(ValueError, match="did you mean 'sine'"):
        shaped_reference("sinus", START, GOAL, 10, 1.0)
    with pytest.raises(ValueError, match="did you mean 'circle'"):
        PlannerExpert("exp2", reference="circel")


@pytest.mark.parametrize("mode", ["paper", "continuous"])
@pytest.mark.parametrize(("shape", "extent"), [("sine", SINE_AMPLITUDE_M), ("circle", None)])
def test_expert_reaches_the_goal_along_the_shape(
    shape: str, extent: float | None, mode: str
) -> None:
    scenario = make_scenario("exp2", planner={"N": 10})
    expert = PlannerExpert(scenario, mode=mode, reference=shape)
    episode = run_episode(TransportEnv(scenario), expert, seed=0)
    m = episode.metrics
    assert m["success"] and m["collisions"] == 0, m
    start, goal = np.asarray(scenario.start[:2]), np.asarray(scenario.goal[:2])
    d = (goal - start) / np.linalg.norm(goal - start)
    rel = episode.trace.centroid_xy - start
    away = np.abs(d[0] * rel[:, 1] - d[1] * rel[:, 0]).max()  # farthest from the straight line
    expected = np.linalg.norm(goal - start) / 2 if extent is None else extent
    assert away == pytest.approx(expected, rel=0.15)
