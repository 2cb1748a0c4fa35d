"""The pymunk world: static boxes and polygons, the map border, NPC cars and the robot.

pymunk (Chipmunk2D) gives exact polygon collision (``shape_query``) through its spatial index;
its exact ray casts (``World.lidar``) are the tests' reference for the core's lidar. No physics is
integrated here: every body is kinematic or static and is placed at its pose each step, since the car follows eq. 1, not
rigid-body dynamics.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk

_ROBOT, _STATIC, _NPC = 0b001, 0b010, 0b100
BORDER_THICKNESS = 5.0  # m, outside the map: deep enough that no step jumps across it
PARKED = (-1.0e6, -1.0e6)  # where NPCs far from the robot wait: outside every map


class World:
    """Obstacles and the robot's body in one pymunk space.

    ``boxes`` is ``(n, 5)``: centre x, y, heading, length (along its heading), width.
    ``polygons``: convex polygons ((k, 2) vertices each, e.g. ``Scene.convex_parts()``), one
    ``pymunk.Poly`` each. ``npc_size`` and ``robot_size`` are (length, width) of the cars.
    """

    def __init__(self, size: tuple[float, float], boxes: np.ndarray, n_npcs: int,
                 robot_size: tuple[float, float], npc_size: tuple[float, float],
                 border: bool = True, polygons=()) -> None:
        self.size = (float(size[0]), float(size[1]))
        self.space = pymunk.Space()
        self.boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 5)
        static_filter = pymunk.ShapeFilter(categories=_STATIC)
        static = self.space.static_body
        shapes = [self._box_shape(static, b, static_filter) for b in self.boxes]
        self.polygons = [np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in polygons]
        for points in self.polygons:
            shape = pymunk.Poly(static, [tuple(pt) for pt in points.tolist()])
            shape.filter = static_filter
            shapes.append(shape)
        if border:
            w, h, t = self.size[0], self.size[1], BORDER_THICKNESS
            for b in ((w / 2, -t / 2, 0, w + 2 * t, t), (w / 2, h + t / 2, 0, w + 2 * t, t),
                      (-t / 2, h / 2, 0, t, h + 2 * t), (w + t / 2, h / 2, 0, t, h + 2 * t)):
                shapes.append(self._box_shape(static, np.array(b), static_filter))
        self.space.add(*shapes)
        self.npc_bodies = []
        for _ in range(n_npcs):
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            shape = pymunk.Poly.create_box(body, npc_size)
            shape.filter = pymunk.ShapeFilter(categories=_NPC)
            self.space.add(body, shape)
            self.npc_bodies.append(body)
        self._parked = np.zeros(n_npcs, dtype=bool)
        self.robot_body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.robot_shape = pymunk.Poly.create_box(self.robot_body, robot_size)
        self._robot_filters = {True: pymunk.ShapeFilter(categories=_ROBOT, mask=_STATIC | _NPC),
                               False: pymunk.ShapeFilter(categories=_ROBOT, mask=_STATIC)}
        self.robot_shape.filter = self._robot_filters[True]
        self.space.add(self.robot_body, self.robot_shape)
        self._ray_filter = pymunk.ShapeFilter(mask=_STATIC | _NPC)

    @staticmethod
    def _box_shape(body: pymunk.Body, box: np.ndarray, shape_filter: pymunk.ShapeFilter) -> pymunk.Poly:
        x, y, theta, length, width = box
        c, s = math.cos(theta), math.sin(theta)
        corners = [(x + c * lx - s * ly, y + s * lx + c * ly)
                   for lx, ly in ((-length / 2, -width / 2), (length / 2, -width / 2),
                                  (length / 2, width / 2), (-length / 2, width / 2))]
        shape = pymunk.Poly(body, corners)
        shape.filter = shape_filter
        return shape

    def place_npcs(self, centers: np.ndarray, near: tuple[float, float, float] | None = None) -> None:
        """Move the NPC bodies to body-centre poses ``(n, 3)``. With ``near`` = (x, y, radius), a car
        farther than ``radius`` from (x, y) waits far outside the map instead: there it cannot touch
        the robot, and leaving it there spares pymunk a reindex each step."""
        if near is None:
            for body, (x, y, theta) in zip(self.npc_bodies, centers.tolist()):
                self._place(body, x, y, theta)
            self._parked[:] = False
            return
        close = np.hypot(centers[:, 0] - near[0], centers[:, 1] - near[1]) < near[2]
        for i in np.flatnonzero(close | ~self._parked).tolist():
            if close[i]:
                self._place(self.npc_bodies[i], *centers[i].tolist())
            else:
                self._place(self.npc_bodies[i], *PARKED, 0.0)
        self._parked = ~close

    def place_robot(self, center) -> None:
        """Move the robot's body to the body-centre pose (x, y, theta)."""
        self._place(self.robot_body, float(center[0]), float(center[1]), float(center[2]))

    def _place(self, body: pymunk.Body, x: float, y: float, theta: float) -> None:
        body.position = (x, y)
        body.angle = theta
        self.space.reindex_shapes_for_body(body)

    def robot_collides(self, npcs: bool = True) -> bool:
        """Whether the robot's body overlaps a box, the border or (if ``npcs``) an NPC car; exact."""
        wanted = self._robot_filters[npcs]
        if self.robot_shape.filter != wanted:
            self.robot_shape.filter = wanted
        return len(self.space.shape_query(self.robot_shape)) > 0

    def lidar(self, origin: tuple[float, float], angles: np.ndarray, max_range: float) -> np.ndarray:
        """Distance along each world-frame ray angle to the first obstacle, capped at ``max_range``.

        The robot's own body is not seen; a ray starting inside an obstacle reads 0.
        """
        x, y = float(origin[0]), float(origin[1])
        ends = zip((x + max_range * np.cos(angles)).tolist(), (y + max_range * np.sin(angles)).tolist())
        alphas = []
        for end in ends:
            hit = self.space.segment_query_first((x, y), end, 0.0, self._ray_filter)
            alphas.append(hit.alpha if hit is not None else 1.0)
        return np.asarray(alphas) * max_range
