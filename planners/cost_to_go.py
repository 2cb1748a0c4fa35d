"""The cost-to-go over a static map: how far (m) a forward-driving car is from a goal pose.

Two backward Dijkstras from the goal, made once per query: ``heading_field``, over (x, y,
heading) cells of forward arcs at up to the least turning radius, knows from which side the goal
must be entered; ``distance_field``, the body centre's grid distance around the boxes, is a
relaxation (a pose it cannot lead to the goal cannot reach it at all). ``CostToGo`` joins them
into one number per state, the heuristic of both lattice planners (A*-CMP and POLAMP-A*).
"""

from __future__ import annotations

import heapq
import math

import numba
import numpy as np

from planners.problem import Problem
from polamp_env import core

HOLE = 10.0  # m added to the map distance where the turning-aware cost-to-go has no value


@numba.njit(cache=True)
def distance_field(packed, width, height, half_width, cell, source_x, source_y):
    """Grid distance (m, 8-connected) from the cell of (source_x, source_y) to every cell whose
    centre could be the car's body centre: one at least ``half_width`` minus half a cell
    diagonal from every box, every polygon part and (when it is a wall) the border. A
    relaxation: every pose the car can take lies in a free cell, so no real passage is cut."""
    nx, ny = int(math.ceil(width / cell)), int(math.ceil(height / cell))
    clear = half_width - cell * math.sqrt(2.0) / 2.0
    free = np.ones((nx, ny), dtype=np.bool_)
    rects = packed.rects
    for i in range(nx):
        x = (i + 0.5) * cell
        for j in range(ny):
            y = (j + 0.5) * cell
            if packed.border and min(min(x, width - x), min(y, height - y)) < clear:
                free[i, j] = False
                continue
            for m in range(rects.shape[0]):
                r = rects[m]
                if math.hypot(x - r[0], y - r[1]) >= r[6] + clear:
                    continue
                lx = abs(r[2] * (x - r[0]) + r[3] * (y - r[1])) - r[4]
                ly = abs(-r[3] * (x - r[0]) + r[2] * (y - r[1])) - r[5]
                if math.hypot(max(lx, 0.0), max(ly, 0.0)) < clear:
                    free[i, j] = False
                    break
            for m in range(packed.polys.shape[0]):
                if not free[i, j]:
                    break
                part = packed.polys[m]
                if math.hypot(x - part[0, 0], y - part[0, 1]) >= part[0, 2] + clear:
                    continue
                if core.point_poly_distance(x, y, part) < clear:
                    free[i, j] = False
    dist = np.full((nx, ny), np.inf)
    sx = min(max(int(math.floor(source_x / cell)), 0), nx - 1)
    sy = min(max(int(math.floor(source_y / cell)), 0), ny - 1)
    dist[sx, sy] = 0.0
    heap = [(0.0, sx, sy)]
    diag = cell * math.sqrt(2.0)
    while len(heap):
        d, i, j = heapq.heappop(heap)
        if d > dist[i, j]:
            continue
        for di in range(-1, 2):
            for dj in range(-1, 2):
                if di == 0 and dj == 0:
                    continue
                a, b = i + di, j + dj
                if a < 0 or b < 0 or a >= nx or b >= ny or not free[a, b]:
                    continue
                nd = d + (diag if di != 0 and dj != 0 else cell)
                if nd < dist[a, b]:
                    dist[a, b] = nd
                    heapq.heappush(heap, (nd, a, b))
    return dist


@numba.njit(cache=True)
def heading_field(packed, p, width, height, goal, cell, n_heading, radius, step):
    """Cost-to-go (m) to ``goal`` over rear-axle cells (x, y of ``cell`` m, heading of
    2 pi / ``n_heading``): a backward Dijkstra of forward arcs ``step`` m long at curvatures
    0, +-1 / (2 radius), +-1 / radius, the car's body checked at each arc's middle and end
    against the boxes and the border; each cell keeps its cheapest arrival's exact pose (inf:
    never reached). Forward-only and turning-radius aware: it knows from which side the goal
    must be entered, which a distance on the map does not."""
    nx, ny = int(math.ceil(width / cell)), int(math.ceil(height / cell))
    cost = np.full((nx, ny, n_heading), np.inf)
    poses = np.zeros((nx, ny, n_heading, 3))
    kappas = np.array([0.0, 0.5 / radius, -0.5 / radius, 1.0 / radius, -1.0 / radius])
    car = np.empty(core.RECT)
    pose = np.zeros(5)
    two_pi = 2.0 * math.pi

    def index(x, y, th):
        return (int(math.floor(x / cell)), int(math.floor(y / cell)),
                int(math.floor((th % two_pi) / two_pi * n_heading)) % n_heading)

    i, j, k = index(goal[0], goal[1], goal[2])
    if not (0 <= i < nx and 0 <= j < ny):
        return cost
    cost[i, j, k] = 0.0
    poses[i, j, k, 0], poses[i, j, k, 1], poses[i, j, k, 2] = goal[0], goal[1], goal[2]
    heap = [(0.0, i, j, k)]
    while len(heap):
        d, i, j, k = heapq.heappop(heap)
        if d > cost[i, j, k]:
            continue
        x, y, th = poses[i, j, k, 0], poses[i, j, k, 1], poses[i, j, k, 2]
        for kappa in kappas:
            ok = True
            nx_, ny_, nth = x, y, th
            for frac in (0.5, 1.0):  # drive the arc backwards: where it would have come from
                px, py, pth = core.arc_pose(x, y, th, kappa, -step * frac)
                pose[0], pose[1], pose[2] = px, py, pth
                core.car_rect(pose, p, car)
                if core.hits_static(car, packed, 0):
                    ok = False
                    break
                nx_, ny_, nth = px, py, pth
            if not ok:
                continue
            a, b, c = index(nx_, ny_, nth)
            if a < 0 or b < 0 or a >= nx or b >= ny:
                continue
            nd = d + step
            if nd < cost[a, b, c]:
                cost[a, b, c] = nd
                poses[a, b, c, 0], poses[a, b, c, 1], poses[a, b, c, 2] = nx_, ny_, nth
                heapq.heappush(heap, (nd, a, b, c))
    return cost


@numba.njit(cache=True)
def state_metres(s, field, field_cell, turns, turns_cell, p):
    """One state's cost-to-go (m; inf where the goal cannot be reached): the cost of ``turns``
    (the least over the 3 x 3 cells around the state, at its heading) when known and not below
    the map distance ``field``, else the map distance plus ``HOLE`` m; the map distance alone
    where ``turns`` has no headings (a car that may reverse)."""
    nx, ny = field.shape[0], field.shape[1]
    tx, ty, tk = turns.shape[0], turns.shape[1], turns.shape[2]
    two_pi = 2.0 * math.pi
    cx = s[0] + p[core.CENTER_OFFSET] * math.cos(s[2])
    cy = s[1] + p[core.CENTER_OFFSET] * math.sin(s[2])
    fx, fy = int(math.floor(cx / field_cell)), int(math.floor(cy / field_cell))
    flat = field[fx, fy] if 0 <= fx < nx and 0 <= fy < ny else np.inf
    if not math.isfinite(flat) or tk == 0:
        return flat
    a, b = int(math.floor(s[0] / turns_cell)), int(math.floor(s[1] / turns_cell))
    k = int(math.floor((s[2] % two_pi) / two_pi * tk)) % tk
    turn = np.inf
    for da in range(-1, 2):
        for db in range(-1, 2):
            if 0 <= a + da < tx and 0 <= b + db < ty:
                turn = min(turn, turns[a + da, b + db, k])
    return max(turn, flat) if math.isfinite(turn) else flat + HOLE


@numba.njit(cache=True)
def _metres(states, field, field_cell, turns, turns_cell, p, out):
    for i in range(states.shape[0]):
        out[i] = state_metres(states[i], field, field_cell, turns, turns_cell, p)


class CostToGo:
    """The cost-to-go (m) to ``goal`` on ``problem``'s static map, for the car's rear-axle
    states: the turning-aware field on ``cell`` m by 2 pi / ``headings`` cells, the map distance
    on half that cell. ``turning=False`` leaves out the turning-aware field, whose arcs drive
    forwards only (for a car that may reverse, which can enter the goal from either side)."""

    def __init__(self, problem: Problem, goal: np.ndarray, cell: float = 1.0, headings: int = 24,
                 turning: bool = True) -> None:
        p, w, h = problem.params, *problem.size
        goal = np.asarray(goal, dtype=np.float64)
        centre = goal[:2] + p[core.CENTER_OFFSET] * np.array([math.cos(goal[2]), math.sin(goal[2])])
        self.params, self.cell, self.field_cell = p, float(cell), float(cell) / 2
        self.field = distance_field(problem.packed, float(w), float(h), float(p[core.HALF_WIDTH]),
                                    self.field_cell, float(centre[0]), float(centre[1]))
        radius = problem.car.wheelbase / math.tan(problem.limits.gamma_max)
        self.turns = (heading_field(problem.packed, p, float(w), float(h), goal, self.cell, int(headings), radius,
                                    1.5 * self.cell) if turning else np.zeros((0, 0, 0)))

    def metres(self, states: np.ndarray) -> np.ndarray:
        """Each state's (rows of x, y, heading, ...) cost-to-go in metres; inf: cannot reach the goal."""
        states = np.ascontiguousarray(np.atleast_2d(states), dtype=np.float64)
        out = np.empty(len(states))
        _metres(states, self.field, self.field_cell, self.turns, self.cell, self.params, out)
        return out
