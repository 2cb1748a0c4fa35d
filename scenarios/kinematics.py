"""The car model every scene is written in: shape, limits and the paper's eq. 1.

The paper: B. Angulo, A. Panov and K. Yakovlev, "Policy Optimization to Learn Adaptive
Motion Primitives in Path Planning With Dynamic Obstacles", IEEE Robotics and Automation
Letters, 2023.

It lives in ``scenarios`` (the lowest layer) because a scene's NPC control script only has
a meaning together with the dynamics that execute it: the generators here roll scripts out
to keep NPCs inside the map, and ``polamp_env`` drives the robot and the NPCs with the very
same function.

State vector, everywhere in the project: ``(x, y, theta, v, gamma)`` with ``(x, y)`` the
middle of the rear axle (paper, eq. 1), ``theta`` the heading, ``v`` the speed and
``gamma`` the steering angle. Controls: ``(a, omega)``, acceleration and steering rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

STATE_SIZE = 5
STOPPED = 1e-9  # m/s: a slower car is at rest (braking to it, v - (v / dt) * dt, can leave ~1e-17 of rounding)
X, Y, THETA, V, GAMMA = range(STATE_SIZE)


@dataclass(frozen=True)
class CarShape:
    """A rectangular car; the rear axle sits ``rear_overhang`` in front of the rear bumper."""

    length: float = 3.8
    width: float = 2.0
    wheelbase: float = 2.5
    rear_overhang: float = 0.65

    def __post_init__(self) -> None:
        for name in ("length", "width", "wheelbase"):
            if not getattr(self, name) > 0:
                raise ValueError(f"CarShape.{name} must be positive, got {getattr(self, name)!r}")
        if not 0 <= self.rear_overhang < self.length:
            raise ValueError(f"CarShape.rear_overhang must lie in [0, length), got {self.rear_overhang!r}")

    @property
    def center_offset(self) -> float:
        """Distance from the rear axle forward to the body centre."""
        return self.length / 2.0 - self.rear_overhang


@dataclass(frozen=True)
class VehicleLimits:
    """Bounds of the paper: a in [-5, 5] m/s^2, omega in [-pi/12, pi/12] rad/s,
    v in [v_min, 4] m/s, gamma in [-pi/6, pi/6]; a step lasts dt = 0.1 s."""

    a_max: float = 5.0
    omega_max: float = math.pi / 12
    v_min: float = 0.0
    v_max: float = 4.0
    gamma_max: float = math.pi / 6
    dt: float = 0.1

    def __post_init__(self) -> None:
        for name in ("a_max", "omega_max", "v_max", "gamma_max", "dt"):
            if not getattr(self, name) > 0:
                raise ValueError(f"VehicleLimits.{name} must be positive, got {getattr(self, name)!r}")
        if not self.v_min <= 0:
            raise ValueError(f"VehicleLimits.v_min must be <= 0, got {self.v_min!r}")
        if not self.gamma_max < math.pi / 2:
            raise ValueError("VehicleLimits.gamma_max must be below pi/2")


def step(
    state: np.ndarray, a: np.ndarray | float, omega: np.ndarray | float,
    limits: VehicleLimits = VehicleLimits(), shape: CarShape = CarShape(),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Advance states ``(..., 5)`` by one step of ``limits.dt``; broadcasts over leading axes.

    The controls are clipped to their bounds, then ``v`` and ``gamma`` are updated and
    clipped (a step that would take ``v`` across zero ends at rest instead: the gear changes
    at a stop, in a row of its own; and a speed below ``STOPPED`` is a stop), and the pose
    follows the exact arc of eq. 1 for the new, constant ``(v, gamma)`` (a zero-order hold),
    so a constant-steering run lies exactly on the circle of radius
    ``L / tan(gamma)``. Returns the new states and the requested, unclipped ``v`` and
    ``gamma`` (the reward penalises requests beyond the limits: r_vmax, r_gammamax).
    """
    state = np.asarray(state, dtype=np.float64)
    a = np.clip(a, -limits.a_max, limits.a_max)
    omega = np.clip(omega, -limits.omega_max, limits.omega_max)
    dt = limits.dt
    v_wanted = state[..., V] + a * dt
    gamma_wanted = state[..., GAMMA] + omega * dt
    v = np.clip(v_wanted, limits.v_min, limits.v_max)
    v = np.where(v * state[..., V] < 0.0, 0.0, v)  # from forward to reverse (or back) through a stop
    v = np.where(np.abs(v) < STOPPED, 0.0, v)  # a stop is exactly a stop
    gamma = np.clip(gamma_wanted, -limits.gamma_max, limits.gamma_max)
    out = np.empty(np.broadcast(state[..., X], v).shape + (STATE_SIZE,))
    out[..., X], out[..., Y], out[..., THETA] = arc(state[..., X], state[..., Y], state[..., THETA],
                                                    v, gamma, dt, shape.wheelbase)
    out[..., V] = v
    out[..., GAMMA] = gamma
    return out, v_wanted, gamma_wanted


def arc(x, y, theta, v, gamma, duration, wheelbase: float):
    """Pose (x, y, theta) after driving ``duration`` seconds at constant ``v`` and ``gamma``.

    Eq. 1 integrated exactly: the rear axle moves along a circle of radius
    ``L / tan(gamma)`` (a straight line for gamma = 0); the chord has length
    ``v t sinc(dtheta / 2)`` and points along ``theta + dtheta / 2``.
    """
    dtheta = v * duration * np.tan(gamma) / wheelbase
    chord = v * duration * np.sinc(dtheta / (2.0 * np.pi))
    mid = theta + dtheta / 2.0
    return x + chord * np.cos(mid), y + chord * np.sin(mid), wrap_angle(theta + dtheta)


def arc_controls(speeds, steering) -> tuple[np.ndarray, np.ndarray]:
    """Speed and steering angle (k,) of each arc of ``arc_ends``, speed-major: every angle of
    ``steering`` at the first speed of ``speeds``, then at the next."""
    speeds, steering = np.asarray(speeds, dtype=np.float64), np.asarray(steering, dtype=np.float64)
    return np.repeat(speeds, len(steering)), np.tile(steering, len(speeds))


def arc_ends(pose, speeds, steering, duration: float, wheelbase: float) -> np.ndarray:
    """States (k, 5), at rest, where the arcs from ``pose`` (x, y, theta) end: ``duration``
    seconds at each speed of ``speeds`` (negative: backwards) with each angle of ``steering``,
    in ``arc_controls``' order. POLAMP-A*'s motion primitives."""
    v, gamma = arc_controls(speeds, steering)
    k = len(v)
    x, y, theta = arc(np.full(k, float(pose[0])), np.full(k, float(pose[1])), np.full(k, float(pose[2])),
                      v, gamma, duration, wheelbase)
    return np.column_stack([x, y, theta, np.zeros(k), np.zeros(k)])


def rollout(
    state: np.ndarray, controls: np.ndarray, n_steps: int, control_period: int = 10,
    limits: VehicleLimits = VehicleLimits(), shape: CarShape = CarShape(),
) -> np.ndarray:
    """States ``(n_steps + 1, ..., 5)`` of cars driven by control scripts.

    ``state`` is ``(..., 5)`` and ``controls`` ``(..., m, 2)`` (a, omega): row k is held for
    ``control_period`` steps, from step ``k * control_period`` on; after the script ends
    the car coasts with zero controls. This is how NPC cars move: their pose is a pure
    function of time.
    """
    state = np.asarray(state, dtype=np.float64)
    controls = np.asarray(controls, dtype=np.float64)
    if controls.shape[-1:] != (2,) or controls.shape[:-2] != state.shape[:-1]:
        raise ValueError(f"controls of shape {controls.shape} do not fit states of shape {state.shape}")
    if control_period < 1:
        raise ValueError(f"control_period must be >= 1, got {control_period}")
    states = np.empty((n_steps + 1,) + state.shape)
    states[0] = state
    n_rows = controls.shape[-2]
    zero = np.zeros(state.shape[:-1])
    for k in range(n_steps):
        row = k // control_period
        if row < n_rows:
            a, omega = controls[..., row, 0], controls[..., row, 1]
        else:
            a = omega = zero
        states[k + 1] = step(states[k], a, omega, limits, shape)[0]
    return states


def wrap_angle(angle: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped into [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def center_pose(state: np.ndarray, shape: CarShape = CarShape()) -> np.ndarray:
    """Body-centre poses ``(..., 3)`` (x, y, theta) of rear-axle states ``(..., >=3)``."""
    state = np.asarray(state, dtype=np.float64)
    theta = state[..., THETA]
    return np.stack([state[..., X] + shape.center_offset * np.cos(theta),
                     state[..., Y] + shape.center_offset * np.sin(theta), theta], axis=-1)


def rear_axle_pose(center: np.ndarray, shape: CarShape = CarShape()) -> np.ndarray:
    """Rear-axle poses ``(..., 3)`` of body-centre poses ``(..., >=3)`` (the inverse of center_pose)."""
    center = np.asarray(center, dtype=np.float64)
    theta = center[..., 2]
    return np.stack([center[..., 0] - shape.center_offset * np.cos(theta),
                     center[..., 1] - shape.center_offset * np.sin(theta), theta], axis=-1)


def footprint(state: np.ndarray, shape: CarShape = CarShape()) -> np.ndarray:
    """Corners ``(..., 4, 2)`` of the car body, counter-clockwise from rear right."""
    c = center_pose(state, shape)
    return box_corners(c[..., 0], c[..., 1], c[..., 2], shape.length, shape.width)


def box_corners(x, y, theta, length, width) -> np.ndarray:
    """Corners ``(..., 4, 2)`` of rectangles centred at (x, y), ``length`` along their heading."""
    x, y, theta, length, width = np.broadcast_arrays(*map(np.asarray, (x, y, theta, length, width)))
    local = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    lx = local[:, 0] * length[..., None]
    ly = local[:, 1] * width[..., None]
    c, s = np.cos(theta)[..., None], np.sin(theta)[..., None]
    return np.stack([x[..., None] + c * lx - s * ly, y[..., None] + s * lx + c * ly], axis=-1)
