"""The simulation core: every formula of the robot's world written once, compiled with numba.

The pymunk env, the batched env and the planners' RL-Steer all call these kernels, so a
change to the car model, the observation, the reward or the goal test happens here and
nowhere else. ``scenarios.kinematics`` is the readable numpy reference of the car model;
the step kernel computes the same arithmetic in the same order (the tests hold them to
1e-12), without numpy's per-call overhead.

Three packed types travel through the kernels:

- a car: one float64 array (``car_params``; indices ``A_MAX`` ... ``HALF_WIDTH``);
- a scene: ``PackedScene``, the static boxes of one or more maps as rectangles and their
  polygon obstacles as convex parts, each kind sorted into a uniform grid (the broad phase: a
  query touches only the obstacles near it, so the cost stays flat in their number), the map
  sizes and whether the border is a wall;
- an observation layout: ``ObsSpec`` (beams, range and the optional channels).

A tolerance is an array (distance m, heading rad, speed m/s or -1 for "not checked").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numba
import numpy as np

from scenarios.kinematics import STOPPED, CarShape, VehicleLimits

# ---------------------------------------------------------------------------- the car
A_MAX, OMEGA_MAX, V_MIN, V_MAX, GAMMA_MAX, DT, WHEELBASE, CENTER_OFFSET, HALF_LENGTH, HALF_WIDTH = range(10)

POSITION_SCALE = 20.0  # m: goal offsets (and nearby cars' positions) are divided by this to be O(1)
DELTA_SCALE = 1.0  # m: a beam's change since the last step is divided by this (closing at 8 m/s is 0.8)
N_FEATURES = 10  # dx, dy, dtheta, dv, dgamma, theta, v, gamma, a, omega
CAR_FEATURES = 7  # per nearby car: presence, x, y, vx, vy, cos, sin (highway-env's Kinematics layout)


def car_params(limits: VehicleLimits, shape: CarShape) -> np.ndarray:
    """The car's limits and body as the one float64 array every kernel takes."""
    return np.array([limits.a_max, limits.omega_max, limits.v_min, limits.v_max, limits.gamma_max, limits.dt,
                     shape.wheelbase, shape.center_offset, shape.length / 2, shape.width / 2])


@numba.njit(cache=True)
def wrap(angle: float) -> float:
    """An angle in [-pi, pi) (the rule of ``scenarios.kinematics.wrap_angle``)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=True)
def step_into(state, a, omega, p, out, wanted):
    """One step of states ``(n, 5)`` under controls ``a``, ``omega`` ``(n,)`` (paper eq. 1 on an
    exact arc; with reverse gear, a step from one direction of travel into the other stops at
    v = 0 instead, so every gear change passes a row at rest), into ``out``; ``wanted`` ``(n, 2)``
    receives the requested, unclipped (v, gamma)."""
    for i in range(state.shape[0]):
        ai = min(max(a[i], -p[A_MAX]), p[A_MAX])
        wi = min(max(omega[i], -p[OMEGA_MAX]), p[OMEGA_MAX])
        v_w = state[i, 3] + ai * p[DT]
        g_w = state[i, 4] + wi * p[DT]
        v = min(max(v_w, p[V_MIN]), p[V_MAX])
        if v * state[i, 3] < 0.0:  # the gear changes at a stop: a step that would cross v = 0 ends at rest
            v = 0.0
        if abs(v) < STOPPED:  # a stop is exactly a stop (braking to rest can leave ~1e-17 of rounding)
            v = 0.0
        g = min(max(g_w, -p[GAMMA_MAX]), p[GAMMA_MAX])
        theta = state[i, 2]
        dtheta = v * p[DT] * math.tan(g) / p[WHEELBASE]
        half = dtheta / 2.0
        sinc = math.sin(half) / half if half != 0.0 else 1.0
        chord = v * p[DT] * sinc
        mid = theta + half
        out[i, 0] = state[i, 0] + chord * math.cos(mid)
        out[i, 1] = state[i, 1] + chord * math.sin(mid)
        out[i, 2] = wrap(theta + dtheta)
        out[i, 3] = v
        out[i, 4] = g
        wanted[i, 0] = v_w
        wanted[i, 1] = g_w


@numba.njit(cache=True)
def arc_pose(x, y, th, kappa, s):
    """The pose (x, y, theta) after ``s`` m (negative: backwards) on the circle of curvature
    ``kappa`` (1/m, + to the left; 0 is a straight line) from (x, y, th)."""
    if abs(kappa) < 1e-12:
        return x + s * math.cos(th), y + s * math.sin(th), th
    nth = th + kappa * s
    return x + (math.sin(nth) - math.sin(th)) / kappa, y - (math.cos(nth) - math.cos(th)) / kappa, nth


@numba.njit(cache=True)
def rollout_into(states, controls, first_step, period, p):
    """Fill ``states[1:]`` ``(T, n, 5)`` from ``states[0]`` (the state after ``first_step`` steps).

    Row r of ``controls`` ``(n, m, 2)`` acts during steps [r * period, (r + 1) * period);
    after the last row the controls are zero.
    """
    n, m = controls.shape[0], controls.shape[1]
    a = np.zeros(n)
    omega = np.zeros(n)
    wanted = np.empty((n, 2))
    for k in range(states.shape[0] - 1):
        row = (first_step + k) // period
        for i in range(n):
            if row < m:
                a[i] = controls[i, row, 0]
                omega[i] = controls[i, row, 1]
            else:
                a[i] = 0.0
                omega[i] = 0.0
        step_into(states[k], a, omega, p, states[k + 1], wanted)


# ---------------------------------------------------------------------------- rectangles
RECT = 7  # a kernel rectangle: centre x, y, cos, sin of its heading, half length, half width, radius


def rects(boxes: np.ndarray) -> np.ndarray:
    """``(n, 5)`` boxes (x, y, theta, length, width) as ``(n, RECT)`` kernel rectangles."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 5)
    hl, hw = boxes[:, 3] / 2, boxes[:, 4] / 2
    return np.column_stack([boxes[:, 0], boxes[:, 1], np.cos(boxes[:, 2]), np.sin(boxes[:, 2]), hl, hw,
                            np.hypot(hl, hw)])


@numba.njit(cache=True)
def car_rect(state, p, out):
    """The robot's body as a kernel rectangle, from its rear-axle state."""
    c, s = math.cos(state[2]), math.sin(state[2])
    out[0], out[1], out[2], out[3] = state[0] + p[CENTER_OFFSET] * c, state[1] + p[CENTER_OFFSET] * s, c, s
    out[4], out[5], out[6] = p[HALF_LENGTH], p[HALF_WIDTH], math.hypot(p[HALF_LENGTH], p[HALF_WIDTH])


@numba.njit(cache=True)
def npc_rect(pose, p, out):
    """An NPC car (body-centre pose x, y, theta; the robot's shape) as a kernel rectangle."""
    out[0], out[1], out[2], out[3] = pose[0], pose[1], math.cos(pose[2]), math.sin(pose[2])
    out[4], out[5], out[6] = p[HALF_LENGTH], p[HALF_WIDTH], math.hypot(p[HALF_LENGTH], p[HALF_WIDTH])


@numba.njit(cache=True)
def rects_overlap(a, b):
    """Separating-axis test of two rectangles (touching is not overlapping)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    if math.hypot(dx, dy) >= a[6] + b[6]:
        return False
    for ux, uy in ((a[2], a[3]), (-a[3], a[2]), (b[2], b[3]), (-b[3], b[2])):
        ra = a[4] * abs(a[2] * ux + a[3] * uy) + a[5] * abs(-a[3] * ux + a[2] * uy)
        rb = b[4] * abs(b[2] * ux + b[3] * uy) + b[5] * abs(-b[3] * ux + b[2] * uy)
        if abs(dx * ux + dy * uy) >= ra + rb:
            return False
    return True


@numba.njit(cache=True)
def outside(a, width, height):
    """Whether any corner of rectangle ``a`` lies beyond the map's edge."""
    for sl in (-1.0, 1.0):
        for sw in (-1.0, 1.0):
            x = a[0] + sl * a[4] * a[2] - sw * a[5] * a[3]
            y = a[1] + sl * a[4] * a[3] + sw * a[5] * a[2]
            if x < 0.0 or x > width or y < 0.0 or y > height:
                return True
    return False


@numba.njit(cache=True)
def ray_rect(ox, oy, dx, dy, r):
    """Distance along the unit ray (o, d) to rectangle ``r``, inf if missed; 0 from inside."""
    px, py = ox - r[0], oy - r[1]
    c, s = r[2], r[3]
    lx, ly = c * px + s * py, -s * px + c * py
    ldx, ldy = c * dx + s * dy, -s * dx + c * dy
    tmin, tmax = -np.inf, np.inf
    for o, d, h in ((lx, ldx, r[4]), (ly, ldy, r[5])):
        if abs(d) < 1e-15:
            if o < -h or o > h:
                return np.inf
        else:
            t1, t2 = (-h - o) / d, (h - o) / d
            if t1 > t2:
                t1, t2 = t2, t1
            tmin, tmax = max(tmin, t1), min(tmax, t2)
    if tmax < tmin or tmax < 0.0:
        return np.inf
    return max(tmin, 0.0)


@numba.njit(cache=True)
def beam_span(cx, cy, heading, x, y, radius, max_range, nb):
    """The beams k_lo..k_hi (indices modulo ``nb``; none when k_hi < k_lo) of a lidar at (cx, cy)
    that can meet the disc of ``radius`` around (x, y): those inside its angular span."""
    ddx, ddy = x - cx, y - cy
    dist = math.hypot(ddx, ddy)
    if dist - radius >= max_range:
        return 0, -1
    if dist <= radius:
        return 0, nb - 1
    spacing = 2.0 * math.pi / nb
    phi = math.atan2(ddy, ddx) - heading
    half = math.asin(radius / dist) + 1e-9
    k_lo, k_hi = int(math.ceil((phi - half) / spacing)), int(math.floor((phi + half) / spacing))
    if k_hi - k_lo >= nb:
        return 0, nb - 1
    return k_lo, k_hi


@numba.njit(cache=True)
def scan_rect(cx, cy, heading, r, max_range, cos_b, sin_b, out):
    """Lower ``out`` (per-beam ranges) where the beams meet rectangle ``r``, testing only the
    beams inside the angular span of its bounding circle."""
    nb = out.shape[0]
    k_lo, k_hi = beam_span(cx, cy, heading, r[0], r[1], r[6], max_range, nb)
    for kk in range(k_lo, k_hi + 1):
        k = kk % nb
        t = ray_rect(cx, cy, cos_b[k], sin_b[k], r)
        if t < out[k]:
            out[k] = t


# ---------------------------------------------------------------------------- convex polygons
# A polygon obstacle is a convex part, ``part`` (K + 1, 4) of a scene's padded ``polys``: row 0
# its bounding disc and size (centre x, centre y, radius, vertex count n), rows 1..n its vertices
# counter-clockwise with the outward unit normal of the edge to the next (x, y, normal x, normal y).
# Boxes keep their own rectangle formulas above (the common case, and the fastest); these are
# the general ones.
@numba.njit(cache=True)
def rect_poly_overlap(a, part):
    """Separating-axis test of rectangle ``a`` and the convex polygon ``part`` over the
    rectangle's two axes and the polygon's edge normals (touching is not overlapping)."""
    n = int(part[0, 3])
    for ux, uy, h in ((a[2], a[3], a[4]), (-a[3], a[2], a[5])):
        centre = a[0] * ux + a[1] * uy
        p_min, p_max = np.inf, -np.inf
        for k in range(1, n + 1):
            d = part[k, 0] * ux + part[k, 1] * uy
            p_min, p_max = min(p_min, d), max(p_max, d)
        if p_min >= centre + h or p_max <= centre - h:
            return False
    for k in range(1, n + 1):
        nx, ny = part[k, 2], part[k, 3]
        edge = part[k, 0] * nx + part[k, 1] * ny  # the polygon lies at or below this along the normal
        ra = a[4] * abs(a[2] * nx + a[3] * ny) + a[5] * abs(-a[3] * nx + a[2] * ny)
        if a[0] * nx + a[1] * ny - ra >= edge:
            return False
    return True


@numba.njit(cache=True)
def ray_poly(ox, oy, dx, dy, part):
    """Distance along the unit ray (o, d) to the convex polygon ``part``, inf if missed; 0 from
    inside (the ray clipped by each edge's half-plane in turn)."""
    t_in, t_out = -np.inf, np.inf
    for k in range(1, int(part[0, 3]) + 1):
        nx, ny = part[k, 2], part[k, 3]
        room = nx * (part[k, 0] - ox) + ny * (part[k, 1] - oy)  # >= 0: the origin is on the inner side
        rate = nx * dx + ny * dy
        if abs(rate) < 1e-15:
            if room < 0.0:
                return np.inf
        elif rate > 0.0:
            t_out = min(t_out, room / rate)
        else:
            t_in = max(t_in, room / rate)
    if t_out < t_in or t_out < 0.0:
        return np.inf
    return max(t_in, 0.0)


@numba.njit(cache=True)
def scan_poly(cx, cy, heading, part, max_range, cos_b, sin_b, out):
    """Lower ``out`` (per-beam ranges) where the beams meet the convex polygon ``part``, testing
    only the beams inside the angular span of its bounding disc (``scan_rect``'s rule)."""
    nb = out.shape[0]
    k_lo, k_hi = beam_span(cx, cy, heading, part[0, 0], part[0, 1], part[0, 2], max_range, nb)
    for kk in range(k_lo, k_hi + 1):
        k = kk % nb
        t = ray_poly(cx, cy, cos_b[k], sin_b[k], part)
        if t < out[k]:
            out[k] = t


@numba.njit(cache=True)
def point_poly_distance(x, y, part):
    """Distance from (x, y) to the convex polygon ``part``; 0 inside or on it."""
    n = int(part[0, 3])
    inside = True
    for k in range(1, n + 1):
        if part[k, 2] * (x - part[k, 0]) + part[k, 3] * (y - part[k, 1]) > 0.0:
            inside = False
            break
    if inside:
        return 0.0
    best = np.inf
    for k in range(1, n + 1):
        j = k + 1 if k < n else 1
        ex, ey = part[j, 0] - part[k, 0], part[j, 1] - part[k, 1]
        f = ((x - part[k, 0]) * ex + (y - part[k, 1]) * ey) / (ex * ex + ey * ey)
        f = min(max(f, 0.0), 1.0)
        best = min(best, math.hypot(x - part[k, 0] - f * ex, y - part[k, 1] - f * ey))
    return best


# ---------------------------------------------------------------------------- scenes
CELL = 10.0  # m: the broad phase's grid cell


class PackedScene(NamedTuple):
    """Static boxes and convex polygon parts of one or more maps, sorted into a grid per map.

    A box belongs to the cell of its centre, and each map's boxes are sorted by cell, row
    after row, so the boxes of cells ix0..ix1 of one row are the contiguous slice
    ``rects[cell_start[0, first + iy * nx + ix0]:cell_start[0, first + iy * nx + ix1 + 1]]``.
    A query of radius r around a point visits the cells within r + ``reach[s, 0]`` (map s's
    largest box radius) of it. Polygon parts are in ``polys`` with the same grid, by the centres
    of their discs: ``cell_start[1]`` and ``reach[s, 1]``.

    Every array here is passed to every kernel that takes a scene, and each costs a little on
    every call, so the polygons live in one padded array, not a ragged set.
    """

    rects: np.ndarray       # (n, RECT)
    cell_start: np.ndarray  # (2, cells + 1) int64: boxes, polygon parts
    grids: np.ndarray       # (maps, 3) int64: first cell, nx, ny
    sizes: np.ndarray       # (maps, 2) width, height in m
    reach: np.ndarray       # (maps, 2) largest box radius, largest polygon part radius in m
    cell: float
    border: bool            # the map's edge is a wall
    polys: np.ndarray       # (parts, K + 1, 4) convex parts, padded to the most vertices K (see rect_poly_overlap)


def pack_scenes(boxes: Sequence[np.ndarray], sizes: Sequence[Sequence[float]], border: bool,
                cell: float = CELL, polygons: Sequence[Sequence[np.ndarray]] | None = None) -> PackedScene:
    """Pack each map's ``(n, 5)`` boxes (x, y, theta, length, width) with its (width, height)
    and, optionally, its polygon obstacles as convex parts ((k, 2) vertices each, in order:
    ``Scene.convex_parts()``)."""
    polygons = [()] * len(sizes) if polygons is None else list(polygons)
    if len(polygons) != len(sizes):
        raise ValueError(f"pack_scenes: {len(polygons)} polygon lists for {len(sizes)} maps")
    all_rects, all_parts, grids, reach = [], [], [], []
    starts = [[np.zeros(1, dtype=np.int64)], [np.zeros(1, dtype=np.int64)]]
    first, offset, part_offset = 0, 0, 0
    for b, (width, height), parts in zip(boxes, sizes, polygons):
        r = rects(b)
        parts = [_part_rows(p) for p in parts]
        nx, ny = max(int(math.ceil(width / cell)), 1), max(int(math.ceil(height / cell)), 1)
        order, counts = _grid_order(r[:, 0], r[:, 1], nx, ny, cell)
        all_rects.append(r[order])
        starts[0].append(offset + np.cumsum(counts))
        discs = np.array([p[0, :3] for p in parts]).reshape(-1, 3)
        order, counts = _grid_order(discs[:, 0], discs[:, 1], nx, ny, cell)
        all_parts.extend(parts[i] for i in order)
        starts[1].append(part_offset + np.cumsum(counts))
        grids.append((first, nx, ny))
        reach.append((float(r[:, 6].max()) if len(r) else 0.0, float(discs[:, 2].max()) if len(discs) else 0.0))
        first, offset, part_offset = first + nx * ny, offset + len(r), part_offset + len(parts)
    most = max((len(p) for p in all_parts), default=1)
    polys = np.zeros((len(all_parts), most, 4))
    for m, rows in enumerate(all_parts):
        polys[m, :len(rows)] = rows
    return PackedScene(np.ascontiguousarray(np.concatenate(all_rects)) if all_rects else np.zeros((0, RECT)),
                       np.array([np.concatenate(starts[0]), np.concatenate(starts[1])], dtype=np.int64),
                       np.array(grids, dtype=np.int64).reshape(-1, 3),
                       np.asarray(sizes, dtype=np.float64).reshape(-1, 2),
                       np.array(reach, dtype=np.float64).reshape(-1, 2), float(cell), bool(border), polys)


def _grid_order(x: np.ndarray, y: np.ndarray, nx: int, ny: int, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """The order that sorts items at (x, y) by grid cell, row after row, and the count per cell."""
    ix = np.clip(np.floor(x / cell), 0, nx - 1).astype(np.int64)
    iy = np.clip(np.floor(y / cell), 0, ny - 1).astype(np.int64)
    index = iy * nx + ix
    return np.argsort(index, kind="stable"), np.bincount(index, minlength=nx * ny)


def _part_rows(points: np.ndarray) -> np.ndarray:
    """A convex polygon's kernel rows (n + 1, 4): its disc and vertex count, then each vertex with
    the outward unit normal of its edge to the next; ValueError unless convex, counter-clockwise."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    edges = np.roll(pts, -1, axis=0) - pts
    turns = edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1)
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    if len(pts) < 3 or not np.all(np.isfinite(pts)) or np.any(turns < -1e-12) or turns.sum() <= 0 or \
            np.any(lengths == 0):
        raise ValueError(f"pack_scenes: a polygon part must be convex, counter-clockwise and of 3 points or more, "
                         f"got {np.round(pts, 4).tolist()} (use scenarios' Polygon.parts)")
    centre = pts.mean(axis=0)
    radius = float(np.hypot(*(pts - centre).T).max()) + 1e-9  # a nanometre more: the disc holds every vertex
    normals = np.column_stack([edges[:, 1], -edges[:, 0]]) / lengths[:, None]
    return np.vstack([[centre[0], centre[1], radius, len(pts)], np.column_stack([pts, normals])])


@numba.njit(cache=True)
def _cell_span(scene, s, x, y, radius, reach):
    """Grid rows iy0..iy1 and columns ix0..ix1 of map ``s`` within ``radius`` + ``reach`` of (x, y)."""
    nx, ny = scene.grids[s, 1], scene.grids[s, 2]
    r = radius + reach
    ix0 = min(max(int(math.floor((x - r) / scene.cell)), 0), nx - 1)
    ix1 = min(max(int(math.floor((x + r) / scene.cell)), 0), nx - 1)
    iy0 = min(max(int(math.floor((y - r) / scene.cell)), 0), ny - 1)
    iy1 = min(max(int(math.floor((y + r) / scene.cell)), 0), ny - 1)
    return ix0, ix1, iy0, iy1


@numba.njit(cache=True)
def hits_static(car, scene, s):
    """Whether rectangle ``car`` leaves map ``s`` (when its border is a wall) or overlaps a box
    or a polygon."""
    if scene.border and outside(car, scene.sizes[s, 0], scene.sizes[s, 1]):
        return True
    ix0, ix1, iy0, iy1 = _cell_span(scene, s, car[0], car[1], car[6], scene.reach[s, 0])
    first, nx = scene.grids[s, 0], scene.grids[s, 1]
    for iy in range(iy0, iy1 + 1):
        row = first + iy * nx
        for m in range(scene.cell_start[0, row + ix0], scene.cell_start[0, row + ix1 + 1]):
            if rects_overlap(car, scene.rects[m]):
                return True
    if scene.polys.shape[0] == 0:  # no polygons at all: the boxes-only scenes pay nothing more
        return False
    ix0, ix1, iy0, iy1 = _cell_span(scene, s, car[0], car[1], car[6], scene.reach[s, 1])
    for iy in range(iy0, iy1 + 1):
        row = first + iy * nx
        for m in range(scene.cell_start[1, row + ix0], scene.cell_start[1, row + ix1 + 1]):
            part = scene.polys[m]
            if math.hypot(part[0, 0] - car[0], part[0, 1] - car[1]) >= car[6] + part[0, 2]:
                continue
            if rect_poly_overlap(car, part):
                return True
    return False


@numba.njit(cache=True)
def hits_cars(car, poses, n, p):
    """Whether rectangle ``car`` overlaps any of the first ``n`` NPC cars at ``poses`` (n, 3)."""
    tmp = np.empty(RECT)
    for j in range(n):
        npc_rect(poses[j], p, tmp)
        if rects_overlap(car, tmp):
            return True
    return False


@numba.njit(cache=True)
def drive(state, a, omega, p, scene, s, npc_poses, n_npcs, new, wanted, car):
    """One step of the robot from ``state`` under (a, omega) ``(1,)`` arrays into ``new[0]``;
    whether its body ``car`` then hits the scene or one of the NPCs at their new ``npc_poses``."""
    step_into(state.reshape(1, 5), a, omega, p, new, wanted)
    car_rect(new[0], p, car)
    return hits_static(car, scene, s) or hits_cars(car, npc_poses, n_npcs, p)


def pose_problem(scene: PackedScene, s: int, state: np.ndarray, p: np.ndarray,
                 npc_poses: np.ndarray | None = None) -> str | None:
    """What is wrong with the robot at ``state`` on map ``s`` (outside it, in a box, on a car
    at ``npc_poses``), or None."""
    car = np.empty(RECT)
    car_rect(np.asarray(state, dtype=np.float64), p, car)
    w, h = scene.sizes[s]
    if outside(car, w, h):
        return f"outside the map [0, {w:g}] x [0, {h:g}]"
    if hits_static(car, scene, s):
        return "inside an obstacle"
    if npc_poses is not None and hits_cars(car, np.asarray(npc_poses, dtype=np.float64).reshape(-1, 3),
                                           len(npc_poses), p):
        return "on a moving car at t = 0"
    return None


# ---------------------------------------------------------------------------- lidar
@numba.njit(cache=True)
def static_ranges(cx, cy, heading, scene, s, max_range, cos_b, sin_b, out):
    """Per-beam ranges from (cx, cy) to the border (if a wall), the boxes and the polygons of
    map ``s``, capped at ``max_range``, into ``out``."""
    nb = out.shape[0]
    for k in range(nb):
        out[k] = max_range
    if scene.border:
        width, height = scene.sizes[s, 0], scene.sizes[s, 1]
        for k in range(nb):
            t = np.inf
            if cos_b[k] > 0.0:
                t = (width - cx) / cos_b[k]
            elif cos_b[k] < 0.0:
                t = -cx / cos_b[k]
            if sin_b[k] > 0.0:
                t = min(t, (height - cy) / sin_b[k])
            elif sin_b[k] < 0.0:
                t = min(t, -cy / sin_b[k])
            out[k] = min(out[k], max(t, 0.0))
    ix0, ix1, iy0, iy1 = _cell_span(scene, s, cx, cy, max_range, scene.reach[s, 0])
    first, nx = scene.grids[s, 0], scene.grids[s, 1]
    for iy in range(iy0, iy1 + 1):
        row = first + iy * nx
        for m in range(scene.cell_start[0, row + ix0], scene.cell_start[0, row + ix1 + 1]):
            scan_rect(cx, cy, heading, scene.rects[m], max_range, cos_b, sin_b, out)
    if scene.polys.shape[0] == 0:
        return
    ix0, ix1, iy0, iy1 = _cell_span(scene, s, cx, cy, max_range, scene.reach[s, 1])
    for iy in range(iy0, iy1 + 1):
        row = first + iy * nx
        for m in range(scene.cell_start[1, row + ix0], scene.cell_start[1, row + ix1 + 1]):
            scan_poly(cx, cy, heading, scene.polys[m], max_range, cos_b, sin_b, out)


@numba.njit(cache=True)
def scan_cars(cx, cy, heading, poses, n, p, max_range, cos_b, sin_b, out):
    """Lower the ranges ``out`` where the beams meet the first ``n`` NPC cars at ``poses``."""
    tmp = np.empty(RECT)
    for j in range(n):
        npc_rect(poses[j], p, tmp)
        scan_rect(cx, cy, heading, tmp, max_range, cos_b, sin_b, out)


# ---------------------------------------------------------------------------- observation
class ObsSpec(NamedTuple):
    """The observation's layout: lidar ranges, the features, then the optional channels in
    this order: the ranges' change since the last step (``deltas``), the ranges cast against
    the NPCs' known poses ``predict`` steps ahead (the robot where it is now), and the
    ``nearest`` NPC cars within range."""

    offsets: np.ndarray   # beam angles relative to the heading
    max_range: float
    deltas: bool
    predict: np.ndarray   # int64 steps ahead, one scan each
    nearest: int


def obs_size(spec: ObsSpec) -> int:
    nb = len(spec.offsets)
    return nb + N_FEATURES + (nb if spec.deltas else 0) + nb * len(spec.predict) + CAR_FEATURES * spec.nearest


def lookahead(spec: ObsSpec) -> int:
    """How many steps past the current one the observation reads the NPCs' poses."""
    return max(int(spec.predict.max()) if len(spec.predict) else 0, 1 if spec.nearest else 0)


@numba.njit(cache=True)
def features_into(state, goal, start_heading, control, p, out):
    """The paper's features (dx, dy, dtheta, dv, dgamma, theta, v, gamma, a, omega), scaled to
    O(1): the goal offset in the car's frame, the heading relative to the episode's start, so
    that a rigid motion of the whole scene leaves them unchanged."""
    x, y, theta, v, gamma = state[0], state[1], state[2], state[3], state[4]
    c, s = math.cos(theta), math.sin(theta)
    dx, dy = goal[0] - x, goal[1] - y
    out[0] = (c * dx + s * dy) / POSITION_SCALE
    out[1] = (-s * dx + c * dy) / POSITION_SCALE
    out[2] = wrap(goal[2] - theta) / math.pi
    out[3] = (goal[3] - v) / p[V_MAX]
    out[4] = (goal[4] - gamma) / p[GAMMA_MAX]
    out[5] = wrap(theta - start_heading) / math.pi
    out[6] = v / p[V_MAX]
    out[7] = gamma / p[GAMMA_MAX]
    out[8] = control[0] / p[A_MAX]
    out[9] = control[1] / p[OMEGA_MAX]


@numba.njit(cache=True)
def nearest_cars_into(state, table, step, n, p, k_cars, max_range, out):
    """The ``k_cars`` NPCs nearest the robot's body centre within ``max_range``, nearest first,
    each as (presence, x, y, vx, vy, cos h, sin h) in the robot's frame: position / 20 m,
    velocity relative to the robot's / v_max, heading relative to the robot's. An NPC's
    velocity is its displacement over the next step of the known ``table`` (T, n, 3)."""
    last = table.shape[0] - 1
    now = min(step, last)
    # the velocity over the step ahead (the one behind at the table's end)
    a, b = (now, now + 1) if now < last else (max(now - 1, 0), now)
    theta, v = state[2], state[3]
    c, s = math.cos(theta), math.sin(theta)
    cx, cy = state[0] + p[CENTER_OFFSET] * c, state[1] + p[CENTER_OFFSET] * s
    pose = table[now]
    dist = np.empty(n)
    for j in range(n):
        dist[j] = math.hypot(pose[j, 0] - cx, pose[j, 1] - cy)
    for m in range(out.shape[0]):
        out[m] = 0.0
    taken = np.zeros(n, dtype=np.bool_)
    for slot in range(k_cars):
        best, best_d = -1, max_range
        for j in range(n):
            if not taken[j] and dist[j] <= best_d:
                best, best_d = j, dist[j]
        if best < 0:
            break
        taken[best] = True
        dx, dy = pose[best, 0] - cx, pose[best, 1] - cy
        vx = (table[b, best, 0] - table[a, best, 0]) / p[DT] if b > a else 0.0
        vy = (table[b, best, 1] - table[a, best, 1]) / p[DT] if b > a else 0.0
        o = slot * CAR_FEATURES
        out[o] = 1.0
        out[o + 1] = (c * dx + s * dy) / POSITION_SCALE
        out[o + 2] = (-s * dx + c * dy) / POSITION_SCALE
        out[o + 3] = (c * vx + s * vy - v) / p[V_MAX]
        out[o + 4] = (-s * vx + c * vy) / p[V_MAX]
        out[o + 5] = math.cos(pose[best, 2] - theta)
        out[o + 6] = math.sin(pose[best, 2] - theta)


@numba.njit(cache=True)
def assemble_into(ranges, ahead, state, goal, start_heading, control, table, step, n_npcs, p, spec, obs, last,
                  first):
    """Fill ``obs`` (float32, ``obs_size(spec)``) from the lidar's ``ranges`` (m) now and
    ``ahead`` (len(spec.predict), beams) against the NPCs' poses ``spec.predict`` steps on, and
    the robot's state: every scaling and channel of the observation, whichever simulator cast
    the beams. ``table`` (T, >= n_npcs, 3): the NPCs' body-centre poses per step. ``last``
    holds the previous step's ranges, read and updated by the deltas channel (``first``: none yet)."""
    nb = spec.offsets.shape[0]
    for k in range(nb):
        obs[k] = ranges[k] / spec.max_range
    features_into(state, goal, start_heading, control, p, obs[nb:nb + N_FEATURES])
    o = nb + N_FEATURES
    if spec.deltas:
        for k in range(nb):
            obs[o + k] = 0.0 if first else (ranges[k] - last[k]) / DELTA_SCALE
            last[k] = ranges[k]
        o += nb
    for j in range(spec.predict.shape[0]):
        for k in range(nb):
            obs[o + k] = ahead[j, k] / spec.max_range
        o += nb
    if spec.nearest > 0:
        near = np.empty(CAR_FEATURES * spec.nearest)
        nearest_cars_into(state, table, step, n_npcs, p, spec.nearest, spec.max_range, near)
        for m in range(near.shape[0]):
            obs[o + m] = near[m]


@numba.njit(cache=True)
def observe(state, goal, start_heading, control, scene, s, table, step, n_npcs, p, spec, obs, last, first):
    """The observation of the robot at ``state`` on map ``s`` at ``step`` (see ``assemble_into``),
    its beams cast here: exact ray-rectangle tests against the border, the boxes and the NPCs
    (a step past the table's end reads its last row)."""
    nb = spec.offsets.shape[0]
    end = table.shape[0] - 1
    heading = state[2]
    cos_b, sin_b = np.empty(nb), np.empty(nb)
    for k in range(nb):
        cos_b[k], sin_b[k] = math.cos(heading + spec.offsets[k]), math.sin(heading + spec.offsets[k])
    cx = state[0] + p[CENTER_OFFSET] * math.cos(heading)
    cy = state[1] + p[CENTER_OFFSET] * math.sin(heading)
    fixed = np.empty(nb)
    static_ranges(cx, cy, heading, scene, s, spec.max_range, cos_b, sin_b, fixed)
    ranges = fixed.copy()
    scan_cars(cx, cy, heading, table[min(step, end)], n_npcs, p, spec.max_range, cos_b, sin_b, ranges)
    ahead = np.empty((spec.predict.shape[0], nb))
    for j in range(spec.predict.shape[0]):  # the static ranges reused
        ahead[j] = fixed
        scan_cars(cx, cy, heading, table[min(step + spec.predict[j], end)], n_npcs, p, spec.max_range,
                  cos_b, sin_b, ahead[j])
    assemble_into(ranges, ahead, state, goal, start_heading, control, table, step, n_npcs, p, spec, obs, last, first)


# ---------------------------------------------------------------------------- goal and reward
REWARD_TERMS = ("r_goal", "r_col", "r_field", "r_t", "r_backward", "r_vmax", "r_gammamax")


class Shaping(NamedTuple):
    """How r_field measures the distance rho to the goal (the env config's ``progress``):
    ``radius`` 0 is the Euclidean distance of the rear axle; a positive ``radius`` (the car's
    least turning radius, m) is the Reeds-Shepp path length, from ``table`` (lengths / radius
    over x, y in [0, (n - 1) * step] radii and heading in [-pi, pi]; ``polamp_env.reeds_shepp``)."""

    radius: float
    step: float
    table: np.ndarray  # float32 (n, n, headings + 1)


@numba.njit(cache=True)
def reeds_shepp_length(dx, dy, dtheta, table, step):
    """The Reeds-Shepp length, in turning radii, from the origin heading along +x to the pose
    (dx, dy, dtheta) (in radii), interpolated trilinearly in the table. The quadrant dx, dy >= 0
    holds every case (mirror symmetries, see ``polamp_env.reeds_shepp``). Beyond the grid the
    pose is pulled back along its ray to the grid's edge and the rest of the way is added as a
    straight line, which is the length's own growth far away (to within the turns' share)."""
    if dy < 0.0:
        dy, dtheta = -dy, -dtheta
    if dx < 0.0:
        dx, dtheta = -dx, -dtheta
    n = table.shape[0] - 1
    extent = n * step
    far, extra = max(dx, dy), 0.0
    if far > extent:
        shrink = extent / far
        extra = math.hypot(dx, dy) * (1.0 - shrink)
        dx, dy = dx * shrink, dy * shrink
    fx, fy = dx / step, dy / step
    ix, iy = min(int(fx), n - 1), min(int(fy), n - 1)
    tx, ty = fx - ix, fy - iy
    m = table.shape[2] - 1
    fh = (wrap(dtheta) + math.pi) / (2.0 * math.pi) * m
    ih = min(int(fh), m - 1)
    th = fh - ih
    value = 0.0
    for a in range(2):
        wa = tx if a else 1.0 - tx
        for b in range(2):
            wb = ty if b else 1.0 - ty
            for c in range(2):
                wc = th if c else 1.0 - th
                value += wa * wb * wc * table[ix + a, iy + b, ih + c]
    return value + extra


@numba.njit(cache=True)
def progress_distance(state, goal, shaping):
    """rho, the distance to the goal that r_field rewards the decrease of (see ``Shaping``)."""
    dx, dy = goal[0] - state[0], goal[1] - state[1]
    if shaping.radius <= 0.0:
        return math.hypot(dx, dy)
    c, s = math.cos(state[2]), math.sin(state[2])
    r = shaping.radius
    return r * reeds_shepp_length((c * dx + s * dy) / r, (-s * dx + c * dy) / r, goal[2] - state[2],
                                  shaping.table, shaping.step)


@numba.njit(cache=True)
def goal_reached(state, goal, tolerance):
    """Within ``tolerance`` (distance, heading, speed or < 0 for any speed) of the goal."""
    ok = (math.hypot(goal[0] - state[0], goal[1] - state[1]) <= tolerance[0]
          and abs(wrap(goal[2] - state[2])) <= tolerance[1])
    if tolerance[2] >= 0.0:
        ok = ok and abs(goal[3] - state[3]) <= tolerance[2]
    return ok


@numba.njit(cache=True)
def reward_into(win, hit, last_distance, distance, v, wanted, p, weights, terms):
    """The paper's reward terms (``REWARD_TERMS``) into ``terms``; returns their weighted sum.

    r_field = last distance - distance (``progress_distance``): the paper writes it with the
    opposite sign, but its intent is a penalty for moving away from the goal. ``wanted``: the (v, gamma) the controls
    asked for before clipping, which r_vmax and r_gammamax penalise.
    """
    terms[0] = 1.0 if win else 0.0
    terms[1] = -1.0 if hit else 0.0
    terms[2] = last_distance - distance
    terms[3] = -1.0
    terms[4] = -1.0 if v < 0.0 else 0.0
    terms[5] = -1.0 if (wanted[0] > p[V_MAX] or wanted[0] < p[V_MIN] < 0.0) else 0.0
    terms[6] = -1.0 if abs(wanted[1]) > p[GAMMA_MAX] else 0.0
    total = 0.0
    for t in range(terms.shape[0]):
        total += weights[t] * terms[t]
    return total
