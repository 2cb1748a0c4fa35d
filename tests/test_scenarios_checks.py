"""Independent validity checks for tasks (shapely, built from the raw numbers, not our code).

A helper module, no tests."""

import math

import numpy as np
from shapely.geometry import Polygon, box as shapely_box

L, W, OVERHANG, WHEELBASE = 3.8, 2.0, 0.65, 2.5
TOUCH = 1e-6      # overlaps thinner than this count as touching


def car_polygon(state) -> Polygon:
    """The car body from a rear-axle state."""
    x, y, th = state[0], state[1], state[2]
    c, s = math.cos(th), math.sin(th)
    local = [(-OVERHANG, -W / 2), (L - OVERHANG, -W / 2), (L - OVERHANG, W / 2), (-OVERHANG, W / 2)]
    return Polygon([(x + c * lx - s * ly, y + s * lx + c * ly) for lx, ly in local])


def box_polygon(b) -> Polygon:
    c, s = math.cos(b.theta), math.sin(b.theta)
    hl, hw = b.length / 2, b.width / 2
    corners = [(-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw)]
    return Polygon([(b.x + c * lx - s * ly, b.y + s * lx + c * ly) for lx, ly in corners])


def overlaps(a: Polygon, b: Polygon) -> bool:
    return a.intersection(b).area > TOUCH


def simulate(state, controls, n_steps, period=10, dt=0.1):
    """Our own Euler-free re-statement of eq. 1 with the paper's limits (exact arcs)."""
    x, y, th, v, g = (float(u) for u in state)
    out = [(x, y, th)]
    for k in range(n_steps):
        row = k // period
        a, om = controls[row] if row < len(controls) else (0.0, 0.0)
        a = min(max(a, -5.0), 5.0)
        om = min(max(om, -math.pi / 12), math.pi / 12)
        v = min(max(v + a * dt, 0.0), 4.0)
        g = min(max(g + om * dt, -math.pi / 6), math.pi / 6)
        dth = v * dt * math.tan(g) / WHEELBASE
        chord = v * dt * (math.sin(dth / 2) / (dth / 2) if abs(dth) > 1e-12 else 1.0)
        x += chord * math.cos(th + dth / 2)
        y += chord * math.sin(th + dth / 2)
        th += dth
        out.append((x, y, th))
    return np.array(out), v


def task_violations(scene, task, horizon_steps: int = 0, stride: int = 5, check_paths: bool = False):
    """Problems with a task, as strings; NPC states are checked over ``horizon_steps``."""
    w, h = scene.size
    area = shapely_box(0, 0, w, h).buffer(TOUCH)
    boxes = [box_polygon(b) for b in scene.boxes]
    problems = []
    robot = {"start": car_polygon(task.start), "goal": car_polygon(task.goal)}
    for key, car in robot.items():
        if not area.contains(car):
            problems.append(f"{key} leaves the map")
        if any(overlaps(car, b) for b in boxes):
            problems.append(f"{key} overlaps a box")
    starts = []
    for j, npc in enumerate(task.npcs):
        car = car_polygon(npc.state)
        if any(overlaps(car, b) for b in boxes):
            problems.append(f"npc {j} starts in a box")
        if any(overlaps(car, r) for r in robot.values()):
            problems.append(f"npc {j} starts on the robot")
        if any(overlaps(car, o) for o in starts):
            problems.append(f"npc {j} starts on another npc")
        starts.append(car)
        if horizon_steps:
            path, v_end = simulate(npc.state, npc.controls, horizon_steps, scene.control_period)
            inside = all(area.contains(car_polygon(p)) for p in path[::stride])
            if not inside or not area.contains(car_polygon(path[-1])):
                problems.append(f"npc {j} leaves the map")
            if v_end != 0.0:
                problems.append(f"npc {j} still moves at the horizon")
    return problems


def npc_path_clear(scene, npc, horizon_steps: int, stride: int = 5) -> bool:
    boxes = [box_polygon(b) for b in scene.boxes]
    path, _ = simulate(npc.state, npc.controls, horizon_steps, scene.control_period)
    return not any(overlaps(car_polygon(p), b) for p in path[::stride] for b in boxes)


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi
