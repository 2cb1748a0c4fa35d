"""RRTX-Dubins: OMPL's RRTX over Dubins curves in a plan-execute-replan loop (a baseline of the paper).

The paper runs RRTX (M. Otte, E. Frazzoli, "RRTX: asymptotically optimal single-query
sampling-based motion planning with quick replanning", IJRR 2016) with Dubins steering as a
plan-execute-replan method: it plans on what it sees now, the robot drives, and it plans again,
ignoring the moving cars farther than 20 m from the robot at each replan, and not knowing where
any car will be later. Here:

- the steer is OMPL's ``base.DubinsStateSpace`` with the car's least turning radius
  L / tan(gamma_max) (distances and curves are OMPL's); the planner is OMPL's
  ``geometric.RRTXstatic``, the only RRTX OMPL has;
- a plan is checked against the boxes and the border and against the moving cars within
  ``sensing_radius`` of the robot, frozen at their poses of the replan's moment, the robot grown
  by ``margin`` (the slack a tracked path needs);
- the plan is executed on the car model itself: pure pursuit (``lookahead``) tracks the Dubins
  path at ``cruise_speed`` within the car's acceleration and steering-rate limits, slowing down
  at ``brake`` m/s^2 towards the goal (the carrot runs on along the goal's heading past the
  path's end), so the executed trajectory is a rollout of ``polamp_env.core``'s step;
- each plan ends at RRTX's first path to the goal (or after ``plan_samples`` iterations without
  one): OMPL's RRTX searches its neighbours by a linear scan under the (non-metric) Dubins
  distance, so its cost per iteration grows with the tree (3000 iterations on a map take 3-8 s);
- every ``replan_period`` the robot looks again: the cars near it at their new poses. When its
  path is no longer free in that view (or the car has left it by more than ``stray`` m) RRTX
  plans anew from where the car is; with no plan the car brakes and stands until one is found.
  OMPL's RRTXstatic cannot keep its tree across replans: it roots its tree at the start and has
  no repair of edges that an obstacle invalidates (that is the dynamic RRTX, which OMPL does not
  have), so each replan builds a fresh tree (``plan_samples`` iterations). Where the bindings
  would let a tree carry over (a plan that found nothing, the car standing, the same cars in
  view: ``solve`` again grows the same tree) it was measured and is slower than a fresh tree
  (6 static map tasks: 0 against 3 reached in 20 s; an iteration's cost grows with the tree);
- success: the executed trajectory reaches the goal within the tolerance (0.5 m, pi/18) and
  never touches a box, the border or any moving car at its true pose (every step, then the
  verifier, between steps too), within ``max_time`` seconds of driving.

Planning is instantaneous in the simulation's time (the world waits while RRTX plans); the
wall time of all the plans together is bounded by ``time_limit``. Samples are not reported (the
paper reports none for RRTX): ``PlanResult.samples`` is None and ``rollouts`` counts the plans.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from tqdm.auto import tqdm

from planners.baselines.ompl_support import (
    OMPLPlanner,
    OMPLSettings,
    car_free,
    car_step,
    goal_error,
    ompl,
    seed_ompl,
)
from planners.result import PlanResult
from planners.search import is_non_negative, is_positive, is_whole, require, verify_trajectory
from polamp_env import core


@dataclass
class RRTXSettings(OMPLSettings):
    """RRTX-Dubins's settings (with OMPLSettings': tolerance, time_limit, seed, progress)."""

    plan_samples: int = 2000       # RRTX iterations per plan at most (each replan plans from scratch)
    edge_range: float = 10.0       # m: RRTX's longest edge (a Dubins curve)
    goal_bias: float = 0.05        # share of RRTX's samples drawn at the goal
    replan_period: float = 1.0     # s of driving between looks at the moving cars
    sensing_radius: float = 20.0   # m: cars farther than this from the robot are ignored (paper: 20 m)
    margin: float = 0.5            # m: the robot is grown by this against boxes and cars when planning
    check_resolution: float = 0.5  # m between the checked states along a Dubins curve
    cruise_speed: float = 1.5      # m/s along the path
    lookahead: float = 3.0         # m: pure pursuit's carrot distance
    brake: float = 1.0             # m/s^2: the speed profile's deceleration towards the goal
    creep_speed: float = 0.5       # m/s: the least speed before the goal is reached
    stray: float = 1.5             # m from the path at which the car replans
    max_time: float = 120.0        # s of driving before the robot gives up

    def check(self) -> None:
        super().check()
        require(is_non_negative(self.margin), "margin", "a number of metres >= 0", self.margin)
        require(is_whole(self.plan_samples, 1), "plan_samples", "a whole number >= 1", self.plan_samples)
        for name in ("edge_range", "replan_period", "sensing_radius", "check_resolution", "cruise_speed",
                     "lookahead", "brake", "creep_speed", "stray", "max_time"):
            require(is_positive(getattr(self, name)), name, "a positive number", getattr(self, name))
        require(0 <= self.goal_bias <= 1 and not isinstance(self.goal_bias, bool), "goal_bias", "a share in [0, 1]",
                self.goal_bias)


class DubinsPath:
    """A planned path as dense (x, y, theta) rows with their arc length, for the tracker."""

    def __init__(self, poses: np.ndarray) -> None:
        self.poses = poses
        self.s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(poses[:, :2], axis=0).T))])
        self.index = 0  # the row nearest the car, searched forwards only

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def track(self, x: float, y: float, window: int = 60) -> float:
        """Move ``index`` to the row nearest (x, y) within the next ``window`` rows; the distance."""
        rows = self.poses[self.index:self.index + window, :2]
        d = np.hypot(rows[:, 0] - x, rows[:, 1] - y)
        self.index += int(np.argmin(d))
        return float(d.min())

    def carrot(self, ahead: float) -> tuple[float, float]:
        """The point ``ahead`` m along the path from ``index``; past the end, along its last heading."""
        target = self.s[self.index] + ahead
        if target <= self.length:
            k = min(int(np.searchsorted(self.s, target)), len(self.s) - 1)
            return float(self.poses[k, 0]), float(self.poses[k, 1])
        over = target - self.length
        x, y, theta = self.poses[-1]
        return float(x + over * math.cos(theta)), float(y + over * math.sin(theta))


class RRTXDubins(OMPLPlanner):
    """RRTX-Dubins on ``problem``: ``RRTXDubins(problem, settings=RRTXSettings(...)).plan()``.

    It plans Dubins curves and tracks them with its own controller: it takes no policy and no steer.
    """

    name = "RRTX-Dubins"
    settings_type = RRTXSettings

    @property
    def radius(self) -> float:
        """The Dubins curves' turning radius: the car's least, L / tan(gamma_max)."""
        return self.problem.car.wheelbase / math.tan(self.problem.limits.gamma_max)

    # ------------------------------------------------------------ OMPL
    def _space(self, lib):
        width, height = self.problem.size
        space = lib.base.DubinsStateSpace(self.radius)  # forward-only (asymmetric) curves
        bounds = lib.base.RealVectorBounds(2)
        bounds.setLow(0, 0.0), bounds.setHigh(0, width), bounds.setLow(1, 0.0), bounds.setHigh(1, height)
        space.setBounds(bounds)
        return space

    def free(self, x: float, y: float, theta: float, cars: np.ndarray) -> bool:
        """The car at (x, y, theta), grown by the margin, is off the boxes and off ``cars``."""
        m = self.settings.margin
        return bool(car_free(x, y, theta, self.problem.packed, self.problem.params, cars, len(cars), m, m))

    def _plan(self, lib, space, pose: np.ndarray, cars: np.ndarray, deadline: float) -> DubinsPath | None:
        """RRTX from ``pose`` to the goal among the boxes and ``cars`` (frozen): the dense
        Dubins path, or None (no exact solution within the iterations or the deadline)."""
        ob, og = lib.base, lib.geometric
        s = self.settings
        setup = og.SimpleSetup(space)
        si = setup.getSpaceInformation()
        setup.setStateValidityChecker(ob.StateValidityCheckerFn(
            lambda st: self.free(st.getX(), st.getY(), st.getYaw(), cars)))
        si.setStateValidityCheckingResolution(s.check_resolution / space.getMaximumExtent())
        start, goal = ob.State(space), ob.State(space)
        for state, (x, y, theta) in ((start, pose[:3]), (goal, self.problem.goal[:3])):
            state().setX(float(x)), state().setY(float(y)), state().setYaw(float(theta))
        setup.setStartAndGoalStates(start, goal, 1e-6)
        objective = ob.PathLengthOptimizationObjective(si)
        objective.setCostThreshold(ob.Cost(math.inf))  # the first path will do: the car replans anyway
        setup.setOptimizationObjective(objective)
        planner = og.RRTXstatic(si)
        planner.setRange(s.edge_range)
        planner.setGoalBias(s.goal_bias)
        setup.setPlanner(planner)
        iterations = [0]

        def stop() -> bool:
            iterations[0] += 1
            return iterations[0] > s.plan_samples or time.perf_counter() >= deadline

        setup.solve(ob.PlannerTerminationCondition(ob.PlannerTerminationConditionFn(stop)))
        if not setup.haveExactSolutionPath():
            return None
        path = setup.getSolutionPath()
        path.interpolate(max(int(math.ceil(path.length() / 0.25)) + 1, 2))
        return DubinsPath(np.array([(st.getX(), st.getY(), st.getYaw()) for st in path.getStates()]))

    # ------------------------------------------------------------ the loop
    def _nearby(self, state: np.ndarray, step: int) -> np.ndarray:
        """The moving cars within the sensing radius of the robot's body centre, at ``step``."""
        pr = self.problem
        if not len(pr.npcs):
            return np.zeros((0, 3))
        poses = pr.npc_centers[min(step, pr.horizon_steps)]
        c = pr.car.center_offset
        cx, cy = state[0] + c * math.cos(state[2]), state[1] + c * math.sin(state[2])
        near = np.hypot(poses[:, 0] - cx, poses[:, 1] - cy) <= self.settings.sensing_radius
        return np.ascontiguousarray(poses[near])

    def _still_free(self, path: DubinsPath, cars: np.ndarray) -> bool:
        return all(self.free(x, y, theta, cars) for x, y, theta in path.poses[path.index:])

    def _controls(self, state: np.ndarray, path: DubinsPath | None) -> tuple[float, float]:
        """(a, omega) within the car's limits: pure pursuit of ``path``, or braking to a stop."""
        s, pr = self.settings, self.problem
        lim, dt = pr.limits, pr.dt
        x, y, theta, v, gamma = state
        if path is None:
            v_want, gamma_want = 0.0, gamma
        else:
            tx, ty = path.carrot(s.lookahead)
            alpha = math.atan2(ty - y, tx - x) - theta
            reach = max(math.hypot(tx - x, ty - y), 1e-6)
            gamma_want = math.atan(2.0 * pr.car.wheelbase * math.sin(alpha) / reach)
            remaining = max(path.length - float(path.s[path.index]), 0.0)
            v_want = max(min(s.cruise_speed, math.sqrt(2.0 * s.brake * remaining)), s.creep_speed)
        gamma_want = min(max(gamma_want, -lim.gamma_max), lim.gamma_max)
        v_want = min(max(v_want, max(lim.v_min, 0.0)), lim.v_max)
        a = min(max((v_want - v) / dt, -lim.a_max), lim.a_max)
        omega = min(max((gamma_want - gamma) / dt, -lim.omega_max), lim.omega_max)
        return a, omega

    def _collides(self, state: np.ndarray, step: int) -> bool:
        """The robot (not grown) hits a box, the border or a moving car at its true pose."""
        pr = self.problem
        car = np.empty(core.RECT)
        core.car_rect(state, pr.params, car)
        if core.hits_static(car, pr.packed, 0):
            return True
        return bool(len(pr.npcs)) and bool(core.hits_cars(car, pr.npc_centers[step], len(pr.npcs), pr.params))

    def plan(self) -> PlanResult:
        pr, s = self.problem, self.settings
        s.check()
        started = time.perf_counter()
        deadline = math.inf if s.time_limit is None else started + s.time_limit
        lib = ompl()
        seed_ompl(lib, s.seed)
        space = self._space(lib)
        period = max(int(round(s.replan_period / pr.dt)), 1)
        last_step = min(int(round(s.max_time / pr.dt)), pr.horizon_steps)
        state, step = pr.start.copy(), 0
        rows: list[np.ndarray] = []
        drawn: list[np.ndarray] = []  # each plan's path, for figures
        path: DubinsPath | None = None
        plans, outcome = 0, None
        bar = tqdm(desc=self.name, unit="s driven", disable=not s.progress, leave=False)
        try:
            while outcome is None:
                if time.perf_counter() >= deadline:
                    outcome = "time budget spent"
                    break
                cars = self._nearby(state, step)
                strayed = path is not None and path.track(state[0], state[1]) > s.stray
                if path is None or strayed or not self._still_free(path, cars):
                    path = None
                    if self.free(*state[:3], cars):
                        plans += 1
                        path = self._plan(lib, space, state, cars, deadline)
                    if path is not None:
                        drawn.append(path.poses[:, :2].astype(np.float32))
                for _ in range(period):
                    if path is not None:
                        path.track(state[0], state[1])
                    a, omega = self._controls(state, path)
                    rows.append(np.array([step * pr.dt, *state, a, omega]))
                    state = np.array(car_step(*state, a, omega, pr.params))
                    step += 1
                    if self._collides(state, step):
                        outcome = f"collided at t = {step * pr.dt:.1f} s"
                    elif goal_error(state[0], state[1], state[2], pr.goal, s.tolerance) <= 1.0:
                        outcome = "reached the goal"
                    elif step >= last_step:
                        outcome = f"did not reach the goal in {last_step * pr.dt:g} s of driving"
                    if outcome is not None:
                        break
                    if path is not None and path.track(state[0], state[1]) > s.stray:
                        break  # off the path: look and plan again now
                bar.update(period * pr.dt)
        finally:
            bar.close()
        rows.append(np.array([step * pr.dt, *state, 0.0, 0.0]))
        traj = np.array(rows)
        executed = [traj[:, 1:3].astype(np.float32)]
        common = dict(planner=self.name, samples=None, rollouts=plans, runtime=time.perf_counter() - started,
                      tree=drawn + executed)
        about = f"{plans} plan{'s' if plans != 1 else ''}, {len(traj) - 1} steps driven"
        if outcome == "reached the goal":
            check = verify_trajectory(traj, pr, s.tolerance)
            if check.ok:
                return PlanResult(success=True, trajectory=traj, time_to_reach=float(traj[-1, 0]),
                                  message=f"{outcome} ({about})", **common)
            outcome = f"the executed trajectory failed verification: {check.problems[0]}"
        return PlanResult(success=False, trajectory=np.zeros((0, 8)), time_to_reach=None,
                          message=f"{outcome} ({about})", **common)

