"""Offscreen pygame drawing of the parking scene, in the paper's colours (its Fig. 2).

The paper: B. Angulo, A. Panov and K. Yakovlev, "Policy Optimization to Learn Adaptive
Motion Primitives in Path Planning With Dynamic Obstacles", IEEE Robotics and Automation
Letters, 2023.

Frames are drawn on a plain ``pygame.Surface``, which needs no display or video driver,
so ``rgb_array`` works headless with or without ``SDL_VIDEODRIVER=dummy``. Only
``render_mode="human"`` opens a window.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
import pygame

from scenarios import kinematics

BACKGROUND = (235, 235, 235)
GROUND = (250, 250, 250)
BOX = (70, 90, 140)
NPC = (40, 80, 220)
NPC_ARROW = (240, 80, 200)
ROBOT = (40, 170, 60)
ROBOT_ARROW = (220, 30, 30)
GOAL = (40, 170, 60)
GOAL_ARROW = (0, 200, 220)
BEAM = (255, 160, 40)
PLAN = (150, 60, 200)
TRACE = (60, 140, 60)
TEXT = (20, 20, 20)
EDGE = (60, 60, 60)


class Canvas:
    """Draws scene objects given in metres onto a surface; y points up as in the map."""

    def __init__(self, size_m: tuple[float, float], screen: tuple[int, int], scaling: float | None = None,
                 margin_px: int = 10, top_px: int = 28) -> None:
        self.surface = pygame.Surface(screen)
        w, h = screen
        self.scale = scaling or min((w - 2 * margin_px) / size_m[0], (h - margin_px - top_px) / size_m[1])
        self.origin = ((w - self.scale * size_m[0]) / 2, top_px + (h - top_px - margin_px + self.scale * size_m[1]) / 2)
        self.size_m = size_m

    def px(self, x: float, y: float) -> tuple[float, float]:
        return self.origin[0] + self.scale * x, self.origin[1] - self.scale * y

    def polygon(self, corners: np.ndarray, color, width: int = 0) -> None:
        pygame.draw.polygon(self.surface, color, [self.px(x, y) for x, y in corners], width)

    def line(self, a, b, color, width: int = 1) -> None:
        pygame.draw.line(self.surface, color, self.px(*a), self.px(*b), width)

    def polyline(self, points: Iterable, color, width: int = 2) -> None:
        pts = [self.px(x, y) for x, y in points]
        if len(pts) > 1:
            pygame.draw.lines(self.surface, color, False, pts, width)

    def car(self, state: np.ndarray, shape, body_color, arrow_color, width: int = 0) -> None:
        """A car body with an arrow from its centre along its heading."""
        self.polygon(kinematics.footprint(state, shape), body_color, width)
        cx, cy, theta = kinematics.center_pose(state, shape)
        tip = (cx + 0.45 * shape.length * math.cos(theta), cy + 0.45 * shape.length * math.sin(theta))
        self.line((cx, cy), tip, arrow_color, max(2, int(self.scale * 0.3)))

    def background(self, boxes: np.ndarray, polygons: Iterable[np.ndarray] = ()) -> None:
        """The ground, its edge, the boxes and the polygon obstacles (any outline, (k, 2) each)."""
        self.surface.fill(BACKGROUND)
        w, h = self.size_m
        self.polygon(np.array([[0, 0], [w, 0], [w, h], [0, h]]), GROUND)
        self.polygon(np.array([[0, 0], [w, 0], [w, h], [0, h]]), EDGE, 2)
        for x, y, theta, length, width in boxes:
            self.polygon(kinematics.box_corners(x, y, theta, length, width), BOX)
        for points in polygons:
            self.polygon(points, BOX)

    def image(self) -> np.ndarray:
        """The frame as an (H, W, 3) uint8 array."""
        return np.ascontiguousarray(pygame.surfarray.array3d(self.surface).transpose(1, 0, 2))


class Renderer:
    """The env's viewer: one frame of the current state per ``draw()``."""

    def __init__(self, env, human: bool = False) -> None:
        c = env.config
        self.env = env
        self.screen = (int(c["screen_width"]), int(c["screen_height"]))
        self.window = None
        if human:
            pygame.display.init()
            self.window = pygame.display.set_mode(self.screen)
            pygame.display.set_caption("polamp-parking-v0")
        pygame.font.init()
        self.font = pygame.font.Font(None, 20)

    def draw(self) -> np.ndarray | None:
        env, c = self.env, self.env.config
        canvas = Canvas(env.scene_size, self.screen, c["scaling"])
        canvas.background(env.world.boxes, env.world.polygons)
        center = kinematics.center_pose(env.state, env.car)
        if c["show_lidar"]:
            for angle, r in zip(env.lidar_angles(), env.lidar_ranges()):
                canvas.line(center[:2], (center[0] + r * math.cos(angle), center[1] + r * math.sin(angle)), BEAM)
        canvas.car(env.goal, env.car, GOAL, GOAL_ARROW, width=2)
        plan = getattr(env, "planned_path", None)  # a planner's path, set by whoever replays it
        if plan is not None and len(plan) > 1:
            canvas.polyline(plan, PLAN, width=2)
        if c["show_trajectories"]:
            canvas.polyline([s[:2] for s in env.trajectory], TRACE)
        for npc in env.traffic.states_at_step(env.steps):
            canvas.car(npc, env.car, NPC, NPC_ARROW)
        canvas.car(env.state, env.car, ROBOT, ROBOT_ARROW)
        hud = f"t = {env.time:5.1f} s   v = {env.state[3]:+.2f} m/s   gamma = {math.degrees(env.state[4]):+.1f} deg"
        canvas.surface.blit(self.font.render(hud, True, TEXT), (8, 6))
        if self.window is not None:
            pygame.event.pump()
            self.window.blit(canvas.surface, (0, 0))
            pygame.display.flip()
            return None
        return canvas.image()

    def close(self) -> None:
        if self.window is not None:
            pygame.display.quit()  # only the display we opened; never a global pygame.quit()
            self.window = None
