"""The classical local controllers of the paper's baselines, as numba kernels the steer's one
rollout loop calls each step (``planners.steer``): each one turns a state and a target into
the car's admissible controls (a, omega), and the loop then drives, checks and stops exactly
as it does for the learned policy.

- ``exp_stab``: the exponential-stabilisation law of A. Astolfi, "Exponential stabilization of
  a wheeled mobile robot via discontinuous control" (J. Dyn. Sys., Meas., Control, 1999), in
  the polar errors (rho, alpha, beta) to the target: v = k_rho rho, turn rate k_alpha alpha +
  k_beta beta, taken to a steering angle by the bicycle model. It ignores every obstacle.
- ``dwa``: the Dynamic Window Approach of D. Fox, W. Burgard and S. Thrun, "The dynamic window
  approach to collision avoidance" (IEEE Robotics & Automation Magazine, 1997): the controls
  reachable in one step are sampled, each driven a short horizon against the boxes and the
  moving cars' known future poses, scored on heading to the target, clearance and speed, and
  the best one's first step is applied. It ignores the target's orientation.
- ``brake``: stop as hard as allowed, steering held (a planner's stop-and-stand).

Every desired motion reaches the car through ``admissible``: the car's acceleration, steering
and steering-rate bounds, and the speed kept within [v_min, v_max] (so the controls need no
clipping when driven: a plan's rows are its controls' own rollout).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from polamp_env import core

# the controllers, by the integer the rollout loop dispatches on
POLICY, HOLD, EXP_STAB, DWA = 0, 1, 2, 3

# the DWA parameter array: these fields, then the accelerations (m/s^2) to sample
(DWA_STEPS, DWA_MARGIN, DWA_W_HEADING, DWA_W_CLEARANCE, DWA_W_SPEED, DWA_W_PROGRESS, DWA_NPC_SPEED,
 DWA_N_STEERING, DWA_N_ACCEL) = range(9)
DWA_FIELDS = 9


@numba.njit(cache=True)
def admissible(state, accel, gamma, p, u):
    """The controls (a, omega) into ``u``: acceleration ``accel`` within +-a_max and within
    what keeps v in [v_min, v_max] after the step, and the steering turned towards ``gamma``
    (clipped to +-gamma_max) at most at the rate limit omega_max."""
    dt = p[core.DT]
    v, g = state[3], state[4]
    target = min(max(gamma, -p[core.GAMMA_MAX]), p[core.GAMMA_MAX])
    u[1] = min(max((target - g) / dt, -p[core.OMEGA_MAX]), p[core.OMEGA_MAX])
    a = min(max(accel, -p[core.A_MAX]), p[core.A_MAX])
    u[0] = min(max(a, (p[core.V_MIN] - v) / dt), (p[core.V_MAX] - v) / dt)


@numba.njit(cache=True)
def cars_near(poses, x, y, radius, out):
    """How many of the NPC ``poses`` (n, 3) have their centre within ``radius`` of (x, y); their
    indices fill ``out`` from the start (a broad phase: only these can reach the car)."""
    m = 0
    for j in range(poses.shape[0]):
        if (poses[j, 0] - x) ** 2 + (poses[j, 1] - y) ** 2 < radius * radius:
            out[m] = j
            m += 1
    return m


@numba.njit(cache=True)
def brake(state, p, u):
    """Brake towards zero speed (forwards or backwards) without overshooting, steering held."""
    a_max, dt = p[core.A_MAX], p[core.DT]
    u[0] = -min(a_max, state[3] / dt) if state[3] >= 0.0 else min(a_max, -state[3] / dt)
    u[1] = 0.0


@numba.njit(cache=True)
def polar_errors(state, target):
    """Astolfi's polar coordinates of ``target`` seen from ``state``: the distance rho, the
    bearing alpha of the target in the car's frame, and beta, the target's heading less the
    direction from the car to it (all three zero at the target, on its heading)."""
    dx, dy = target[0] - state[0], target[1] - state[1]
    direction = math.atan2(dy, dx)
    return math.hypot(dx, dy), core.wrap(direction - state[2]), core.wrap(target[2] - direction)


@numba.njit(cache=True)
def exp_stab(state, target, gains, p, u):
    """Astolfi's law towards ``target`` (gains k_rho, k_alpha, k_beta: locally exponentially
    stable for k_rho > 0, k_beta < 0, k_alpha > k_rho): the wanted speed v = k_rho rho (at most
    v_max) and turn rate k_alpha alpha + k_beta beta give the steering atan(L turn / v); both
    reach the car through ``admissible``. Forwards only: a target behind is driven round to."""
    rho, alpha, beta = polar_errors(state, target)
    v = min(gains[0] * rho, p[core.V_MAX])
    turn = gains[1] * alpha + gains[2] * beta
    gamma = math.atan(p[core.WHEELBASE] * turn / v) if v > 0.0 else math.copysign(p[core.GAMMA_MAX], turn)
    admissible(state, (v - state[3]) / p[core.DT], gamma, p, u)


@numba.njit(cache=True)
def dwa(state, target, tolerance, step, packed, table, p, params, u):
    """One DWA decision at ``state`` at ``step`` of the NPC clock ``table`` (T, n, 3), into ``u``.

    The window: each sampled acceleration with each of ``n_steering`` steering angles over
    [-gamma_max, gamma_max], driven through ``admissible`` (so their first steps are the controls
    reachable in one step) for ``steps`` steps, checked after every step against the boxes, the
    border and every moving car at its pose of that step. A candidate that hits something within
    the horizon is inadmissible, even after it came within ``tolerance`` of the target (the car
    would arrive where it cannot stay safe; among inadmissible ones those that arrive first win,
    then the one that hits last: a braking one, as a rule). Of the admissible ones, one that
    comes within ``tolerance`` of the target wins (the earliest, then the clearest); the others score
    w_heading (1 - |bearing of the target from the end pose| / pi) + w_clearance (the share of
    the horizon with the car's body widened by ``margin`` still free) + w_speed (end speed over
    v_max) + w_progress (the distance gained towards the target over v_max times the horizon).
    """
    n_steps, margin = int(params[DWA_STEPS]), params[DWA_MARGIN]
    n_g, n_a = int(params[DWA_N_STEERING]), int(params[DWA_N_ACCEL])
    dt, v_top = p[core.DT], max(p[core.V_MAX], -p[core.V_MIN])
    wide = p.copy()
    wide[core.HALF_LENGTH] += margin
    wide[core.HALF_WIDTH] += margin
    # the cars that can come near over the horizon, at their poses of each of its steps
    car = np.empty(core.RECT)
    core.car_rect(state, p, car)
    last = table.shape[0] - 1
    around = 2.0 * car[6] + margin + (v_top + params[DWA_NPC_SPEED]) * dt * n_steps
    nearby = np.empty(table.shape[1], dtype=np.int64)
    m = cars_near(table[min(step, last)], car[0], car[1], around, nearby)
    near = np.empty((n_steps + 1, m, 3))
    for k in range(n_steps + 1):
        row = table[min(step + k, last)]
        for jj in range(m):
            near[k, jj] = row[nearby[jj]]
    d0 = math.hypot(target[0] - state[0], target[1] - state[1])
    cur, new, wanted = np.empty((1, 5)), np.empty((1, 5)), np.empty((1, 2))
    c, first = np.empty(2), np.empty(2)
    best = -math.inf
    brake(state, p, u)  # if nothing is sampled
    for ia in range(n_a):
        for ig in range(n_g):
            gamma = p[core.GAMMA_MAX] * (2.0 * ig / (n_g - 1) - 1.0) if n_g > 1 else 0.0
            cur[0] = state
            clear, hit, reached = n_steps, -1, -1
            for k in range(1, n_steps + 1):
                admissible(cur[0], params[DWA_FIELDS + ia], gamma, p, c)
                if k == 1:
                    first[0], first[1] = c[0], c[1]
                core.step_into(cur, c[:1], c[1:], p, new, wanted)
                cur[0] = new[0]
                if clear == n_steps:
                    core.car_rect(cur[0], wide, car)  # the widened body is free: so is the body
                    if core.hits_static(car, packed, 0) or core.hits_cars(car, near[k], m, p):
                        clear = k - 1
                if clear < n_steps:
                    core.car_rect(cur[0], p, car)
                    if core.hits_static(car, packed, 0) or core.hits_cars(car, near[k], m, p):
                        hit = k
                        break
                if reached < 0 and core.goal_reached(cur[0], target, tolerance):
                    reached = k  # and on to the horizon: arriving where no window is safe is a trap
            if hit >= 0:
                score = (-5.0 + (n_steps - reached) / n_steps) if reached >= 0 else -10.0 + hit / n_steps
            elif reached >= 0:
                score = 10.0 + (n_steps - reached) / n_steps + clear / n_steps
            else:
                end = cur[0]
                dx, dy = target[0] - end[0], target[1] - end[1]
                heading = 1.0 - abs(core.wrap(math.atan2(dy, dx) - end[2])) / math.pi
                progress = (d0 - math.hypot(dx, dy)) / (v_top * dt * n_steps)
                score = (params[DWA_W_HEADING] * heading + params[DWA_W_CLEARANCE] * clear / n_steps
                         + params[DWA_W_SPEED] * end[3] / v_top + params[DWA_W_PROGRESS] * progress)
            if score > best:
                best = score
                u[0], u[1] = first[0], first[1]


@numba.njit(cache=True)
def control(kind, params, state, target, tolerance, step, packed, table, p, u):
    """The controls (a, omega) of classical controller ``kind`` (HOLD, EXP_STAB, DWA) into ``u``;
    ``params``: its gains or parameters."""
    if kind == HOLD:
        brake(state, p, u)
    elif kind == EXP_STAB:
        exp_stab(state, target, params, p, u)
    else:
        dwa(state, target, tolerance, step, packed, table, p, params, u)
