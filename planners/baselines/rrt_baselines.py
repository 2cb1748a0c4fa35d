"""Two of the paper's baselines: POLAMP-RRT's search with a classical local planner in place
of the learned steer. ``planners.plan(problem, "rrt-es")`` and ``plan(problem, "rrt-dwa")``.

- **RRT-ES** steers with the exponential-stabilisation law of A. Astolfi ("Exponential
  stabilization of a wheeled mobile robot via discontinuous control", J. Dyn. Sys., Meas.,
  Control, 1999; the paper's ExpStab), mapped to the car's admissible acceleration and
  steering rate every step (``planners.controllers.exp_stab``). The law knows nothing of the
  obstacles (the paper: POLAMP avoids collisions while steering, RRT-ES does not); its
  rollouts are checked exactly like RL-Steer's (boxes, border, every moving car at its pose
  of that step) and a rollout that hits something is dropped. The paper's N_max for it is 3000.
- **RRT-DWA** steers with the Dynamic Window Approach (D. Fox, W. Burgard, S. Thrun, 1997;
  ``planners.controllers.dwa``): every step it samples the controls reachable in one step,
  drives each a short horizon against the boxes and the moving cars' known future poses, and
  applies the best by heading to the target, clearance and speed. As in the paper, it does not
  account for the final orientation: DWA is not made to meet one, so its extensions and goal
  attempts succeed on position only (its tolerances take any heading, and its plans are
  verified so), and its goal attempts start from every node within D.

Both take no policy and no steer (they drive their own controller; ``plan`` refuses either
with a PlanningError), and otherwise everything is POLAMP-RRT's: sampling, extension targets,
goal attempts within D, the time-stamped tree, and a plan returned only once the verifier
passes it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from planners.policy import PolicyLike
from planners.problem import PlanningError, Problem
from planners.rrt import POLAMPRRT, RRTSettings
from planners.search import Steer, is_number, is_positive, is_whole, require
from planners.steer import DWASteer, ExpStabSteer


@dataclass
class ESSettings(RRTSettings):
    """RRT-ES: the RRT's settings with the paper's N_max = 3000 for it, and Astolfi's gains.

    With these gains the linearised angular errors are critically damped at the rate k_rho
    (s^2 + (k_alpha - k_rho) s - k_beta k_rho = (s + 0.5)^2), as fast as the distance shrinks,
    so the curvature asked for near the target grows only slowly: the car's steering-rate limit
    cannot follow a sharper demand. Of 6 gain sets tried on tasks 0-9 of Map1-3 (seed 0) these
    solved the most (27 of 30; (0.8, 2.5, -1.0) 23, (0.3, 1.0, -0.4) 27 but slower)."""

    max_samples: int = 3000
    goal_bias: float = 0.1  # as the committed sweeps were made (POLAMP-RRT's default became 0)
    k_rho: float = 0.5     # 1/s: v = k_rho rho (capped at v_max)
    k_alpha: float = 1.5   # 1/s: on the bearing of the target
    k_beta: float = -0.5   # 1/s: on the target's heading less the direction to it

    def make_steer(self, problem: Problem) -> Steer:
        """Astolfi's law with these gains, tolerance and step limit, on ``problem``."""
        return ExpStabSteer(problem, (self.k_rho, self.k_alpha, self.k_beta), self.tolerance, self.steer_steps)

    def check(self) -> None:
        super().check()
        require(is_positive(self.k_rho), "k_rho", "a positive gain", self.k_rho)
        require(is_number(self.k_beta) and math.isfinite(self.k_beta) and self.k_beta < 0, "k_beta",
                "a negative gain", self.k_beta)
        require(is_positive(self.k_alpha) and self.k_alpha > self.k_rho, "k_alpha",
                f"a gain above k_rho ({self.k_rho!r}), for stability", self.k_alpha)


@dataclass
class DWASettings(RRTSettings):
    """RRT-DWA: the RRT's settings with tolerances on position only, and the dynamic window:
    ``n_steering`` steering angles times ``accelerations`` (m/s^2), each driven ``horizon`` s,
    scored by ``weights`` (heading to the target, clearance of ``margin`` m, speed, progress)."""

    tolerance: tuple[float, float] = (0.5, math.pi)       # any heading: DWA ignores the final orientation
    node_tolerance: tuple[float, float] = (1.0, math.pi)
    goal_bias: float = 0.1  # as the committed sweeps were made (POLAMP-RRT's default became 0)
    # s: 3 s and 2 s both solve 7 of 9 tasks among moving cars (map2-dyn-10/30, map3-dyn-30, tasks 0-2,
    # 30 s; 1.5 s solved 3 before candidates were checked past their arrival), but with 2 s the steer
    # drives into a car crossing a walled lane that 3 s waits for (tests/test_rrt_baselines.py)
    horizon: float = 3.0
    n_steering: int = 7
    accelerations: tuple[float, ...] = (-5.0, 0.0, 5.0)
    margin: float = 0.5
    weights: tuple[float, float, float, float] = (1.0, 1.0, 0.5, 1.0)

    def make_steer(self, problem: Problem) -> Steer:
        """The dynamic window of these settings, their tolerance and step limit, on ``problem``."""
        return DWASteer(problem, self.horizon, self.n_steering, tuple(self.accelerations), self.margin,
                        tuple(self.weights), self.tolerance, self.steer_steps)

    def check(self) -> None:
        super().check()
        for name in ("tolerance", "node_tolerance"):
            require(getattr(self, name)[1] >= math.pi, name,
                    "(metres, pi or more): RRT-DWA ignores the final orientation", getattr(self, name))
        require(is_positive(self.horizon), "horizon", "a positive number of seconds", self.horizon)
        require(is_whole(self.n_steering, 1), "n_steering", "a whole number >= 1", self.n_steering)
        require(isinstance(self.accelerations, (tuple, list)) and len(self.accelerations) > 0
                and all(is_number(a) and math.isfinite(a) for a in self.accelerations), "accelerations",
                "a non-empty tuple of finite numbers of m/s^2", self.accelerations)
        require(is_number(self.margin) and math.isfinite(self.margin) and self.margin >= 0, "margin",
                "a number of metres >= 0", self.margin)
        require(isinstance(self.weights, (tuple, list)) and len(self.weights) == 4
                and all(is_number(w) and math.isfinite(w) and w >= 0 for w in self.weights), "weights",
                "4 numbers >= 0 (heading, clearance, speed, progress)", self.weights)


class _ControllerRRT(POLAMPRRT):
    """POLAMP-RRT whose steer is a classical controller (its settings' ``make_steer``), not a policy."""

    def __init__(self, problem: Problem, policy: PolicyLike = None, settings: RRTSettings | None = None, *,
                 steer: Steer | None = None) -> None:
        if steer is not None:
            raise PlanningError(f"{self.name} steers with its own controller; it takes no steer")
        super().__init__(problem, policy, settings)

    def make_steer(self, policy: PolicyLike) -> Steer:
        if policy is not None:
            raise PlanningError(f"{self.name} steers with its own controller; it takes no policy, got "
                                f"{type(policy).__name__}")
        return self.settings.make_steer(self.problem)


class RRTES(_ControllerRRT):
    name = "RRT-ES"
    settings_type = ESSettings
    settings: ESSettings


class RRTDWA(_ControllerRRT):
    name = "RRT-DWA"
    settings_type = DWASettings
    settings: DWASettings
