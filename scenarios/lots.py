"""Parking lots with stalls: perpendicular stalls on both sides of aisles, parked cars in a share
of them, and tasks of four kinds (issue 13).

The lot, from the bottom of the map up: a wall, then per aisle a row of stalls opening upwards,
the aisle, a row opening downwards, and between two such double rows a kerb (the rows stand back
to back across it); a wall on top. On the left and right an end lane joins the aisles, and walls
close the lot on those sides too. Walls and kerbs are boxes, so the lot keeps its shape in an
env run with ``"border": false``. Stall lines are paint, not boxes.

Tasks (rear-axle states at rest), their kind in ``scene.meta["tasks"][k]["kind"]`` (``Task`` has
no kind field):

* ``aisle-to-aisle``: from one aisle to another (the same one in a lot with a single aisle);
* ``head-in``: from an aisle into a free stall, the goal facing into the stall;
* ``reverse-in``: likewise, the goal facing out of the stall (the car backed in);
* ``out-of-stall``: from a free stall (the car parked head-in or backed in, in ``parked``)
  to an aisle.

A robot pose in a stall is centred in it; a parked car (a box of the car's size) stands at the
back of its stall with a little seeded jitter, always inside it. ``lot_stalls()`` is the shipped
evaluation set ``lot-stalls``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from scenarios.io import task_problems
from scenarios.kinematics import CarShape, box_corners, rear_axle_pose, wrap_angle
from scenarios.scene import Box, Scene, Task

KINDS = ("aisle-to-aisle", "head-in", "reverse-in", "out-of-stall")
STALL_WIDTH, STALL_DEPTH = 2.5, 5.0   # m, the stalls
LOT_STALLS_SEED = 13                  # the shipped set's seed (the number)
LOT_STALLS = {"rows": 4, "stalls_per_row": 10, "aisle": 6.5, "lane": 6.5, "occupancy": 0.6,
              "tasks": {kind: 5 for kind in KINDS}}
MIN_TASK_DISTANCE = 8.0               # m between start and goal rear axles
MAX_TRIES = 10_000


@dataclass(frozen=True)
class Stall:
    """A stall: its centre, ``theta`` the heading from its aisle into it (towards its back)."""

    x: float
    y: float
    theta: float
    row: int
    aisle: int

    def corners(self, width: float = STALL_WIDTH, depth: float = STALL_DEPTH) -> np.ndarray:
        return box_corners(self.x, self.y, self.theta, depth, width)


@dataclass(frozen=True)
class Layout:
    """The lot's geometry without cars or tasks: what the rng does not change."""

    size: tuple[float, float]
    stalls: tuple[Stall, ...]
    aisles: tuple[tuple[float, float, float], ...]   # (centre line y, x from, x to) of each aisle
    walls: tuple[Box, ...]                           # walls and kerbs


def _number(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def _count(value, name: str, least: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < least:
        raise ValueError(f"{name} must be a whole number >= {least}, got {value!r}")
    return int(value)


def layout(rows: int = 4, stalls_per_row: int = 10, aisle: float = 6.5, lane: float = 6.5,
           stall_width: float = STALL_WIDTH, stall_depth: float = STALL_DEPTH, wall: float = 0.3,
           kerb: float = 0.3, shape: CarShape = CarShape()) -> Layout:
    """The stalls, aisles, walls and map size of a lot; every argument is checked, and a lot the
    car cannot use (an aisle or end lane it cannot stand across, a stall it does not fit) is an
    error rather than a scene no planner can solve."""
    rows = _count(rows, "rows", 1)
    if rows % 2:
        raise ValueError(f"rows must be even (every aisle has a row of stalls on both sides), got {rows}")
    n = _count(stalls_per_row, "stalls_per_row", 1)
    aisle, lane = _number(aisle, "aisle"), _number(lane, "lane")
    stall_width, stall_depth = _number(stall_width, "stall_width"), _number(stall_depth, "stall_depth")
    wall, kerb = _number(wall, "wall"), _number(kerb, "kerb")
    for value, name in ((aisle, "aisle"), (lane, "lane")):
        if value < shape.length:
            raise ValueError(f"{name} of {value:g} m is narrower than the car is long ({shape.length:g} m): the car "
                             "could not even stand across it to turn into or out of a stall (lots have 6-7 m aisles)")
    if stall_width < shape.width + 0.2 or stall_depth < shape.length + 0.4:
        raise ValueError(f"a {stall_width:g} x {stall_depth:g} m stall does not hold the {shape.length:g} x "
                         f"{shape.width:g} m car with room to spare (at least 0.2 m across and 0.4 m along)")
    for value, name in ((wall, "wall"), (kerb, "kerb")):
        if value <= 0:
            raise ValueError(f"{name} thickness must be positive, got {value:g}")
    x_lo = wall + lane
    width = 2 * (wall + lane) + n * stall_width
    xs = [round(x_lo + (i + 0.5) * stall_width, 6) for i in range(n)]
    stalls, aisles, kerbs = [], [], []
    y = wall
    for a in range(rows // 2):
        cy = round(y + stall_depth / 2, 6)
        stalls += [Stall(x, cy, -math.pi / 2, 2 * a, a) for x in xs]   # opens upwards
        y += stall_depth
        aisles.append((round(y + aisle / 2, 6), wall, round(width - wall, 6)))
        y += aisle
        cy = round(y + stall_depth / 2, 6)
        stalls += [Stall(x, cy, math.pi / 2, 2 * a + 1, a) for x in xs]  # opens downwards
        y += stall_depth
        if a < rows // 2 - 1:
            kerbs.append(Box(width / 2, y + kerb / 2, 0.0, n * stall_width, kerb))
            y += kerb
    height = y + wall
    walls = [Box(width / 2, wall / 2, 0.0, width, wall), Box(width / 2, height - wall / 2, 0.0, width, wall),
             Box(wall / 2, height / 2, 0.0, wall, height - 2 * wall),
             Box(width - wall / 2, height / 2, 0.0, wall, height - 2 * wall)]
    rounded = tuple(Box(*(round(float(v), 6) for v in b.as_array())) for b in walls + kerbs)
    return Layout((round(width, 6), round(height, 6)), tuple(stalls), tuple(aisles), rounded)


def _stall_pose(stall: Stall, facing_in: bool, shape: CarShape) -> np.ndarray:
    """The robot centred in ``stall``, facing into it (head-in) or out of it (backed in)."""
    theta = float(wrap_angle(stall.theta if facing_in else stall.theta + math.pi))
    x, y, _ = rear_axle_pose(np.array([stall.x, stall.y, theta]), shape)
    return np.array([round(float(x), 6), round(float(y), 6), theta, 0.0, 0.0])


def _parked_car(rng: np.random.Generator, stall: Stall, width: float, depth: float, shape: CarShape) -> Box:
    """A car of the robot's size at the back of ``stall``, jittered but inside the stall (the jitter
    is bounded by the spare room that ``layout`` guarantees)."""
    spare_x, spare_y = width - shape.width, depth - shape.length
    back_gap = rng.uniform(0.25, 0.6) * spare_y
    side = rng.uniform(-0.4, 0.4) * spare_x / 2
    turn = rng.uniform(-0.02, 0.02)
    along = depth / 2 - back_gap - shape.length / 2        # from the stall's centre towards its back
    c, s = math.cos(stall.theta), math.sin(stall.theta)
    x = stall.x + c * along - s * side
    y = stall.y + s * along + c * side
    return Box(round(x, 3), round(y, 3), round(stall.theta + turn, 4), shape.length, shape.width)


def _aisle_pose(rng: np.random.Generator, lot: Layout, aisle: int) -> np.ndarray:
    """A pose on an aisle's centre line, along it either way, the car within the rows' length."""
    y, _, _ = lot.aisles[aisle]
    xs = [s.x for s in lot.stalls]
    theta = float(wrap_angle(math.pi * int(rng.integers(2))))
    lo, hi = min(xs), max(xs)
    x = round(float(rng.uniform(lo, hi)), 3)
    return np.array([x, y, theta, 0.0, 0.0])


def stall_lot(rng: np.random.Generator, rows: int = 4, stalls_per_row: int = 10, aisle: float = 6.5,
              lane: float = 6.5, occupancy: float = 0.6, tasks: Mapping[str, int] | None = None,
              name: str = "stall-lot", stall_width: float = STALL_WIDTH, stall_depth: float = STALL_DEPTH,
              shape: CarShape = CarShape()) -> Scene:
    """A lot of ``rows`` rows of ``stalls_per_row`` stalls (see the module's docstring), a share
    ``occupancy`` of them (rounded to whole stalls) holding parked cars, and ``tasks[kind]`` tasks
    of each kind (5 of each by default), grouped by kind in the order of ``KINDS``.

    Stall tasks use distinct free stalls while there are enough of them. Every start and goal is
    checked with ``scenarios.io.task_problems`` (inside the map, off every box)."""
    lot = layout(rows, stalls_per_row, aisle, lane, stall_width, stall_depth, shape=shape)
    occupancy = _number(occupancy, "occupancy")
    if not 0 <= occupancy <= 1:
        raise ValueError(f"occupancy is a share of the stalls and must lie in [0, 1], got {occupancy:g}")
    counts = {kind: 5 for kind in KINDS} if tasks is None else dict(tasks)
    unknown = sorted(set(counts) - set(KINDS))
    if unknown:
        raise ValueError(f"unknown task kinds {unknown}; the kinds are {list(KINDS)}")
    counts = {kind: _count(counts.get(kind, 0), f"tasks[{kind!r}]", 0) for kind in KINDS}

    n_parked = int(round(occupancy * len(lot.stalls)))
    order = rng.permutation(len(lot.stalls))
    occupied = sorted(int(i) for i in order[:n_parked])
    free = [int(i) for i in order[n_parked:]]          # in the drawn order: task stalls come from here
    stall_tasks = counts["head-in"] + counts["reverse-in"] + counts["out-of-stall"]
    if stall_tasks and not free:
        raise ValueError(f"occupancy {occupancy:g} leaves no free stall of {len(lot.stalls)} for the "
                         f"{stall_tasks} stall tasks")
    parked = [_parked_car(rng, lot.stalls[i], stall_width, stall_depth, shape) for i in occupied]
    boxes = lot.walls + tuple(parked)
    scene_tasks, info = [], []
    next_free = 0

    def aisle_pose(aisle_index: int, away_from: np.ndarray) -> np.ndarray:
        for _ in range(MAX_TRIES):
            pose = _aisle_pose(rng, lot, aisle_index)
            if math.dist(pose[:2], away_from[:2]) >= MIN_TASK_DISTANCE:
                return pose
        raise ValueError(f"no aisle pose {MIN_TASK_DISTANCE:g} m from {away_from[:2].tolist()}: the lot is too small")

    n_aisles = len(lot.aisles)
    for kind in KINDS:
        for _ in range(counts[kind]):
            if kind == "aisle-to-aisle":
                a = int(rng.integers(n_aisles))
                b = a if n_aisles == 1 else int((a + 1 + rng.integers(n_aisles - 1)) % n_aisles)
                start = _aisle_pose(rng, lot, a)
                goal = aisle_pose(b, start)
                scene_tasks.append(Task(start, goal))
                info.append({"kind": kind, "from_aisle": a, "to_aisle": b})
                continue
            stall_index = free[next_free % len(free)]
            next_free += 1
            stall = lot.stalls[stall_index]
            a = int(rng.integers(n_aisles))
            if kind == "out-of-stall":
                facing_in = bool(rng.integers(2))
                start = _stall_pose(stall, facing_in, shape)
                goal = aisle_pose(a, start)
                entry = {"kind": kind, "stall": stall_index, "parked": "head-in" if facing_in else "reverse-in",
                         "to_aisle": a}
            else:
                goal = _stall_pose(stall, kind == "head-in", shape)
                start = aisle_pose(a, goal)
                entry = {"kind": kind, "stall": stall_index, "from_aisle": a}
            scene_tasks.append(Task(start, goal))
            info.append(entry)

    meta = {"generator": "scenarios.lots.stall_lot",
            "params": {"rows": int(rows), "stalls_per_row": int(stalls_per_row), "aisle": float(aisle),
                       "lane": float(lane), "occupancy": occupancy, "stall": [float(stall_width), float(stall_depth)],
                       "tasks": counts},
            "stalls": [[s.x, s.y, s.theta] for s in lot.stalls],
            "stall_rows": [s.row for s in lot.stalls],
            "aisles": [list(a) for a in lot.aisles],
            "walls": len(lot.walls), "parked": occupied,
            "tasks": info,
            "stall_heading": "from the aisle into the stall",
            "boxes": "walls and kerbs first (meta walls), then one parked car per stall in meta parked, in order"}
    scene = Scene(name, lot.size, boxes, tuple(scene_tasks), control_period=10, meta=meta)
    for k in range(len(scene.tasks)):
        problems = task_problems(scene, k, shape)
        if problems:   # by construction there are none; say which if a parameter change broke that
            raise RuntimeError(f"{name}: task {k} ({info[k]['kind']}): {problems[0][1]}")
    return scene


def lot_stalls() -> Scene:
    """The shipped evaluation set ``lot-stalls``: 20 tasks, 5 of each kind, on a 4-row lot of
    40 stalls (60 % occupied) with 6.5 m aisles, seed ``LOT_STALLS_SEED``."""
    scene = stall_lot(np.random.default_rng(LOT_STALLS_SEED), name="lot-stalls", **LOT_STALLS)
    scene.meta["seed"] = LOT_STALLS_SEED
    scene.meta["built_by"] = "python -m scenarios.build --only lots"
    return scene
