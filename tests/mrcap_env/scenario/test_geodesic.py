"""The geodesic distance field: straight where in sight, the detour behind a pole, finite and
continuous off the free cells, and one batched read for many teams."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mrcap_env.scenario.geodesic import GeodesicField, GeodesicFields
from mrcap_env.scenario.presets import make_scenario, sample_layout

RADIUS = make_scenario("random").team_radius
GOAL = np.array([5.0, 0.0])


def test_in_sight_of_the_goal_it_is_the_straight_distance() -> None:
    """Everywhere without obstacles (off the grid too), and in front of a pole; also within
    millimetres of the goal, where the final approach needs it."""
    rng = np.random.default_rng(0)
    points = np.vstack([rng.uniform(-20, 20, (200, 2)), GOAL + rng.normal(0, 0.003, (20, 2))])
    field = GeodesicField(np.zeros(2), GOAL, np.zeros((0, 3)), RADIUS)
    np.testing.assert_allclose(field(points), np.hypot(*(points - GOAL).T), rtol=0, atol=1e-12)
    poled = GeodesicField(np.zeros(2), GOAL, np.array([[1.0, 0.0, 0.2]]), RADIUS)
    ahead = np.column_stack([np.linspace(3.0, 4.999, 50), np.linspace(-0.5, 0.0, 50)])
    np.testing.assert_allclose(poled(ahead), np.hypot(*(ahead - GOAL).T), rtol=0, atol=1e-12)


def test_a_pole_on_the_line_adds_the_way_around_it() -> None:
    """Start and goal 2.5 m either side of a pole: two tangents and the arc between them, for
    the pole's radius widened by the team's disc."""
    pole = np.array([[2.5, 0.0, 0.2]])
    field = GeodesicField(np.zeros(2), GOAL, pole, RADIUS)
    rho, d = 0.2 + RADIUS, 2.5
    around = 2 * math.sqrt(d * d - rho * rho) + rho * (math.pi - 2 * math.acos(rho / d))
    value = float(field(np.zeros(2)))
    assert around - 0.02 <= value <= around * 1.06  # 8-connected behind the pole
    assert value > 5.0 + 0.3


def test_blocked_and_off_grid_points_are_finite_and_continuous() -> None:
    """Along a line through the pole: no jump where the payload can be (its centroid stays
    more than the pole's radius plus half the payload from the pole's centre)."""
    field = GeodesicField(np.zeros(2), GOAL, np.array([[2.5, 0.0, 0.2]]), RADIUS)
    line = np.column_stack([np.linspace(-30.0, 40.0, 7001), np.full(7001, 0.05)])
    values = field(line)
    assert np.isfinite(values).all()
    reachable = np.hypot(line[:-1, 0] - 2.5, line[:-1, 1]) > 0.2 + 0.3
    assert np.abs(np.diff(values))[reachable].max() <= 0.015  # steps of 0.01 m
    far = np.array([[105.0, 0.0]])
    assert field(far)[0] == pytest.approx(100.0, abs=0.2)


def test_batched_reads_match_each_team_s_field() -> None:
    scenario = make_scenario("random")
    rng = np.random.default_rng(1)
    layouts = [sample_layout(scenario, rng) for _ in range(4)]
    fields = [GeodesicField(s[:2], g[:2], o, RADIUS) for s, g, o in layouts]
    assert len({f.excess.shape for f in fields}) > 1
    bank = GeodesicFields(4)
    for b, f in enumerate(fields):
        bank.set(b, f)
    points = rng.uniform([-2.0, -5.0], [13.0, 5.0], (4, 2))
    expected = [float(f(p)) for f, p in zip(fields, points, strict=True)]
    np.testing.assert_allclose(bank(points), expected, rtol=0, atol=1e-12)
