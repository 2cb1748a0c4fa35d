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

import numpy as np

from planners.problem import Problem, arc_free
from scenarios.kinematics import wrap_angle
from scenarios.tolerance import PLAN_TOLERANCE


def forward_path_exists(problem: Problem, step: float = 1.0, cell: float = 0.5, headings: int = 72,
                        radius_margin: float = 1.0, max_expansions: int = 400_000,
                        tolerance: tuple[float, float] = PLAN_TOLERANCE.pair) -> tuple[bool, int]:
    """(found, expansions): whether a forward-only path of arcs reaches the goal's tolerance."""
    goal, packed, params = problem.goal, problem.packed, problem.params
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
            if not arc_free(x, y, th, kappa, step, packed, params, out):
                continue
            nx, ny, nth = float(out[0]), float(out[1]), float(out[2])
            if (math.hypot(nx - goal[0], ny - goal[1]) <= tolerance[0]
                    and abs(wrap_angle(nth - goal[2])) <= tolerance[1]):
                return True, expansions
            k = key(nx, ny, nth)
            if k in seen:
                continue
            seen.add(k)
            heapq.heappush(frontier, (g + step + math.hypot(nx - goal[0], ny - goal[1]), g + step, (nx, ny, nth)))
    return False, expansions
