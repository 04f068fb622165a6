"""The named scenarios (the paper's experiments, generic ones and the benchmark's task tiers with
their event variants), defined in one place."""

from __future__ import annotations

from typing import Any

import numpy as np

from mrcap_env.errors import UsageError, did_you_mean
from mrcap_env.protocol import TIERS, VARIANTS
from mrcap_env.scenario.config import (
    NOISE_PRESETS,
    Disturbance,
    RandomLayout,
    RobotFailure,
    Scenario,
    with_overrides,
)
from mrcap_env.scenario.corridor import corridor_exists

EXP1_PAPER_START = (-2.0, 0.0, 0.0)
EXP1_PAPER_GOAL = (7.0, 0.0, 0.0)
EXP1_PAPER_OBSTACLES = ((1.0, 0.4), (2.0, -0.4), (3.0, -0.6), (4.0, 0.7), (5.0, 0.4))
"""Exp 1 as the paper states it: point obstacles [m], a team treated as a 0.5 m disc."""

EXP1_SCALE = 2.0
"""Exp 1 on the physics world is the paper's layout scaled by this factor (see `exp1`)."""

_HW_OBSTACLES = ((1.5, 0.6, 0.05), (2.5, -0.95, 0.05))


def _exp1() -> Scenario:
    """The paper's Exp 1 slalom, made physical.

    The paper's point obstacles are 0.503 m from its centroid path, closer than four real
    Waffle Pis under a payload reach (about 0.81 m). The layout is therefore scaled by
    `EXP1_SCALE` = 2: start (-4, 0), goal (14, 0), poles of radius 0.05 m at twice the paper's
    centres, and the planner's system radius 1.0 m (twice the paper's 0.5 m; safety radius
    likewise doubled). The paper's point geometry stays available as `EXP1_PAPER_*`.
    """
    s = EXP1_SCALE
    return Scenario(
        name="exp1",
        start=(EXP1_PAPER_START[0] * s, 0.0, 0.0),
        goal=(EXP1_PAPER_GOAL[0] * s, 0.0, 0.0),
        obstacles=tuple((x * s, y * s, 0.05) for x, y in EXP1_PAPER_OBSTACLES),
        formation="square",
        system_radius=0.5 * s,
        time_limit=900.0,
        planner={"Ts": 8.0, "N": 20},
    )


POCKET_CENTRE = (5.0, 0.0)
"""Centre of the `pocket` preset's arc of poles [m]."""
POCKET_RADIUS = 1.6
"""Radius of that arc [m]: the team's disc (about 1 m with its margin) fits inside."""


def _pocket() -> Scenario:
    """A dead end for a local view: an arc of poles, open toward the start, before the goal.

    Nine poles (radius 0.1 m) on a 200° arc of radius `POCKET_RADIUS` about `POCKET_CENTRE`,
    0.56 m apart (too close for the team to pass between), facing the start (0, 0); the goal
    (8, 0) lies 1.4 m behind the arc. The straight line leads into the pocket; the way around
    passes at |y| > 2.8 m.
    """
    angles = np.deg2rad(np.linspace(-100.0, 100.0, 9))
    cx, cy = POCKET_CENTRE
    poles = tuple(
        (cx + POCKET_RADIUS * float(np.cos(a)), cy + POCKET_RADIUS * float(np.sin(a)), 0.1)
        for a in angles
    )
    return Scenario(
        name="pocket",
        goal=(8.0, 0.0, 0.0),
        obstacles=poles,
        start_jitter=0.3,
        time_limit=600.0,
    )


_HW = {
    "goal": (3.0, 0.0, 0.0),
    "formation": "hardware",
    "start_jitter": 0.05,
    "time_limit": 600.0,
    "planner": {"N": 10},
}

PRESETS: dict[str, Scenario] = {
    "exp1": _exp1(),
    "exp2": Scenario(
        name="exp2",
        start=(0.0, 0.0, 0.0),
        goal=(5.0, 3.0, 0.0),
        formation="gazebo",
        time_limit=900.0,
    ),
    "hw-disturbance": Scenario(
        name="hw-disturbance", **_HW, events=(Disturbance(time=30.0, dy=0.40),)
    ),
    "hw-obstacles": Scenario(name="hw-obstacles", **_HW, obstacles=_HW_OBSTACLES),
    "hw-failure": Scenario(
        name="hw-failure",
        **_HW,
        obstacles=_HW_OBSTACLES,
        events=(RobotFailure(time=40.0, robot=3, mode="detach"),),
    ),
    "open": Scenario(name="open", goal=(5.0, 0.0, 0.0), time_limit=900.0),
    "pocket": _pocket(),
    "random": Scenario(name="random", layout=RandomLayout(), time_limit=900.0),
    "random-hard": Scenario(
        name="random-hard",
        layout=RandomLayout(
            area=(-1.0, -2.5, 12.0, 2.5),
            n_obstacles=(10, 16),
            obstacle_radius=(0.1, 0.3),
            spread=0.6,
            corridor_radius=0.5,
        ),
        time_limit=900.0,
    ),
    "tiny": Scenario(
        name="tiny",
        n_robots=2,
        goal=(1.0, 0.0, 0.0),
        time_limit=20.0,
        start_jitter=0.1,
        planner={"N": 5, "Ts": 2.0},
    ),
}
"""Every named scenario. `exp2` is the paper's Gazebo trial, `hw-*` its hardware trials
(start near (0, 0), goal (3, 0), planner N = 10; a 0.40 m disturbance at t = 30 s; two poles on
the way; robot 3 detached at t = 40 s during avoidance), `open` has no obstacles, `pocket` is
a dead end for a local view (a concave arc of poles before the goal), `random` draws a layout
per reset, `random-hard` a denser field in a 5 m strip whose layouts keep a corridor only for a
0.5 m disc (the team's is 0.89 m), `tiny` is `open` shrunk to 2 robots and 1 m (the expert
arrives in about 10 s) for smoke runs and fast tests. The tiers `open`, `random` and
`random-hard` also come with the events of `VARIANT_EVENTS` (`random-failure`, ...).
"""

VARIANT_EVENTS: dict[str, dict[str, Any]] = {
    "disturbance": {"events": (Disturbance(time=20.0, dy=0.40),)},
    "failure": {"events": (RobotFailure(time=20.0, robot=1, mode="detach"),)},
    "noise": {"noise": NOISE_PRESETS["gazebo"]},
}
"""Overrides of each tier variant (`mrcap_env.protocol.VARIANTS`): a 0.40 m push, robot 1
detached (during the first stretch, in every tier), the Gazebo-like noise."""

for _tier in TIERS:
    for _variant in VARIANTS:
        _name = f"{_tier}-{_variant}"
        PRESETS[_name] = with_overrides(PRESETS[_tier], name=_name, **VARIANT_EVENTS[_variant])


def make_scenario(scenario: str | Scenario = "exp1", **overrides: Any) -> Scenario:
    """Return a preset (by name) or a given scenario, with any fields overridden."""
    if isinstance(scenario, str):
        if scenario not in PRESETS:
            hint = did_you_mean(scenario, sorted(PRESETS), list_known=True)
            raise UsageError(f"unknown scenario {scenario!r}{hint}")
        scenario = PRESETS[scenario]
    elif not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a preset name or a Scenario, not {type(scenario)}")
    return with_overrides(scenario, **overrides) if overrides else scenario


class InfeasibleLayoutError(UsageError, RuntimeError):
    """A random layout no draw satisfies; the message names the layout's fields."""


def sample_layout(
    scenario: Scenario, rng: np.random.Generator, max_tries: int = 200
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Draw (start (3,), goal (3,), obstacles (M, 3)) with a collision-free corridor.

    A layout is kept only if a grid search finds a path for a disc (`layout.corridor_radius`,
    by default the team's radius `team_radius`) from start to goal between the obstacles.
    """
    layout = scenario.layout
    assert layout is not None
    x0, y0, x1, y1 = layout.area
    margin = scenario.team_radius
    corridor = margin if layout.corridor_radius is None else layout.corridor_radius
    for _ in range(max_tries):
        start = np.array(
            [
                rng.uniform(x0 + margin, x1 - margin),
                rng.uniform(y0 + margin, y1 - margin),
                rng.uniform(-np.pi, np.pi),
            ]
        )
        goal = np.array(
            [rng.uniform(x0 + margin, x1 - margin), rng.uniform(y0 + margin, y1 - margin), 0.0]
        )
        if np.hypot(*(goal[:2] - start[:2])) < layout.min_distance:
            continue
        n = int(rng.integers(layout.n_obstacles[0], layout.n_obstacles[1] + 1))
        # Obstacles near the straight line make the task interesting.
        t = rng.uniform(0.2, 0.8, n)
        line = start[:2] + t[:, None] * (goal[:2] - start[:2])
        centres = line + rng.normal(0.0, layout.spread, (n, 2))
        radii = rng.uniform(*layout.obstacle_radius, n)
        obstacles = np.column_stack([centres, radii])
        try:
            scenario.check_layout(start, goal, obstacles)
        except ValueError:
            continue
        if corridor_exists(start[:2], goal[:2], obstacles, corridor, layout.area):
            return start, goal, obstacles
    raise InfeasibleLayoutError(
        f"layout: no feasible random layout found in {max_tries} draws (area {layout.area}, "
        f"min_distance {layout.min_distance:g} m, {layout.n_obstacles} obstacles of radius "
        f"{layout.obstacle_radius} m, corridor radius {corridor:.3g} m); widen the area, or "
        "ask for fewer or smaller obstacles"
    )
