"""An independent check of a plan: shapely polygons and the car's equations in closed form.

Nothing here imports the simulator (only the car's parameter types from
``scenarios.kinematics``, not its model). The verifier re-derives every row from the previous one
(eq. 1 under a zero-order hold: v and gamma take their new values, then the rear axle follows
that circle exactly), checks every bound, that the speed changes sign only through a stop (a
gear change), and checks the car against static boxes, polygon obstacles (their drawn
outlines, convex or not, as shapely polygons: not the simulator's convex parts), the map
border and every NPC at every time stamp *and between stamps*: inside a step each body moves
rigidly (the car on its circle, an NPC by the rotation that takes its pose at one stamp to the
next), so a clearance larger than how far any point can move proves a stretch free, and a
stretch that cannot be proved free is halved until it is, or until a collision is found.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import Polygon, box

from scenarios.kinematics import CarShape, VehicleLimits
from scenarios.tolerance import PLAN_TOLERANCE

TOL_STATE = 1e-5  # m, rad, m/s: plans stored with 6 decimals must still pass
STOP_SPEED = 1e-3  # m/s: a row this slow is a stop, where the gear may change from forward to reverse


@dataclass
class Verification:
    ok: bool
    problems: list[str] = field(default_factory=list)
    first_bad_row: int | None = None  # the earliest row a problem was found at

    def __bool__(self) -> bool:
        return self.ok


def _wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def _rect(cx: float, cy: float, theta: float, length: float, width: float) -> Polygon:
    c, s = math.cos(theta), math.sin(theta)
    hl, hw = length / 2, width / 2
    return Polygon([(cx + c * dx - s * dy, cy + s * dx + c * dy)
                    for dx, dy in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))])


def _advance(x, y, theta, v, gamma, duration, wheelbase):
    """Rear axle after ``duration`` at constant (v, gamma): the circle of radius L / tan(gamma)."""
    if abs(math.tan(gamma)) < 1e-12:
        return x + v * duration * math.cos(theta), y + v * duration * math.sin(theta), theta
    radius = wheelbase / math.tan(gamma)
    theta1 = theta + v * duration / radius
    return x + radius * (math.sin(theta1) - math.sin(theta)), y - radius * (math.cos(theta1) - math.cos(theta)), theta1


def _screw(p0: np.ndarray, p1: np.ndarray, f: float) -> tuple[float, float, float]:
    """The pose a fraction ``f`` along the rigid planar motion (a rotation about a fixed
    point, or a translation) that takes pose ``p0`` to ``p1``."""
    dtheta = float(_wrap(p1[2] - p0[2]))
    d = p1[:2] - p0[:2]
    if abs(dtheta) < 1e-9:
        return p0[0] + f * d[0], p0[1] + f * d[1], p0[2]
    # centre c with p1 = c + R(dtheta)(p0 - c); solve (I - R) c = p1 - R p0
    c, s = math.cos(dtheta), math.sin(dtheta)
    rhs = p1[:2] - np.array([c * p0[0] - s * p0[1], s * p0[0] + c * p0[1]])
    m = np.array([[1 - c, s], [-s, 1 - c]])
    centre = np.linalg.solve(m, rhs)
    cf, sf = math.cos(f * dtheta), math.sin(f * dtheta)
    r = p0[:2] - centre
    return centre[0] + cf * r[0] - sf * r[1], centre[1] + sf * r[0] + cf * r[1], p0[2] + f * dtheta


def verify(trajectory: np.ndarray, size: tuple[float, float], boxes: np.ndarray, npc_poses: np.ndarray,
           goal: np.ndarray, car: CarShape = CarShape(), limits: VehicleLimits = VehicleLimits(),
           start: np.ndarray | None = None,
           tolerance: tuple[float, float] = PLAN_TOLERANCE.pair, max_problems: int = 20,
           polygons=()) -> Verification:
    """Check a trajectory ``(n, 8)`` of rows (t, x, y, theta, v, gamma, a, omega).

    ``boxes`` (m, 5): static boxes (x, y, theta, length, width); ``npc_poses`` (k, n, 3): every
    NPC's body-centre pose at every row's time (NPCs are car-sized); ``goal``: the rear-axle
    pose to reach within ``tolerance`` (m, rad); ``polygons``: static obstacles as outlines
    ((k, 2) points each, simple polygons, convex or not).
    """
    problems: list[tuple[int, str]] = []

    def bad(row: int, what: str) -> None:
        problems.append((row, what))

    traj = np.asarray(trajectory, dtype=np.float64)
    npc_poses = np.asarray(npc_poses, dtype=np.float64).reshape(-1, len(traj), 3)
    if traj.ndim != 2 or traj.shape[1] != 8 or len(traj) < 2:
        return Verification(False, [f"a trajectory needs at least 2 rows of 8 numbers, got shape {traj.shape}"], 0)
    if not np.all(np.isfinite(traj)):
        row = int(np.flatnonzero(~np.isfinite(traj).all(axis=1))[0])
        return Verification(False, [f"row {row}: not finite"], row)
    t, x, y, th, v, g, a, w = traj.T
    dt = limits.dt
    steps = np.diff(t)
    for k in np.flatnonzero(np.abs(steps - dt) > 1e-6)[:3]:
        bad(int(k + 1), f"row {k + 1}: time step {steps[k]:.6f} s, not dt = {dt} s")
    eps = 1e-6  # bounds hold to the 6 decimals plan.json keeps
    for name, values, low, high in (("v", v, limits.v_min, limits.v_max),
                                    ("gamma", g, -limits.gamma_max, limits.gamma_max),
                                    ("a", a, -limits.a_max, limits.a_max),
                                    ("omega", w, -limits.omega_max, limits.omega_max)):
        out = np.flatnonzero((values < low - eps) | (values > high + eps))
        for k in out[:3]:
            bad(int(k), f"row {k}: {name} = {values[k]:.6g} outside [{low:.6g}, {high:.6g}]")
    if start is not None:
        s = np.asarray(start, dtype=np.float64)
        if math.hypot(x[0] - s[0], y[0] - s[1]) > TOL_STATE or abs(float(_wrap(th[0] - s[2]))) > TOL_STATE:
            bad(0, f"row 0: the trajectory starts at {traj[0, 1:4].round(3).tolist()}, "
                   f"not at the start {s[:3].round(3).tolist()}")
    # forward to reverse (or back) only through a stop: v may not jump across zero between rows
    moving = np.where(np.abs(v) <= STOP_SPEED, 0, np.sign(v))
    flips = np.flatnonzero(moving[1:] * moving[:-1] < 0)
    for k in flips[:3]:
        bad(int(k + 1), f"row {k + 1}: the speed changes sign from {v[k]:+.4f} to {v[k + 1]:+.4f} m/s without a "
                        f"stop (a gear change needs a row with |v| <= {STOP_SPEED:g} m/s)")
    # the controls reproduce the states
    for k in range(len(traj) - 1):
        v1 = min(max(v[k] + a[k] * dt, limits.v_min), limits.v_max)
        v1 = 0.0 if v1 * v[k] < 0.0 else v1  # the car model stops before it changes gear
        g1 = min(max(g[k] + w[k] * dt, -limits.gamma_max), limits.gamma_max)
        x1, y1, th1 = _advance(x[k], y[k], th[k], v1, g1, dt, car.wheelbase)
        err = max(abs(v1 - v[k + 1]), abs(g1 - g[k + 1]), math.hypot(x1 - x[k + 1], y1 - y[k + 1]),
                  abs(float(_wrap(th1 - th[k + 1]))))
        if err > TOL_STATE:
            bad(k + 1, f"row {k + 1}: the state is {err:.3g} away from what row {k}'s controls give (a jump)")
            if len(problems) >= max_problems:
                break
    if not problems:
        _check_collisions(traj, size, boxes, polygons, npc_poses, car, dt, bad, max_problems, problems)
    d = math.hypot(x[-1] - goal[0], y[-1] - goal[1])
    dh = abs(float(_wrap(th[-1] - goal[2])))
    if d > tolerance[0] + 1e-9 or dh > tolerance[1] + 1e-9:
        bad(len(traj) - 1, f"the last row is {d:.3f} m and {math.degrees(dh):.1f} deg from the goal "
                           f"(tolerance {tolerance[0]} m, {math.degrees(tolerance[1]):.1f} deg)")
    problems.sort(key=lambda p: p[0])
    return Verification(not problems, [p[1] for p in problems[:max_problems]], problems[0][0] if problems else None)


def _check_collisions(traj, size, boxes, polygons, npc_poses, car: CarShape, dt, bad, max_problems,
                      problems) -> None:
    t, x, y, th, v, g = traj.T[:6]
    width, height = size
    slab = 10.0
    static = [_rect(*b) for b in np.asarray(boxes, dtype=np.float64).reshape(-1, 5)]
    names = [f"static box {i}" for i in range(len(static))]
    for i, points in enumerate(polygons):
        outline = Polygon(np.asarray(points, dtype=np.float64).reshape(-1, 2))
        if not outline.is_valid or outline.area <= 0:
            bad(0, f"polygon {i} is not a simple polygon of positive area: {shapely.is_valid_reason(outline)}")
            return
        static.append(outline)
        names.append(f"polygon {i}")
    for poly, name in ((box(-slab, -slab, 0, height + slab), "the map's left border"),
                       (box(width, -slab, width + slab, height + slab), "the map's right border"),
                       (box(-slab, -slab, width + slab, 0), "the map's bottom border"),
                       (box(-slab, height, width + slab, height + slab), "the map's top border")):
        static.append(poly)
        names.append(name)
    tree = shapely.STRtree(static)
    offset = car.length / 2 - car.rear_overhang
    r_car = math.hypot(car.length / 2, car.width / 2)           # centre to corner
    r_axle = math.hypot(max(car.rear_overhang, car.length - car.rear_overhang), car.width / 2)

    def car_pose(k: int, f: float):
        vk1, gk1 = v[k + 1], g[k + 1]
        ax, ay, ath = _advance(x[k], y[k], th[k], vk1, gk1, f * dt, car.wheelbase)
        return ax + offset * math.cos(ath), ay + offset * math.sin(ath), ath

    def car_poly(k: int, f: float) -> Polygon:
        cx, cy, cth = car_pose(k, f)
        return _rect(cx, cy, cth, car.length, car.width)

    for k in range(len(traj) - 1):
        speed_car = abs(v[k + 1]) * (1 + abs(math.tan(g[k + 1])) * r_axle / car.wheelbase)  # fastest point, m/s
        reach = speed_car * dt
        cx0, cy0, _ = car_pose(k, 0.0)
        sweep = shapely.Point(cx0, cy0).buffer(r_car + reach + 1e-6)
        candidates = [(static[i], names[i], 0.0) for i in tree.query(sweep)]
        for j in range(npc_poses.shape[0]):
            p0, p1 = npc_poses[j, k], npc_poses[j, k + 1]
            dth = float(_wrap(p1[2] - p0[2]))
            chord = math.hypot(*(p1[:2] - p0[:2]))
            arc = chord / (math.sin(dth / 2) / (dth / 2)) if abs(dth) > 1e-9 else chord
            speed_npc = (arc + abs(dth) * r_car) / dt
            if math.hypot(p0[0] - cx0, p0[1] - cy0) > 2 * r_car + reach + speed_npc * dt + 1e-6:
                continue
            candidates.append(((p0, p1), f"NPC {j}", speed_npc))
        for obstacle, name, speed_obs in candidates:
            if isinstance(obstacle, tuple):
                p0, p1 = obstacle
                obs_poly = lambda f, p0=p0, p1=p1: _rect(*_screw(p0, p1, f), car.length, car.width)  # noqa: E731
            else:
                obs_poly = lambda f, poly=obstacle: poly  # noqa: E731
            hit = _first_contact(car_poly, obs_poly, k, (speed_car + speed_obs) * dt)
            if hit is not None:
                when = t[k] + hit * dt
                where = "at" if hit in (0.0, 1.0) else "between stamps, at"
                bad(k if hit == 0.0 else k + 1,
                    f"t = {when:.3f} s (row {k}): the car overlaps {name} ({where} that time)")
                if len(problems) >= max_problems:
                    return


def _first_contact(car_poly, obs_poly, k: int, relative_reach: float, depth_limit: int = 14) -> float | None:
    """The fraction of step ``k`` at which the two bodies touch, or None if they never do.

    ``relative_reach``: how far points of the two bodies can approach each other in one step.
    """
    for f in (0.0, 1.0):
        if car_poly(k, f).distance(obs_poly(f)) <= 0.0:
            return f
    stack = [(0.0, 1.0, 0)]
    while stack:
        f0, f1, depth = stack.pop()
        fm = 0.5 * (f0 + f1)
        gap = car_poly(k, fm).distance(obs_poly(fm))
        if gap <= 0.0:
            return fm
        if gap > relative_reach * (f1 - f0) / 2 or depth >= depth_limit:
            continue  # proved free (or a gap below relative_reach / 2**15, a few hundredths of a mm)
        stack.append((fm, f1, depth + 1))
        stack.append((f0, fm, depth + 1))
    return None


def verify_record(record: dict, tolerance: tuple[float, float] = PLAN_TOLERANCE.pair) -> Verification:
    """Verify a ``plan.json`` record: trajectory, scene, NPC poses at its stamps, car, limits."""
    c, lim = record["car"], record["limits"]
    car = CarShape(c["length"], c["width"], c["wheelbase"], c["rear_overhang"])
    limits = VehicleLimits(lim["a_max"], lim["omega_max"], lim["v_min"], lim["v_max"], lim["gamma_max"], lim["dt"])
    traj = np.asarray(record["trajectory"], dtype=np.float64)
    npcs = np.asarray(record["npc_poses"]["poses"], dtype=np.float64).reshape(-1, len(traj), 3)
    return verify(traj, tuple(record["scene"]["size"]), np.asarray(record["scene"]["boxes"]).reshape(-1, 5), npcs,
                  np.asarray(record["goal"]), car, limits, np.asarray(record["start"]), tolerance,
                  polygons=record["scene"].get("polygons", []))

