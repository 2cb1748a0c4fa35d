"""Compiled kernels of the car model (numba), for the simulator's hot loops.

``scenarios.kinematics`` is the readable numpy reference of eq. 1; these kernels compute
the same arithmetic in the same order (the tests hold them to 1e-12) without numpy's
per-call overhead, which dominates when one car or a handful of NPCs step at a time.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from scenarios.kinematics import CarShape, VehicleLimits


def params(limits: VehicleLimits, shape: CarShape) -> np.ndarray:
    """The model's numbers as one float64 array, the form the kernels take."""
    return np.array([limits.a_max, limits.omega_max, limits.v_min, limits.v_max,
                     limits.gamma_max, limits.dt, shape.wheelbase])


@numba.njit(cache=True, fastmath=False)
def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=True, fastmath=False)
def step_into(state, a, omega, p, out, wanted):
    """One step of states ``(n, 5)`` under controls ``a``, ``omega`` ``(n,)``, into ``out``.

    ``wanted`` ``(n, 2)`` receives the requested, unclipped (v, gamma).
    """
    a_max, omega_max, v_min, v_max, gamma_max, dt, wheelbase = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    for i in range(state.shape[0]):
        ai = min(max(a[i], -a_max), a_max)
        wi = min(max(omega[i], -omega_max), omega_max)
        v_w = state[i, 3] + ai * dt
        g_w = state[i, 4] + wi * dt
        v = min(max(v_w, v_min), v_max)
        g = min(max(g_w, -gamma_max), gamma_max)
        theta = state[i, 2]
        dtheta = v * dt * math.tan(g) / wheelbase
        half = dtheta / 2.0
        sinc = math.sin(half) / half if half != 0.0 else 1.0
        chord = v * dt * sinc
        mid = theta + half
        out[i, 0] = state[i, 0] + chord * math.cos(mid)
        out[i, 1] = state[i, 1] + chord * math.sin(mid)
        out[i, 2] = _wrap(theta + dtheta)
        out[i, 3] = v
        out[i, 4] = g
        wanted[i, 0] = v_w
        wanted[i, 1] = g_w


@numba.njit(cache=True, fastmath=False)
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
