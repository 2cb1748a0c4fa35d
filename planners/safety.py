"""A safety filter for RL-Steer: the policy proposes, the cars' known futures decide.

The moving cars drive scripts known in advance, so where each one will be is exact. Before a
policy step is applied, the filter asks whether the car could take that step and then brake to
a standstill and stand there, touching neither a box nor a car, for ``horizon`` steps. If not, it
takes the safe action nearest to the policy's among a small set (brake, keep the speed, full
throttle either way, each with the policy's steering, straight, or full lock either way); where
none is safe it brakes with the policy's steering. The policy stays the primitive: a safe action
passes unchanged, so with no car near the filter changes nothing.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from planners import controllers
from polamp_env import core

DEFAULT_HORIZON = 2.0  # s: at 4 m/s and 5 m/s^2 a stop takes 0.8 s; the rest watches the cars come


@numba.njit(cache=True)
def near_cars(state, npc_centers, now, n_npcs, reach, near) -> int:
    """The cars within ``reach`` of the robot at step ``now`` into ``near``; how many."""
    m = 0
    poses = npc_centers[min(now, npc_centers.shape[0] - 1)]
    for j in range(n_npcs):
        if math.hypot(poses[j, 0] - state[0], poses[j, 1] - state[1]) < reach:
            near[m] = j
            m += 1
    return m


@numba.njit(cache=True)
def workspace(n_npcs):
    """The filter's scratch arrays, made once per batch: near-car indices, a state row, a step's
    output and wanted (v, gamma), the two rectangles, a control pair and its (1,) halves."""
    return (np.empty(max(n_npcs, 1), dtype=np.int64), np.empty((1, 5)), np.empty((1, 5)), np.empty((1, 2)),
            np.empty(core.RECT), np.empty(core.RECT), np.empty(2), np.empty(1), np.empty(1))


@numba.njit(cache=True)
def stays_clear(state, a, omega, now, horizon, p, scene, npc_centers, m, ws) -> bool:
    """Whether one step under (a, omega) from ``state`` at step ``now``, then braking and standing
    (``controllers.brake``), keeps the robot off the boxes, the border and the ``m`` cars in
    ``near`` for ``horizon`` steps."""
    near, work, new, wanted, car, other, u, control_a, control_w = ws
    last = npc_centers.shape[0] - 1
    work[0, :] = state
    for k in range(horizon):
        t = now + k + 1
        if t > last:  # beyond the cars' known future: nothing more to check
            return True
        if k == 0:
            control_a[0], control_w[0] = a, omega
        else:
            controllers.brake(work[0], p, u)
            control_a[0], control_w[0] = u[0], u[1]
        core.step_into(work, control_a, control_w, p, new, wanted)
        core.car_rect(new[0], p, car)
        if core.hits_static(car, scene, 0):
            return False
        poses = npc_centers[t]
        for i in range(m):
            core.npc_rect(poses[near[i]], p, other)
            if core.rects_overlap(car, other):
                return False
        work[0, :] = new[0]
    return True


@numba.njit(cache=True)
def filter_control(state, control, now, horizon, p, scene, npc_centers, n_npcs, ws) -> bool:
    """Replace ``control`` (a, omega) in place by the nearest safe action where it is unsafe;
    whether it was replaced. ``horizon`` is in steps; ``ws``: ``workspace(n_npcs)``."""
    if n_npcs == 0 or horizon <= 0:
        return False
    speed = max(abs(p[core.V_MIN]), p[core.V_MAX])
    # a car farther than both can drive in the horizon, plus both bodies' radii, cannot be met
    reach = 2.0 * speed * horizon * p[core.DT] + 2.0 * math.hypot(p[core.HALF_LENGTH], p[core.HALF_WIDTH]) \
        + abs(p[core.CENTER_OFFSET])
    m = near_cars(state, npc_centers, now, n_npcs, reach, ws[0])
    if m == 0:
        return False
    a0, w0 = control[0], control[1]
    if stays_clear(state, a0, w0, now, horizon, p, scene, npc_centers, m, ws):
        return False
    u = ws[6]
    controllers.brake(state, p, u)
    stop = u[0]
    a_max, w_max = p[core.A_MAX], p[core.OMEGA_MAX]
    best_a, best_w, best = stop, w0, math.inf
    for a in (stop, 0.0, a_max, -a_max):
        for w in (w0, 0.0, w_max, -w_max):
            gap = ((a - a0) / a_max) ** 2 + ((w - w0) / w_max) ** 2
            if gap < best and stays_clear(state, a, w, now, horizon, p, scene, npc_centers, m, ws):
                best_a, best_w, best = a, w, gap
    control[0], control[1] = best_a, best_w
    return True


def horizon_steps(seconds: float, dt: float) -> int:
    """The filter's horizon in steps; 0 turns it off."""
    if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and seconds >= 0):
        raise ValueError(f"safety_horizon must be a number of seconds >= 0 (0: no filter), got {seconds!r}")
    return int(round(seconds / dt))
