"""Top-view pygame renderer of the transport world; the only module that imports pygame.

World quantities are SI (m, rad, y up); pixels exist only here. pygame is imported lazily, and
outside `human` mode SDL's dummy video driver is selected first, so rendering works headless.
Frames are drawn at `SUPERSAMPLE` times the output size and smoothly scaled down, which
antialiases every shape the same way. A frame depends only on the arguments of `draw`.
"""

from __future__ import annotations

import colorsys
import math
import os
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING, Literal

import numpy as np

from mrcap_env.kinematics import attachment_points
from mrcap_env.scenario.config import Scenario
from mrcap_env.state import WorldState

if TYPE_CHECKING:
    import pygame

RenderMode = Literal["rgb_array", "human"]
RENDER_MODES: tuple[str, ...] = ("rgb_array", "human")

GRID_STEP = 1.0
"""Grid spacing [m] (doubled until the lines are at least `MIN_GRID_PX` apart)."""
VIEW_MARGIN = 0.5
"""World margin around everything the view fits [m]."""
FORCE_FULL_SCALE = 50.0
"""Joint force drawn fully red [N]; 0 N is green."""

SUPERSAMPLE = 2
MIN_GRID_PX = 12
MIN_LABEL_PX = 48
GOAL_MIN_PX = 5
DASH_PX = 8
FONT_PX = 16

Color = tuple[int, int, int]
BACKGROUND: Color = (251, 251, 249)
GRID: Color = (226, 229, 233)
GRID_LABEL: Color = (160, 164, 170)
OBSTACLE: Color = (72, 74, 84)
SAFETY_RING: Color = (236, 150, 60)
STRAIGHT_PATH: Color = (150, 150, 150)
REFERENCE_PATH: Color = (140, 100, 200)
PLANNED_PATH: Color = (35, 110, 225)
START: Color = (110, 120, 135)
GOAL: Color = (20, 150, 100)
PAYLOAD_FILL = (225, 175, 95, 95)
PAYLOAD_EDGE: Color = (150, 100, 40)
ROBOT: Color = (52, 60, 74)
ROBOT_TICK: Color = (255, 255, 255)
DEAD_ROBOT: Color = (196, 198, 202)
DEAD_EDGE: Color = (150, 152, 158)
CONTACT: Color = (225, 30, 30)
TEXT: Color = (40, 44, 52)

_FLIP_Y = np.array([1.0, -1.0])
JOINT_RADIUS = 0.05
"""Drawn radius of a payload joint [m] (at least 3 px)."""


def _import_pygame(mode: str) -> ModuleType:
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    if mode != "human":
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    try:
        import pygame
    except ImportError as err:
        raise ImportError('rendering needs pygame: pip install "pygame>=2.5"') from err
    return pygame


def force_color(force: float) -> Color:
    """Joint colour for a force [N]: green at 0, through yellow, red at `FORCE_FULL_SCALE`."""
    t = min(max(float(force) / FORCE_FULL_SCALE, 0.0), 1.0)
    r, g, b = colorsys.hsv_to_rgb((1.0 - t) / 3.0, 0.85, 0.88)
    return (round(r * 255), round(g * 255), round(b * 255))


@dataclass(frozen=True)
class View:
    """World [m] to pixel transform with y up: `px = offset + scale * (x, -y)`."""

    scale: float
    """Pixels per metre."""
    offset: tuple[float, float]
    """Pixel position of the world origin."""

    @classmethod
    def fit(cls, discs: np.ndarray, size: tuple[int, int], margin: float = VIEW_MARGIN) -> View:
        """Fit discs (N, 3) of (x, y, radius) [m] plus `margin` into `size` (w, h) pixels."""
        lo = (discs[:, :2] - discs[:, 2:]).min(axis=0) - margin
        hi = (discs[:, :2] + discs[:, 2:]).max(axis=0) + margin
        scale = float(min(size[0] / (hi[0] - lo[0]), size[1] / (hi[1] - lo[1])))
        mid = 0.5 * (lo + hi)
        return cls(scale, (0.5 * size[0] - scale * mid[0], 0.5 * size[1] + scale * mid[1]))

    def px(self, xy: np.ndarray) -> np.ndarray:
        """World points (..., 2) [m] to pixel coordinates (..., 2)."""
        return np.asarray(self.offset) + self.scale * _FLIP_Y * np.asarray(xy, dtype=float)

    def world(self, pixel: np.ndarray) -> np.ndarray:
        """Pixel coordinates (..., 2) to world points (..., 2) [m]."""
        return (np.asarray(pixel, dtype=float) - np.asarray(self.offset)) * _FLIP_Y / self.scale


def _points(view: View, xy: np.ndarray) -> list[tuple[float, float]]:
    return [(float(x), float(y)) for x, y in view.px(xy).reshape(-1, 2)]


def _box(pose: np.ndarray, length: float, width: float) -> np.ndarray:
    """Corners (4, 2) [m] of a length x width rectangle at pose (x, y, heading)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    local = 0.5 * np.array([[length, width], [-length, width], [-length, -width], [length, -width]])
    return pose[:2] + local @ np.array([[c, s], [-s, c]])


def _dashed(pg: ModuleType, canvas: pygame.Surface, a: np.ndarray, b: np.ndarray) -> None:
    """The straight-path line from pixel `a` to pixel `b`, dashed."""
    n = max(1, int(float(np.hypot(*(b - a))) // (DASH_PX * SUPERSAMPLE)))
    for k in range(0, n, 2):
        p, q = tuple(a + (b - a) * k / n), tuple(a + (b - a) * (k + 1) / n)
        pg.draw.line(canvas, STRAIGHT_PATH, p, q, SUPERSAMPLE)


def _translucent(pg: ModuleType, canvas: pygame.Surface, points: list[tuple[float, float]]) -> None:
    """Blend the payload polygon onto `canvas` through a layer the size of its bounding box."""
    xy = np.asarray(points)
    lo = np.floor(xy.min(axis=0)).astype(int) - 1
    size = np.ceil(xy.max(axis=0)).astype(int) + 1 - lo
    layer = pg.Surface((int(size[0]), int(size[1])), pg.SRCALPHA)
    pg.draw.polygon(layer, PAYLOAD_FILL, [tuple(p) for p in xy - lo])
    canvas.blit(layer, (int(lo[0]), int(lo[1])))


class Renderer:
    """Draws a `WorldState` of one scenario as an RGB frame, optionally shown in a window.

    Args:
        scenario: Supplies the team geometry, safety radius and goal tolerance.
        width: Frame width [px].
        height: Frame height [px].
        mode: `rgb_array` (headless) or `human` (also shows a window, paced at `fps`).
        fps: Frame rate of the window in `human` mode [1/s].
    """

    def __init__(
        self,
        scenario: Scenario,
        width: int = 800,
        height: int = 600,
        mode: RenderMode = "rgb_array",
        fps: int = 10,
    ) -> None:
        if mode not in RENDER_MODES:
            raise ValueError(f"renderer.mode={mode!r}: must be one of {RENDER_MODES}")
        if width < 16 or height < 16:
            raise ValueError(f"renderer size={(width, height)!r}: must be at least 16 x 16 px")
        if fps <= 0:
            raise ValueError(f"renderer.fps={fps!r}: must be > 0")
        self.scenario = scenario
        self.size = (int(width), int(height))
        self.mode = mode
        self.fps = fps
        self._pg: ModuleType | None = None
        self._font: pygame.font.Font | None = None
        self._label_font: pygame.font.Font | None = None
        self._window: pygame.Surface | None = None
        self._clock: pygame.time.Clock | None = None

    def draw(
        self,
        state: WorldState,
        obstacles: np.ndarray,
        start: np.ndarray,
        goal: np.ndarray,
        planned_path: np.ndarray | None = None,
        reference_path: np.ndarray | None = None,
    ) -> np.ndarray:
        """Render one frame.

        Args:
            state: The world snapshot to draw.
            obstacles: (M, 3) obstacle x, y, radius [m].
            start: (3,) payload start pose; the dashed line start -> goal is drawn from it.
            goal: (3,) payload goal pose (the heading is not drawn).
            planned_path: (P, 2) planned centroid positions [m], drawn as a polyline with dots.
            reference_path: (R, 2) a reference centroid path [m], drawn as a thin line.

        Returns:
            (height, width, 3) uint8 RGB frame.
        """
        pg = self._pygame()
        obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
        start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
        ss = SUPERSAMPLE
        big = (self.size[0] * ss, self.size[1] * ss)
        view = View.fit(self._fit_discs(state, obstacles, start, goal), big)
        canvas = pg.Surface(big)
        canvas.fill(BACKGROUND)
        self._draw_grid(canvas, view)
        self._draw_obstacles(canvas, view, obstacles)
        self._draw_paths(canvas, view, start, goal, planned_path, reference_path)
        self._draw_goal(canvas, view, start, goal)
        self._draw_team(canvas, view, state)
        frame = pg.transform.smoothscale(canvas, self.size)
        self._draw_status(frame, state, goal)
        if self.mode == "human":
            self._show(frame)
        rgb = np.frombuffer(pg.image.tobytes(frame, "RGB"), dtype=np.uint8)
        return rgb.reshape(self.size[1], self.size[0], 3).copy()

    def close(self) -> None:
        """Close the window, if any; safe to call more than once."""
        if self._window is not None and self._pg is not None:
            self._pg.display.quit()
        self._window = None
        self._clock = None

    # Setup -------------------------------------------------------------------------------------

    def _pygame(self) -> ModuleType:
        if self._pg is None:
            self._pg = _import_pygame(self.mode)
            try:
                self._pg.font.init()
                self._font = self._pg.font.Font(None, FONT_PX)
                self._label_font = self._pg.font.Font(None, 13 * SUPERSAMPLE)
            except Exception:  # pygame built without SDL_ttf: frames without text
                self._font = self._label_font = None
        return self._pg

    def _show(self, frame: pygame.Surface) -> None:
        pg = self._pg
        if self._window is None:
            pg.display.init()
            pg.display.set_caption(f"mrcap-gym: {self.scenario.name}")
            self._window = pg.display.set_mode(self.size)
            self._clock = pg.time.Clock()
        pg.event.pump()
        self._window.blit(frame, (0, 0))
        pg.display.flip()
        self._clock.tick(self.fps)

    def _fit_discs(
        self, state: WorldState, obstacles: np.ndarray, start: np.ndarray, goal: np.ndarray
    ) -> np.ndarray:
        """Discs (x, y, r) [m] the view must hold: team at start, goal and now; safety rings."""
        team = self.scenario.team_radius
        discs = [
            (start[0], start[1], team),
            (goal[0], goal[1], max(team, self.scenario.goal_tolerance)),
            (state.payload_pose[0], state.payload_pose[1], team),
        ]
        ring = obstacles[:, 2] + self.scenario.planner_system_radius
        discs += list(zip(obstacles[:, 0], obstacles[:, 1], ring, strict=True))
        return np.asarray(discs, dtype=float)

    # Layers ------------------------------------------------------------------------------------

    def _draw_grid(self, canvas: pygame.Surface, view: View) -> None:
        pg, ss = self._pg, SUPERSAMPLE
        step = GRID_STEP
        while step * view.scale < MIN_GRID_PX * ss:
            step *= 2.0
        label_every = max(1, math.ceil(MIN_LABEL_PX * ss / (step * view.scale)))
        w, h = canvas.get_size()
        lower, upper = view.world(np.array([[0.0, h], [w, 0.0]]))
        for axis in (0, 1):
            for k in range(math.ceil(lower[axis] / step), math.floor(upper[axis] / step) + 1):
                p = float(view.px(np.full(2, k * step))[axis])
                ends = ((p, 0), (p, h)) if axis == 0 else ((0, p), (w, p))
                pg.draw.line(canvas, GRID, *ends, ss)
                # y labels stop short of the status line in the top-left corner.
                if self._label_font is None or k % label_every or (axis and p < 30 * ss):
                    continue
                label = self._label_font.render(f"{k * step:g}", True, GRID_LABEL, BACKGROUND)
                at = (p + 3 * ss, h - label.get_height() - 2 * ss) if axis == 0 else (3 * ss, p)
                canvas.blit(label, at)

    def _draw_obstacles(self, canvas: pygame.Surface, view: View, obstacles: np.ndarray) -> None:
        pg, ss = self._pg, SUPERSAMPLE
        safety = self.scenario.planner_system_radius
        for x, y, r in obstacles:
            centre = _points(view, np.array([x, y]))[0]
            pg.draw.circle(canvas, SAFETY_RING, centre, (r + safety) * view.scale, ss)
            pg.draw.circle(canvas, OBSTACLE, centre, max(r * view.scale, 2.5 * ss))

    def _draw_paths(
        self,
        canvas: pygame.Surface,
        view: View,
        start: np.ndarray,
        goal: np.ndarray,
        planned_path: np.ndarray | None,
        reference_path: np.ndarray | None,
    ) -> None:
        pg, ss = self._pg, SUPERSAMPLE
        a, b = view.px(start[:2]), view.px(goal[:2])
        _dashed(pg, canvas, a, b)
        if reference_path is not None:
            ref = np.asarray(reference_path, dtype=float).reshape(-1, 2)
            if len(ref) >= 2:
                pg.draw.lines(canvas, REFERENCE_PATH, False, _points(view, ref), ss)
        if planned_path is not None:
            plan = np.asarray(planned_path, dtype=float).reshape(-1, 2)
            points = _points(view, plan)
            if len(points) >= 2:
                pg.draw.lines(canvas, PLANNED_PATH, False, points, 2 * ss)
            for p in points:
                pg.draw.circle(canvas, PLANNED_PATH, p, 2.5 * ss)

    def _draw_goal(
        self, canvas: pygame.Surface, view: View, start: np.ndarray, goal: np.ndarray
    ) -> None:
        pg, ss = self._pg, SUPERSAMPLE
        s = _points(view, start[:2])[0]
        pg.draw.circle(canvas, START, s, 4 * ss, ss)
        g = _points(view, goal[:2])[0]
        radius = max(self.scenario.goal_tolerance * view.scale, GOAL_MIN_PX * ss)
        pg.draw.circle(canvas, GOAL, g, radius, ss)
        arm = radius + 4 * ss
        pg.draw.line(canvas, GOAL, (g[0] - arm, g[1]), (g[0] + arm, g[1]), 2 * ss)
        pg.draw.line(canvas, GOAL, (g[0], g[1] - arm), (g[0], g[1] + arm), 2 * ss)

    def _draw_team(self, canvas: pygame.Surface, view: View, state: WorldState) -> None:
        pg, ss = self._pg, SUPERSAMPLE
        pose = np.asarray(state.payload_pose, dtype=float)
        length, width = self.scenario.payload_extent
        outline = _points(view, _box(pose, length, width))
        _translucent(pg, canvas, outline)
        alive = np.asarray(state.robot_alive, dtype=bool)
        for robot_pose, ok in zip(np.asarray(state.robot_poses, dtype=float), alive, strict=True):
            self._draw_robot(canvas, view, robot_pose, bool(ok))
        edge, edge_w = (CONTACT, 3 * ss) if state.contact else (PAYLOAD_EDGE, ss)
        pg.draw.polygon(canvas, edge, outline, edge_w)
        centre = _points(view, pose[:2])[0]
        heading = np.array([math.cos(pose[2]), math.sin(pose[2])])
        nose = _points(view, pose[:2] + 0.25 * length * heading)[0]
        pg.draw.line(canvas, PAYLOAD_EDGE, centre, nose, ss)
        pg.draw.circle(canvas, PAYLOAD_EDGE, centre, 2.5 * ss)
        self._draw_joints(canvas, view, pose, state.joint_force, alive)

    def _draw_joints(
        self,
        canvas: pygame.Surface,
        view: View,
        pose: np.ndarray,
        force: np.ndarray,
        alive: np.ndarray,
    ) -> None:
        pg, ss = self._pg, SUPERSAMPLE
        radius = max(JOINT_RADIUS * view.scale, 3.0 * ss)
        joints = _points(view, attachment_points(pose, self.scenario.formation_offsets))
        for p, f, ok in zip(joints, force, alive, strict=True):
            if ok:
                pg.draw.circle(canvas, force_color(f), p, radius)
                pg.draw.circle(canvas, TEXT, p, radius, ss)
            else:
                pg.draw.circle(canvas, DEAD_EDGE, p, radius, ss)

    def _draw_robot(self, canvas: pygame.Surface, view: View, pose: np.ndarray, ok: bool) -> None:
        pg, ss = self._pg, SUPERSAMPLE
        spec = self.scenario.robot
        body = _points(view, _box(pose, spec.length, spec.width))
        pg.draw.polygon(canvas, ROBOT if ok else DEAD_ROBOT, body)
        pg.draw.polygon(canvas, ROBOT if ok else DEAD_EDGE, body, ss)
        heading = np.array([math.cos(pose[2]), math.sin(pose[2])])
        tick = _points(view, np.stack([pose[:2], pose[:2] + 0.5 * spec.length * heading]))
        pg.draw.line(canvas, ROBOT_TICK if ok else DEAD_EDGE, tick[0], tick[1], 2 * ss)

    def _draw_status(self, frame: pygame.Surface, state: WorldState, goal: np.ndarray) -> None:
        if self._font is None:
            return
        pg = self._pg
        to_goal = float(np.hypot(*(np.asarray(state.payload_pose[:2]) - goal[:2])))
        line = (
            f"t {state.time:.1f} s    to goal {to_goal:.2f} m    clearance {state.clearance:.2f} m"
        )
        text = self._font.render(line, True, TEXT)
        box = pg.Surface((text.get_width() + 12, text.get_height() + 8), pg.SRCALPHA)
        box.fill((255, 255, 255, 210))
        box.blit(text, (6, 4))
        if state.contact:
            pg.draw.rect(box, CONTACT, box.get_rect(), 2)
        frame.blit(box, (6, 6))
