"""NPC cars: each follows its control script, so its pose is a pure function of time.

The paper: B. Angulo, A. Panov and K. Yakovlev, "Policy Optimization to Learn Adaptive
Motion Primitives in Path Planning With Dynamic Obstacles", IEEE Robotics and Automation
Letters, 2023.

Planners ask for Obs_i(t) at any t (paper, "Problem statement"); the env asks at its step
times. Both read the same table, rolled out once and grown on demand.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from polamp_env import core
from scenarios import kinematics
from scenarios.kinematics import CarShape, VehicleLimits
from scenarios.scene import NPCScript


class Traffic:
    """The moving cars of one episode or one planning query."""

    def __init__(self, scripts: Sequence[NPCScript], control_period: int = 10,
                 limits: VehicleLimits = VehicleLimits(), shape: CarShape = CarShape()) -> None:
        self.control_period = control_period
        self.limits = limits
        self.shape = shape
        self.initial = np.array([s.state for s in scripts], dtype=np.float64).reshape(-1, 5)
        rows = max((len(s.controls) for s in scripts), default=0)
        # a shorter script is padded with zero controls, which is what its end means anyway
        self.controls = np.zeros((len(scripts), rows, 2))
        for i, s in enumerate(scripts):
            self.controls[i, :len(s.controls)] = s.controls
        self._params = core.car_params(limits, shape)
        self._table = self.initial[None].copy()  # (steps + 1, n, 5), grown on demand
        self._centers = kinematics.center_pose(self._table, shape)

    def __len__(self) -> int:
        return len(self.initial)

    def states_at_step(self, k: int) -> np.ndarray:
        """Rear-axle states ``(n, 5)`` after ``k`` steps."""
        if k < 0:
            raise ValueError(f"step index must be >= 0, got {k}")
        if k >= len(self._table):
            self._grow(max(k + 1, 2 * len(self._table), 64))
        return self._table[k]

    def _grow(self, length: int) -> None:
        """Extend the table to ``length`` rows, continuing from its last row."""
        known = len(self._table)
        more = np.empty((length - known + 1,) + self.initial.shape)
        more[0] = self._table[-1]
        core.rollout_into(more, self.controls, known - 1, self.control_period, self._params)
        self._table = np.concatenate([self._table, more[1:]])
        self._centers = np.concatenate([self._centers, kinematics.center_pose(more[1:], self.shape)])

    def states_at(self, t: float) -> np.ndarray:
        """Rear-axle states ``(n, 5)`` at time ``t`` seconds, between steps too.

        Within a step the model holds the step's new (v, gamma) (see ``kinematics.step``),
        so the pose between two stamps lies on that step's exact arc.
        """
        if not np.isfinite(t) or t < 0:
            raise ValueError(f"time must be finite and >= 0, got {t}")
        k_float = t / self.limits.dt
        k = int(np.floor(k_float + 1e-9))
        frac = k_float - k
        before = self.states_at_step(k)
        if frac <= 1e-9:
            return before
        after = self.states_at_step(k + 1)
        out = after.copy()
        out[:, 0], out[:, 1], out[:, 2] = kinematics.arc(
            before[:, 0], before[:, 1], before[:, 2], after[:, 3], after[:, 4],
            frac * self.limits.dt, self.shape.wheelbase)
        return out

    def centers_until(self, k: int) -> np.ndarray:
        """Body-centre poses ``(n, k + 1, 3)`` of every NPC over steps 0..k (the batched env's table)."""
        self.states_at_step(k)
        return self._centers[:k + 1].transpose(1, 0, 2)

    def centers_at_step(self, k: int) -> np.ndarray:
        """Body-centre poses ``(n, 3)`` after ``k`` steps (what the world and the renderer place)."""
        self.states_at_step(k)
        return self._centers[k]
