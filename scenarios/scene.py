"""What a scene is: a rectangular map, static boxes and polygons, and tasks (start, goal, moving cars).

These frozen dataclasses are the contract between the data (``scenarios``) and the
simulator (``polamp_env``); files are read and written by ``scenarios.io``.
All states are rear-axle states ``(x, y, theta, v, gamma)`` (see ``scenarios.kinematics``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from scenarios.polygons import check_polygon, split_convex

MAX_MAP_SIDE = 10_000.0      # m: a map's largest side (10 km; the shipped maps are at most 100 m)
MAX_CONTROL_PERIOD = 10_000  # steps an NPC's control row is held at most (1,000 s at dt = 0.1 s)


def _vector(value, size: int, what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (size,):
        raise ValueError(f"{what} must have {size} numbers, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be finite, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Box:
    """A static rectangle: centre (x, y), heading theta, ``length`` along its own x axis."""

    x: float
    y: float
    theta: float
    length: float
    width: float

    def __post_init__(self) -> None:
        values = (self.x, self.y, self.theta, self.length, self.width)
        if not all(np.isfinite(values)):
            raise ValueError(f"Box values must be finite, got {values}")
        if not (self.length > 0 and self.width > 0):
            raise ValueError(f"Box length and width must be positive, got {self.length}, {self.width}")

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.theta, self.length, self.width])


@dataclass(frozen=True, eq=False)
class Polygon:
    """A static obstacle drawn as a simple polygon (convex or not), ``points`` (k, 2) in order.

    The outline is checked when made (``scenarios.polygons.check_polygon``) and kept
    counter-clockwise; ``parts`` are the convex pieces the simulator and planners collide with,
    ``bounds`` their boxes ``(m, 4)`` of (x_min, y_min, x_max, y_max), to test only the parts near.
    """

    points: np.ndarray
    parts: tuple[np.ndarray, ...] = field(init=False, repr=False)
    bounds: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        points = check_polygon(self.points)
        points.setflags(write=False)
        parts = tuple(split_convex(points))
        for part in parts:
            part.setflags(write=False)
        bounds = np.array([np.r_[p.min(0), p.max(0)] for p in parts]).reshape(-1, 4)
        bounds.setflags(write=False)
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "parts", parts)
        object.__setattr__(self, "bounds", bounds)


@dataclass(frozen=True, eq=False)
class NPCScript:
    """A moving car: its initial state and its control script.

    Row k of ``controls`` (a, omega) is applied from step ``k * control_period`` on (the
    period is the scene's); after the last row the car coasts with zero controls.
    """

    state: np.ndarray
    controls: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "state", _vector(self.state, 5, "NPC state"))
        controls = np.asarray(self.controls, dtype=np.float64)
        if controls.ndim != 2 or controls.shape[1] != 2:
            raise ValueError(f"NPC controls must be an (m, 2) array of (a, omega), got shape {controls.shape}")
        if not np.all(np.isfinite(controls)):
            raise ValueError("NPC controls must be finite")
        controls.setflags(write=False)
        object.__setattr__(self, "controls", controls)


@dataclass(frozen=True, eq=False)
class Task:
    """One query: drive from ``start`` to ``goal`` while the ``npcs`` move."""

    start: np.ndarray
    goal: np.ndarray
    npcs: tuple[NPCScript, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _vector(self.start, 5, "task start"))
        object.__setattr__(self, "goal", _vector(self.goal, 5, "task goal"))
        object.__setattr__(self, "npcs", tuple(self.npcs))


@dataclass(frozen=True, eq=False)
class Scene:
    """A map of ``size = (width, height)`` metres, the box [0, width] x [0, height], each side
    at most ``MAX_MAP_SIDE``.

    Its static obstacles are ``boxes`` (the common case) and ``polygons``."""

    name: str
    size: tuple[float, float]
    boxes: tuple[Box, ...] = ()
    tasks: tuple[Task, ...] = ()
    control_period: int = 10
    meta: dict = field(default_factory=dict)
    polygons: tuple[Polygon, ...] = ()

    def __post_init__(self) -> None:
        try:
            size = tuple(float(s) for s in self.size)
        except (TypeError, ValueError, OverflowError):  # OverflowError: an int beyond any float
            size = (np.nan,)
        if len(size) != 2 or not all(np.isfinite(size)) or min(size) <= 0:
            raise ValueError(f"Scene {self.name!r}: size must be two positive numbers, got {self.size!r}")
        if max(size) > MAX_MAP_SIDE:
            raise ValueError(f"Scene {self.name!r}: a map side is at most {MAX_MAP_SIDE:g} m "
                             f"(scenarios.scene.MAX_MAP_SIDE), got {self.size!r}")
        if not 1 <= self.control_period <= MAX_CONTROL_PERIOD:
            raise ValueError(f"Scene {self.name!r}: control_period must lie in [1, {MAX_CONTROL_PERIOD}] "
                             f"(scenarios.scene.MAX_CONTROL_PERIOD), got {self.control_period}")
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "boxes", tuple(self.boxes))
        object.__setattr__(self, "tasks", tuple(self.tasks))
        polygons = tuple(p if isinstance(p, Polygon) else Polygon(p) for p in self.polygons)
        object.__setattr__(self, "polygons", polygons)

    def box_array(self) -> np.ndarray:
        """Boxes as an ``(n, 5)`` array of (x, y, theta, length, width)."""
        return np.array([b.as_array() for b in self.boxes]).reshape(-1, 5)

    def convex_parts(self) -> list[np.ndarray]:
        """Every polygon's convex parts, (m, 2) counter-clockwise each, polygon after polygon."""
        return [part for p in self.polygons for part in p.parts]
