"""The pygame renderer: frame format, determinism, what changes the picture, headless import."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from mrcap_env.kinematics import attachment_points
from mrcap_env.render import FORCE_FULL_SCALE, Renderer, View, force_color
from mrcap_env.scenario.config import Scenario
from mrcap_env.scenario.presets import PRESETS, make_scenario
from mrcap_env.state import WorldState

SIZE = (320, 240)


def team_state(scenario: Scenario, pose: np.ndarray | None = None, **changes) -> WorldState:
    """A resting team at `pose` (default: the start), robots on their attachment points."""
    pose = np.asarray(scenario.start if pose is None else pose, dtype=float)
    n = scenario.n_robots
    robots = np.column_stack([attachment_points(pose, scenario.formation_offsets), [pose[2]] * n])
    state = WorldState(
        time=1.5,
        payload_pose=pose,
        payload_twist=np.zeros(3),
        robot_poses=robots,
        robot_wheels=np.zeros((n, 2)),
        robot_commands=np.zeros((n, 2)),
        robot_alive=np.ones(n, dtype=bool),
        lateral_speed=np.zeros(n),
        joint_force=np.linspace(0.0, 60.0, n),
        joint_error=np.zeros(n),
        clearance=0.8,
        contact=False,
    )
    return dataclasses.replace(state, **changes)


@pytest.fixture
def scenario() -> Scenario:
    return make_scenario("hw-obstacles")


@pytest.fixture
def renderer(scenario: Scenario):
    r = Renderer(scenario, *SIZE)
    yield r
    r.close()


def draw(renderer: Renderer, state: WorldState, **kwargs) -> np.ndarray:
    sc = renderer.scenario
    obstacles = np.asarray(sc.obstacles, dtype=float).reshape(-1, 3)
    return renderer.draw(state, obstacles, np.asarray(sc.start), np.asarray(sc.goal), **kwargs)


@pytest.mark.parametrize("scenario", PRESETS.values(), ids=PRESETS.keys())
def test_rgb_array_is_height_width_3_uint8(scenario: Scenario) -> None:
    renderer = Renderer(scenario, *SIZE)
    frame = draw(renderer, team_state(scenario))
    assert frame.shape == (SIZE[1], SIZE[0], 3)
    assert frame.dtype == np.uint8
    assert frame.flags.writeable and frame.flags.c_contiguous
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 10  # something was drawn
    renderer.close()


def test_same_state_gives_identical_frames(renderer: Renderer, scenario: Scenario) -> None:
    state = team_state(scenario, contact=True)
    plan = np.column_stack([np.linspace(0.0, 3.0, 12), np.sin(np.linspace(0.0, 3.0, 12))])
    first = draw(renderer, state, planned_path=plan)
    again = draw(renderer, state, planned_path=plan)
    fresh = draw(Renderer(scenario, *SIZE), state, planned_path=plan)
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(first, fresh)


def test_frame_changes_when_the_payload_moves(renderer: Renderer, scenario: Scenario) -> None:
    here = draw(renderer, team_state(scenario))
    moved = draw(renderer, team_state(scenario, np.asarray(scenario.start) + [0.5, 0.1, 0.3]))
    assert np.any(here != moved)


@pytest.mark.parametrize(
    "change",
    [
        lambda n: {"contact": True},
        lambda n: {"robot_alive": np.arange(n) < n - 1},
        lambda n: {"joint_force": np.full(n, 100.0)},
        lambda n: {"time": 99.0},
    ],
    ids=["contact", "failed-robot", "joint-force", "time"],
)
def test_state_fields_show_in_the_frame(renderer: Renderer, scenario: Scenario, change) -> None:
    changed = team_state(scenario, **change(scenario.n_robots))
    assert np.any(draw(renderer, team_state(scenario)) != draw(renderer, changed))


def test_paths_show_in_the_frame(renderer: Renderer, scenario: Scenario) -> None:
    state = team_state(scenario)
    path = np.column_stack([np.linspace(0.0, 3.0, 10), 0.5 * np.sin(np.linspace(0.0, 3.0, 10))])
    plain = draw(renderer, state)
    assert np.any(plain != draw(renderer, state, planned_path=path))
    assert np.any(plain != draw(renderer, state, reference_path=path))
    np.testing.assert_array_equal(plain, draw(renderer, state, planned_path=np.zeros((0, 2))))


def test_frames_without_a_font(monkeypatch: pytest.MonkeyPatch, scenario: Scenario) -> None:
    import pygame.font

    def no_font(*args, **kwargs):
        raise pygame.error("font module not available")

    monkeypatch.setattr(pygame.font, "Font", no_font)
    frame = draw(Renderer(scenario, *SIZE), team_state(scenario))
    assert frame.shape == (SIZE[1], SIZE[0], 3)


def test_view_keeps_aspect_and_points_y_up() -> None:
    view = View.fit(np.array([[0.0, 0.0, 1.0], [4.0, 0.0, 1.0]]), (400, 400), margin=0.0)
    assert view.scale == pytest.approx(400 / 6.0)
    centre, up, right = view.px(np.array([[2.0, 0.0], [2.0, 1.0], [3.0, 0.0]]))
    np.testing.assert_allclose(centre, [200.0, 200.0])
    assert up[1] < centre[1] and right[0] > centre[0]
    np.testing.assert_allclose(up - centre, [0.0, -view.scale])
    np.testing.assert_allclose(right - centre, [view.scale, 0.0])
    np.testing.assert_allclose(view.world(view.px(np.array([1.25, -0.5]))), [1.25, -0.5])


def test_force_colour_runs_green_to_red() -> None:
    r0, g0, b0 = force_color(0.0)
    r1, g1, b1 = force_color(FORCE_FULL_SCALE)
    assert g0 > r0 and g0 > b0
    assert r1 > g1 and r1 > b1
    assert force_color(10 * FORCE_FULL_SCALE) == force_color(FORCE_FULL_SCALE)
    assert force_color(-5.0) == force_color(0.0)


def test_invalid_arguments_raise(scenario: Scenario) -> None:
    with pytest.raises(ValueError, match="mode"):
        Renderer(scenario, mode="ascii")
    with pytest.raises(ValueError, match="fps"):
        Renderer(scenario, fps=0)


def test_close_is_idempotent(renderer: Renderer, scenario: Scenario) -> None:
    draw(renderer, team_state(scenario))
    renderer.close()
    renderer.close()


def test_importing_the_renderer_does_not_import_pygame() -> None:
    code = "import sys, mrcap_env.render; sys.exit('pygame' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
