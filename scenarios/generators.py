"""Seeded task, NPC-script and map generators.

Every generator takes a ``numpy.random.Generator`` and draws from it alone, so the same
seed gives the same output. Poses are rear-axle states ``(x, y, theta, v, gamma)``; the
start and goal of every generated task stand still (v = gamma = 0).

NPC scripts are built one control row at a time (:func:`npc_script`): each row is drawn
until one keeps the car inside the map and off every static box for the row *and* for an
emergency stop after it, so a car that finds no way on can always brake where it is. A
script ends with a braking row; with ``v_min = 0`` (the default limits) the car then
stays where it stopped forever, hence inside the map and off the boxes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from scenarios.geometry import car_rect, corners_of, hits_any, inside_map, rects_overlap
from scenarios.kinematics import (
    CarShape,
    VehicleLimits,
    arc,
    arc_controls,
    arc_ends,
    footprint,
    rear_axle_pose,
    rollout,
    step,
    wrap_angle,
)
from scenarios.scene import Box, NPCScript, Scene, Task

MAX_TRIES = 100_000


def _state(x: float, y: float, theta: float, v: float = 0.0) -> np.ndarray:
    return np.array([x, y, float(wrap_angle(theta)), v, 0.0])


def pose_is_free(state: np.ndarray, size: tuple[float, float], box_corners: np.ndarray,
                 margin: float = 0.0, shape: CarShape = CarShape()) -> bool:
    """Whether a car at ``state`` lies inside the map (by ``margin``) and off every box (by ``margin``)."""
    car = car_rect(state, margin, shape)
    if not inside_map(footprint(state, shape), size, margin):
        return False
    return not (len(box_corners) and rects_overlap(car[None], box_corners).any())


# ---------------------------------------------------------------- robot tasks

ARC_CHECKS = 9  # poses checked along an arc, ends included (0.75 m apart on a 6 m arc)


def free_arcs(poses, speeds: Sequence[float], steering: Sequence[float], duration: float, size: tuple[float, float],
              box_corners: np.ndarray, shape: CarShape = CarShape()) -> np.ndarray:
    """Whether the car stays inside the map and off every box along each arc of ``arc_ends``
    from each of ``poses`` ((n, >=3) rows, or one pose), checked at ARC_CHECKS poses of each:
    (n, arcs), or (arcs,) for one pose."""
    poses = np.asarray(poses, dtype=np.float64)
    one = poses.ndim == 1
    poses = np.atleast_2d(poses)[:, None, None, :]                     # (n, 1, 1, >=3)
    v, g = (c[:, None] for c in arc_controls(speeds, steering))
    t = np.linspace(0.0, duration, ARC_CHECKS)[None, :]
    x, y, theta = arc(poses[..., 0], poses[..., 1], poses[..., 2], v, g, t, shape.wheelbase)
    states = np.stack(np.broadcast_arrays(x, y, theta), axis=-1)     # (n, arcs, checks, 3)
    free = inside_map(footprint(states, shape), size)
    if len(box_corners):
        free &= ~hits_any(car_rect(states, shape=shape), box_corners)
    free = free.all(axis=-1)
    return free[0] if one else free


def arc_tasks(scene: Scene, poses: Sequence, speeds: Sequence[float], steering: Sequence[float], duration: float,
              shape: CarShape = CarShape()) -> list[Task]:
    """Tasks from each of ``poses`` (states, their speed and steering angle kept; or (x, y, theta), at rest)
    to each end (at rest) of the arcs of ``arc_ends`` along which the car stays free on ``scene`` (its
    boxes): the motion primitives POLAMP-A* asks its steer for."""
    starts = [np.array([p[0], p[1], wrap_angle(p[2]), *(p[3:5] if len(p) >= 5 else (0.0, 0.0))]) for p in poses]
    if not starts:
        return []
    free = free_arcs(np.array(starts), speeds, steering, duration, scene.size, corners_of(scene.boxes), shape)
    tasks = []
    for start, free_here in zip(starts, free):
        ends = arc_ends(start, speeds, steering, duration, shape.wheelbase)
        tasks.extend(Task(start, end) for end in ends[free_here])
    return tasks


def sample_empty_task(
    rng: np.random.Generator, size: tuple[float, float] = (40.0, 40.0), min_distance: float = 15.0,
    max_distance: float = 30.0, max_heading_difference: float = math.pi / 4, margin: float = 3.0,
    shape: CarShape = CarShape(), *, max_bearing: float = math.pi / 4,
) -> Task:
    """A task for the empty stage: start and goal at rest, both cars inside the map by ``margin``,
    rear-axle distance in [min_distance, max_distance], heading difference <= max_heading_difference,
    and the goal ahead: its bearing from the start within ``max_bearing`` of the start heading.

    The goal lies ahead as in the authors' training tasks (bearings within 50 deg of the start
    heading, 90 % within 39 deg, over the 1200 of ``train_map*``); the paper's text only gives
    distance and heading rules. ``max_bearing = pi`` puts it anywhere around the start.
    The start is uniform over the map, the goal at a uniform distance and bearing from it;
    candidates that leave the map are rejected.
    """
    return sample_static_task(rng, (), size, min_distance, max_distance, max_heading_difference, margin, shape,
                              max_bearing=max_bearing)


def sample_static_task(
    rng: np.random.Generator, boxes: Sequence[Box], size: tuple[float, float] = (40.0, 40.0),
    min_distance: float = 15.0, max_distance: float = 30.0, max_heading_difference: float = math.pi / 4,
    margin: float = 0.5, shape: CarShape = CarShape(), *, max_bearing: float = math.pi / 4,
) -> Task:
    """A task on a map with static ``boxes`` (the static stage on fragments): the rules of
    :func:`sample_empty_task`, and both cars keep ``margin`` from every box and the border."""
    if not 0 <= max_bearing <= math.pi:
        raise ValueError(f"max_bearing must lie in [0, pi], got {max_bearing}")
    if not 0 <= min_distance <= max_distance:
        raise ValueError(f"need 0 <= min_distance <= max_distance, got {min_distance}, {max_distance}")
    if not 0 <= max_heading_difference <= math.pi:
        raise ValueError(f"max_heading_difference must lie in [0, pi], got {max_heading_difference}")
    corners = corners_of(boxes)
    width, height = size
    for _ in range(MAX_TRIES):
        start = _state(rng.uniform(0, width), rng.uniform(0, height), rng.uniform(-math.pi, math.pi))
        if not pose_is_free(start, size, corners, margin, shape):
            continue
        distance = rng.uniform(min_distance, max_distance)
        bearing = start[2] + rng.uniform(-max_bearing, max_bearing)
        heading = start[2] + rng.uniform(-max_heading_difference, max_heading_difference)
        goal = _state(start[0] + distance * math.cos(bearing), start[1] + distance * math.sin(bearing), heading)
        if pose_is_free(goal, size, corners, margin, shape):
            return Task(start, goal)
    raise RuntimeError(f"no valid task found in {MAX_TRIES} tries on a {size} map with {len(boxes)} boxes")


def sample_evaluation_task(
    rng: np.random.Generator, boxes: Sequence[Box], size: tuple[float, float] = (100.0, 60.0),
    min_distance: float = 50.0, margin: float = 1.0, shape: CarShape = CarShape(),
) -> Task:
    """An evaluation task on a 100 x 60 map (paper, sec. V): start-goal distance >= ``min_distance``,
    headings multiples of 90 deg, positions on the whole-metre grid like the authors' tasks."""
    corners = corners_of(boxes)
    def pose() -> np.ndarray:
        return _state(float(rng.integers(0, int(size[0]) + 1)), float(rng.integers(0, int(size[1]) + 1)),
                      math.pi / 2 * int(rng.integers(0, 4)))
    for _ in range(MAX_TRIES):
        start, goal = pose(), pose()
        if (math.dist(start[:2], goal[:2]) >= min_distance and pose_is_free(start, size, corners, margin, shape)
                and pose_is_free(goal, size, corners, margin, shape)):
            return Task(start, goal)
    raise RuntimeError(f"no evaluation task with distance >= {min_distance} found in {MAX_TRIES} tries")


# ---------------------------------------------------------------- NPC scripts

@dataclass(frozen=True)
class NPCStyle:
    """How an NPC drives: the ranges its target speed and steering are drawn from.

    Each control row steers towards a freshly drawn target speed and steering angle; the
    last ``fallback`` share of a row's candidates draws the steering from the full range,
    so a car that prefers going straight can still turn away from a wall.
    """

    min_speed: float = 0.5
    max_speed: float = 3.0
    steer: float = 1.0          # share of gamma_max the preferred candidates steer within
    candidates: int = 24
    fallback: float = 0.5
    backtracks: int = 30        # dead ends a script may back out of before it stops for good
    lookahead: float = 4.0      # seconds a car must be able to go on after a preferred row (0: no look-ahead)
    decimals: int = 3           # controls are rounded so the stored script is what was checked


def _brake(limits: VehicleLimits) -> np.ndarray:
    return np.array([-limits.a_max, 0.0])


def _candidates(rng: np.random.Generator, state: np.ndarray, style: NPCStyle, limits: VehicleLimits,
                period: int) -> np.ndarray:
    n = style.candidates
    hold = period * limits.dt
    v_target = rng.uniform(style.min_speed, style.max_speed, n)
    share = np.where(np.arange(n) < n * (1 - style.fallback), style.steer, 1.0)
    g_target = rng.uniform(-1, 1, n) * share * limits.gamma_max
    a = np.clip((v_target - state[3]) / hold, -limits.a_max, limits.a_max)
    omega = np.clip((g_target - state[4]) / hold, -limits.omega_max, limits.omega_max)
    return np.round(np.stack([a, omega], axis=1), style.decimals)


def _clear(paths: np.ndarray, size, box_corners, shape, rest_forbidden, early_forbidden, early_mask) -> np.ndarray:
    """Which candidate paths ``(n, k, 5)`` stay inside the map and off the boxes; the last state
    must also be off ``rest_forbidden`` and states flagged by ``early_mask`` off ``early_forbidden``."""
    cars = footprint(paths, shape)                                         # (n, k, 4, 2)
    ok = inside_map(cars, size).all(1)
    ok &= ~hits_any(cars, box_corners).any(1)
    ok &= ~hits_any(cars[:, -1], rest_forbidden)
    if early_mask.any():
        ok &= ~hits_any(cars[:, early_mask], early_forbidden).any(1)
    return ok


def _roll(states: np.ndarray, controls: np.ndarray, n: int, limits, shape) -> np.ndarray:
    """Batched rollout: states ``(c, 5)`` under constant controls ``(c, 2)`` for ``n`` steps -> ``(c, n, 5)``."""
    out = np.empty((len(states), n, 5))
    s = states
    for k in range(n):
        s = step(s, controls[:, 0], controls[:, 1], limits, shape)[0]
        out[:, k] = s
    return out


def _can_escape(states: np.ndarray, first_step: int, size, box_c, style: NPCStyle, early_forbidden, early_steps: int,
                control_period: int, limits: VehicleLimits, shape: CarShape) -> np.ndarray:
    """Whether cars at ``states`` ``(n, 5)`` could slow to 1.5 m/s and go straight, full left or
    full right for ``style.lookahead`` seconds without leaving the map or hitting a box."""
    if style.lookahead <= 0:
        return np.ones(len(states), dtype=bool)
    ends = np.repeat(states, 3, 0)
    escape = np.stack([np.clip((1.5 - ends[:, 3]) / (control_period * limits.dt), -limits.a_max, limits.a_max),
                       np.tile([-limits.omega_max, 0.0, limits.omega_max], len(states))], axis=1)
    n_ahead = int(round(style.lookahead / limits.dt))
    ahead = _roll(ends, escape, n_ahead, limits, shape)
    early = np.arange(first_step, first_step + n_ahead) <= early_steps
    ok = _clear(ahead, size, box_c, shape, np.zeros((0, 4, 2)), early_forbidden, early)
    return ok.reshape(-1, 3).any(1)


def npc_script(
    rng: np.random.Generator, state: np.ndarray, size: tuple[float, float], boxes: Sequence[Box] | np.ndarray,
    duration: float = 60.0, style: NPCStyle = NPCStyle(), prefix: np.ndarray | None = None,
    rest_forbidden: np.ndarray | None = None, early_forbidden: np.ndarray | None = None, early_time: float = 3.0,
    control_period: int = 10, limits: VehicleLimits = VehicleLimits(), shape: CarShape = CarShape(),
) -> tuple[np.ndarray, bool]:
    """A control script ``(m, 2)`` for an NPC starting at ``state``, and whether it drove the full
    ``duration`` (False: it found no safe row and braked early).

    ``prefix`` rows are taken as given (the adversarial approach); the rows after them are drawn
    as described in the module docstring. ``rest_forbidden`` (corners ``(k, 4, 2)``, e.g. the
    robot's goal) may be crossed but not stopped on; ``early_forbidden`` (e.g. the robot's
    start) may not be entered during the first ``early_time`` seconds.
    """
    box_c = boxes if isinstance(boxes, np.ndarray) and boxes.ndim == 3 else corners_of(boxes)
    empty = np.zeros((0, 4, 2))
    rest_forbidden = empty if rest_forbidden is None else rest_forbidden
    early_forbidden = empty if early_forbidden is None else early_forbidden
    brake = _brake(limits)
    rows = [] if prefix is None else [np.asarray(r, dtype=np.float64) for r in np.asarray(prefix).reshape(-1, 2)]
    s = rollout(state, np.array(rows).reshape(-1, 2), len(rows) * control_period, control_period, limits, shape)[-1]
    early_steps = int(round(early_time / limits.dt))
    total_rows = int(math.ceil(duration / (control_period * limits.dt)))
    completed, fails, n_fixed = True, 0, len(rows)
    starts = [s]                      # the state at the start of each drawn row
    while len(rows) < total_rows:
        s = starts[-1]
        cand = _candidates(rng, s, style, limits, control_period)
        many = np.repeat(s[None], len(cand), 0)
        seg = _roll(many, cand, control_period, limits, shape)
        tail = _roll(seg[:, -1], np.repeat(brake[None], len(cand), 0), control_period, limits, shape)
        first = len(rows) * control_period + 1
        paths = np.concatenate([seg, tail], axis=1)
        early = np.arange(first, first + paths.shape[1]) <= early_steps
        ok = _clear(paths, size, box_c, shape, rest_forbidden, early_forbidden, early)
        if not ok.any():
            # a dead end: undo the last few rows and draw them again, a few times at most
            fails += 1
            undo = min(3, len(rows) - n_fixed)
            if fails > style.backtracks or undo == 0:
                completed = False
                break
            del rows[len(rows) - undo:], starts[len(starts) - undo:]
            continue
        # prefer a row after which the car could still slow down and drive straight or turn fully
        # either way for the look-ahead: a car that only checks its stopping distance drives
        # into dead ends it cannot turn out of (it has no reverse)
        good = np.flatnonzero(ok)[:6]
        if style.lookahead > 0:
            good = np.concatenate([good[_can_escape(seg[good, -1], first + control_period, size, box_c, style,
                                                    early_forbidden, early_steps, control_period, limits, shape)],
                                   good])
        pick = int(good[0])
        rows.append(cand[pick])
        starts.append(seg[pick, -1])
    rows.append(brake)
    return np.array(rows), completed


def _free_npc_start(rng, size, box_c, robots, starts, style: NPCStyle, control_period: int,
                    limits: VehicleLimits, shape: CarShape) -> np.ndarray:
    """A random NPC start off the boxes, the robot poses and earlier starts, with a way on."""
    for _ in range(MAX_TRIES):
        v = round(float(rng.uniform(0.0, style.max_speed)), 3)
        s = np.round(_state(rng.uniform(0, size[0]), rng.uniform(0, size[1]), rng.uniform(-math.pi, math.pi), v), 3)
        car = footprint(s, shape)
        if not pose_is_free(s, size, box_c, 0.0, shape) or hits_any(car[None], robots)[0]:
            continue
        if starts and hits_any(car[None], np.array(starts))[0]:
            continue
        if _can_escape(s[None], 1, size, box_c, style, robots, int(round(3.0 / limits.dt)),
                       control_period, limits, shape)[0]:
            return s
    raise RuntimeError(f"could not place an NPC in {MAX_TRIES} tries")


def place_npcs(
    rng: np.random.Generator, count: int, size: tuple[float, float], boxes: Sequence[Box],
    robot_poses: Sequence[np.ndarray], duration: float = 60.0, style: NPCStyle = NPCStyle(),
    clearance: float = 1.0, placements: int = 20, control_period: int = 10,
    limits: VehicleLimits = VehicleLimits(), shape: CarShape = CarShape(),
) -> tuple[list[NPCScript], dict]:
    """``count`` NPCs at random free poses, each with a script from :func:`npc_script`.

    An NPC starts inside the map, off every box, at least ``clearance`` away from every robot
    pose in ``robot_poses`` (starts and goals) and off the earlier NPCs' starts; it may not
    stop on a robot pose nor enter one during the first seconds. An NPC whose script ends
    early (it found no safe way on) is placed again, up to ``placements`` times, keeping the
    longest script. Returns the NPCs and counts (how many drove their full duration, how many
    placements were redone).
    """
    box_c = corners_of(boxes)
    robots = car_rect(np.array(robot_poses).reshape(-1, 5), clearance, shape)
    npcs, starts, full, replaced = [], [], 0, 0
    for _ in range(count):
        best = None
        for _ in range(placements):
            s = _free_npc_start(rng, size, box_c, robots, starts, style, control_period, limits, shape)
            controls, completed = npc_script(rng, s, size, box_c, duration, style, None, robots, robots,
                                             control_period=control_period, limits=limits, shape=shape)
            if best is None or len(controls) > len(best[1]):
                best = (s, controls, completed)
            if completed:
                break
            replaced += 1
        s, controls, completed = best
        full += completed
        starts.append(footprint(s, shape))
        npcs.append(NPCScript(s, controls))
    return npcs, {"npcs": count, "npcs_full_duration": full, "npcs_replaced": replaced}


def extend_npcs(
    rng: np.random.Generator, npcs: Sequence[NPCScript], size: tuple[float, float], boxes: Sequence[Box],
    robot_poses: Sequence[np.ndarray], duration: float, style: NPCStyle = NPCStyle(), clearance: float = 1.0,
    attempts: int = 20, cuts: Sequence[int] = (5, 10, 20, 30), control_period: int = 10,
    limits: VehicleLimits = VehicleLimits(), shape: CarShape = CarShape(),
) -> tuple[list[NPCScript], dict]:
    """The NPCs of :func:`place_npcs` driving on to ``duration``: each script's rows but its final
    braking row are kept as given and rows are drawn after them by :func:`npc_script`'s rules, up
    to ``attempts`` times for one that drives the full duration. A car that finds no way on from
    where its old script ended (facing a wall, say) gets its last ``cuts[0]`` rows drawn again,
    then its last ``cuts[1]``, ... (``attempts // 4`` tries each): only those cars' scripts
    change before the old end. The longest script found is kept. Returns the NPCs and counts
    (how many drove the full new duration, how many had rows of their old script drawn again)."""
    box_c = corners_of(boxes)
    robots = car_rect(np.array(robot_poses).reshape(-1, 5), clearance, shape)
    out, full, cut = [], 0, 0
    for npc in npcs:
        kept = np.asarray(npc.controls)[:-1]  # the braking row ends the old script
        best = None
        for back, tries in ((0, attempts), *((c, max(attempts // 4, 1)) for c in cuts if c < len(kept))):
            for _ in range(tries):
                controls, completed = npc_script(rng, np.asarray(npc.state), size, box_c, duration, style,
                                                 kept[:len(kept) - back], robots, None,
                                                 control_period=control_period, limits=limits, shape=shape)
                if best is None or len(controls) > len(best[0]):
                    best = (controls, completed, back)
                if completed:
                    break
            if best[1]:
                break
        full += best[1]
        cut += best[2] > 0
        out.append(NPCScript(npc.state, best[0]))
    return out, {"npcs": len(npcs), "npcs_full_duration": full, "npcs_with_rows_redrawn": cut}


def adversarial_npc(
    rng: np.random.Generator, task: Task, size: tuple[float, float], boxes: Sequence[Box],
    robot_speed: tuple[float, float] = (2.0, 3.0), crossing: tuple[float, float] = (0.3, 0.8),
    approach: tuple[float, float] = (4.0, 20.0), duration: float = 30.0, style: NPCStyle = NPCStyle(),
    clearance: float = 1.0, tries: int = 2000, control_period: int = 10,
    limits: VehicleLimits = VehicleLimits(), shape: CarShape = CarShape(),
) -> NPCScript:
    """An NPC whose body centre crosses the robot's straight start-goal line at the moment a
    robot driving that line at a speed drawn from ``robot_speed`` gets there.

    The crossing point lies at a share drawn from ``crossing`` of the line; the NPC drives
    straight at constant speed over a distance drawn from ``approach`` at 45-135 deg to the
    line, then on as :func:`npc_script` draws. Its start and approach are checked like any NPC's.
    """
    box_c = corners_of(boxes)
    robots = car_rect(np.stack([task.start, task.goal]), clearance, shape)
    p0, p1 = task.start[:2], task.goal[:2]
    line = math.atan2(*(p1 - p0)[::-1])
    hold = control_period * limits.dt
    brake = _brake(limits)
    for _ in range(tries):
        u = rng.uniform(*crossing)
        point = p0 + u * (p1 - p0)
        t_cross = u * float(np.linalg.norm(p1 - p0)) / rng.uniform(*robot_speed)
        distance = rng.uniform(*approach)
        speed = distance / t_cross
        if not 0.5 <= speed <= limits.v_max:
            continue
        heading = line + rng.choice([-1.0, 1.0]) * rng.uniform(math.pi / 4, 3 * math.pi / 4)
        centre = np.array([point[0] - distance * math.cos(heading), point[1] - distance * math.sin(heading), heading])
        s = np.round(np.concatenate([rear_axle_pose(centre, shape), [speed, 0.0]]), 3)
        if not pose_is_free(s, size, box_c, 0.0, shape) or rects_overlap(footprint(s, shape)[None], robots).any():
            continue
        n_hold = int(math.ceil(t_cross / hold)) + 1
        prefix = np.zeros((n_hold, 2))
        path = rollout(s, np.vstack([prefix, brake]), (n_hold + 1) * control_period, control_period, limits, shape)
        early = np.arange(len(path) - 1) * limits.dt <= 3.0
        if not _clear(path[None, 1:], size, box_c, shape, robots, robots, early)[0]:
            continue
        controls, _ = npc_script(rng, s, size, box_c, max(duration, n_hold * hold), style, prefix, robots, robots,
                                 control_period=control_period, limits=limits, shape=shape)
        return NPCScript(s, controls)
    raise RuntimeError(f"no adversarial NPC found in {tries} tries")


def sample_dynamic_task(
    rng: np.random.Generator, boxes: Sequence[Box] = (), size: tuple[float, float] = (40.0, 40.0),
    min_distance: float = 15.0, max_distance: float = 30.0, max_heading_difference: float = math.pi / 4,
    margin: float = 0.5, robot_speed: tuple[float, float] = (2.0, 3.0), duration: float = 30.0,
    style: NPCStyle = NPCStyle(), shape: CarShape = CarShape(),
) -> Task:
    """A dynamic-stage task: a static-stage task plus one :func:`adversarial_npc` (a task that
    leaves no room for one, e.g. a short line hemmed in by boxes, is drawn again)."""
    for _ in range(100):
        task = sample_static_task(rng, boxes, size, min_distance, max_distance, max_heading_difference, margin, shape)
        try:
            npc = adversarial_npc(rng, task, size, boxes, robot_speed=robot_speed, duration=duration,
                                  style=style, tries=200, shape=shape)
        except RuntimeError:
            continue
        return Task(task.start, task.goal, (npc,))
    raise RuntimeError("no dynamic task with room for an adversarial NPC found in 100 tasks")


# ---------------------------------------------------------------- procedural parking lot

def parking_lot(
    rng: np.random.Generator, size: tuple[float, float] = (60.0, 50.0), slot_width: float = 2.7,
    slot_depth: float = 5.0, aisle: float = 7.0, lane: float = 7.0, occupancy: float = 0.75,
    n_tasks: int = 0, name: str = "parking-lot", shape: CarShape = CarShape(),
) -> Scene:
    """A parking lot: double rows of perpendicular slots (cars parked nose-in, with jitter, some
    slots empty) separated by aisles, an entry lane on the left and an exit lane on the right.

    With ``n_tasks`` the scene also holds parking tasks: start in the entry lane facing into
    the lot, goal centred in an empty slot facing into it (reachable driving forward).
    """
    width, height = size
    x0, x1 = lane, width - lane
    n_slots = int((x1 - x0) // slot_width)
    if n_slots < 1:
        raise ValueError(f"map {size} is too narrow for slots between two {lane} m lanes")
    # rows from the bottom: a single row against the border, then double rows, each with an aisle below
    rows: list[tuple[float, float]] = []    # (slot centre y, heading into the slot)
    y = 0.0
    rows.append((y + slot_depth / 2, -math.pi / 2))
    y += slot_depth + aisle
    while y + 2 * slot_depth + aisle <= height:
        rows.append((y + slot_depth / 2, math.pi / 2))
        rows.append((y + 1.5 * slot_depth, -math.pi / 2))
        y += 2 * slot_depth + aisle
    if y + slot_depth <= height:
        rows.append((y + slot_depth / 2, math.pi / 2))
    boxes, empty = [], []
    start_x = x0 + (x1 - x0 - n_slots * slot_width) / 2
    for cy, heading in rows:
        for i in range(n_slots):
            cx = start_x + (i + 0.5) * slot_width
            if rng.random() >= occupancy:
                empty.append((cx, cy, heading))
                continue
            length = shape.length + rng.uniform(-0.3, 0.5)
            car_width = shape.width + rng.uniform(-0.2, 0.1)
            jitter = (slot_width - car_width) / 2 - 0.15
            boxes.append(Box(round(cx + rng.uniform(-jitter, jitter), 3),
                             round(cy + rng.uniform(-0.3, 0.3), 3),
                             round(heading + rng.uniform(-0.04, 0.04), 4), round(length, 3), round(car_width, 3)))
    tasks = []
    box_c = corners_of(boxes)
    order = rng.permutation(len(empty))
    for k in order[:n_tasks]:
        cx, cy, heading = empty[k]
        goal = np.concatenate([rear_axle_pose(np.array([cx, cy, heading]), shape), [0.0, 0.0]])
        for _ in range(MAX_TRIES):
            start = _state(rng.uniform(1.5, lane - 1.5), rng.uniform(3.0, height - 3.0), 0.0)
            if pose_is_free(start, size, box_c, 0.5, shape):
                break
        tasks.append(Task(np.round(start, 3), goal))
    meta = {"generator": "scenarios.generators.parking_lot", "slots": len(rows) * n_slots,
            "parked": len(boxes), "rows": len(rows)}
    return Scene(name, size, tuple(boxes), tuple(tasks), 10, meta)
