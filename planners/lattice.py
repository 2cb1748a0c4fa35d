"""Is a task possible at all for a forward-only car? A geometric hybrid-A* check.

The learned planners can only be as good as the tasks allow. This search ignores time, speed
and the policy: it drives exact circle arcs (curvature -1/R, 0 or +1/R, R the least turning
radius) of ``step`` metres, checks the car's rectangle every quarter metre against the boxes
and the border (the batched env's own kernels), and keeps the first arrival per cell of
``cell`` metres and ``2 pi / headings`` radians. A path it finds is a real forward path; a
task it cannot solve within ``max_expansions`` is very likely impossible without reversing
(the grid may prune a path that squeezes through, so this is evidence, not proof).
"""

from __future__ import annotations

import heapq
import math

import numba
import numpy as np

from polamp_env.batched import RECT, _car_rect, _collides
from planners.problem import Problem


@numba.njit(cache=True)
def _arc_free(x, y, th, kappa, length, static, lo, hi, geometry, width, height, out):
    """Drive ``length`` m at curvature ``kappa`` from (x, y, th); False if the car hits anything."""
    n = max(int(math.ceil(length / 0.25)), 1)
    car = np.empty(RECT)
    state = np.zeros(5)
    empty = np.zeros((0, 3))
    for k in range(1, n + 1):
        s = length * k / n
        if abs(kappa) < 1e-12:
            nx, ny, nth = x + s * math.cos(th), y + s * math.sin(th), th
        else:
            nth = th + kappa * s
            nx = x + (math.sin(nth) - math.sin(th)) / kappa
            ny = y - (math.cos(nth) - math.cos(th)) / kappa
        state[0], state[1], state[2] = nx, ny, nth
        _car_rect(state, geometry[0], geometry[1], geometry[2], car)
        if _collides(car, static, lo, hi, empty, 0, geometry[1], geometry[2], width, height, True, False):
            return False
        out[0], out[1], out[2] = nx, ny, nth
    return True


def forward_path_exists(problem: Problem, step: float = 1.0, cell: float = 0.5, headings: int = 72,
                        radius_margin: float = 1.0, max_expansions: int = 400_000,
                        tolerance: tuple[float, float] = (0.5, math.pi / 18)) -> tuple[bool, int]:
    """(found, expansions): whether a forward-only path of arcs reaches the goal's tolerance."""
    env, goal = problem.env, problem.goal
    static, lo, hi = env._static, env._box_lo[0], env._box_hi[0]
    width, height = env._sizes[0]
    radius = problem.car.wheelbase / math.tan(problem.limits.gamma_max) * radius_margin
    kappas = (-1.0 / radius, 0.0, 1.0 / radius)
    out = np.zeros(3)

    def key(x, y, th):
        return int(x // cell), int(y // cell), int(((th % (2 * math.pi)) / (2 * math.pi)) * headings) % headings

    start = (float(problem.start[0]), float(problem.start[1]), float(problem.start[2]))
    seen = {key(*start)}
    frontier = [(math.hypot(start[0] - goal[0], start[1] - goal[1]), 0.0, start)]
    expansions = 0
    while frontier and expansions < max_expansions:
        _, g, (x, y, th) = heapq.heappop(frontier)
        expansions += 1
        for kappa in kappas:
            if not _arc_free(x, y, th, kappa, step, static, lo, hi, env._geometry, width, height, out):
                continue
            nx, ny, nth = float(out[0]), float(out[1]), float(out[2])
            if (math.hypot(nx - goal[0], ny - goal[1]) <= tolerance[0]
                    and abs((nth - goal[2] + math.pi) % (2 * math.pi) - math.pi) <= tolerance[1]):
                return True, expansions
            k = key(nx, ny, nth)
            if k in seen:
                continue
            seen.add(k)
            heapq.heappush(frontier, (g + step + math.hypot(nx - goal[0], ny - goal[1]), g + step, (nx, ny, nth)))
    return False, expansions
