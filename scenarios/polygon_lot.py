"""A small hand-drawn lot with polygon obstacles, some of them non-convex.

It shows what boxes describe badly: an L-shaped building, a U-shaped island whose notch is a free
parking place (its bounding box would swallow the goal of task 0), a triangular island, a
five-pointed star of a kerb and a hexagonal planter, beside a few parked cars as boxes. The
docs' picture (``benchmarks/polygon_lot.py``) and the polygon tests plan on it.
"""

from __future__ import annotations

import math

import numpy as np

from scenarios.scene import Box, Polygon, Scene, Task

SIZE = (60.0, 40.0)


def _star(cx: float, cy: float, outer: float, inner: float, points: int = 5) -> np.ndarray:
    angles = math.pi / 2 + np.arange(2 * points) * math.pi / points
    radii = np.where(np.arange(2 * points) % 2 == 0, outer, inner)
    return np.column_stack([cx + radii * np.cos(angles), cy + radii * np.sin(angles)])


def _regular(cx: float, cy: float, radius: float, sides: int) -> np.ndarray:
    angles = np.arange(sides) * 2 * math.pi / sides
    return np.column_stack([cx + radius * np.cos(angles), cy + radius * np.sin(angles)])


def polygon_lot() -> Scene:
    """The lot, 60 x 40 m, and two tasks: into the U's notch, and across to the star's far side."""
    polygons = (
        Polygon([[0, 0], [22, 0], [22, 8], [8, 8], [8, 18], [0, 18]]),                      # L: a building
        Polygon([[26, 14], [36, 14], [36, 26], [26, 26], [26, 23], [33, 23], [33, 17], [26, 17]]),  # U: an island
        Polygon([[12, 30], [20, 25], [20, 35]]),                                            # a triangular island
        Polygon(_star(43.0, 8.0, 4.5, 1.8)),                                                # a star-shaped kerb
        Polygon(_regular(48.0, 30.0, 3.0, 6)),                                              # a planter
    )
    boxes = tuple(Box(x, 37.5, math.pi / 2, 4.5, 2.2) for x in (28.0, 31.0, 34.0, 37.0))  # parked cars
    tasks = (
        Task([4.0, 30.0, 0.0, 0.0, 0.0], [28.5, 20.0, 0.0, 0.0, 0.0]),         # into the U's notch, head in
        Task([4.0, 30.0, 0.0, 0.0, 0.0], [54.0, 3.0, 0.0, 0.0, 0.0]),          # around the island, past the star
    )
    meta = {"source": "drawn by hand (scenarios/polygon_lot.py): polygon obstacles, some non-convex"}
    return Scene("polygon-lot", SIZE, boxes, tasks, 10, meta, polygons)
