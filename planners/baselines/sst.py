"""SST*: OMPL's control-based SST with the car model as its propagator (a baseline of the paper).

Stable Sparse RRT (Y. Li, Z. Littlefield, K. E. Bekris, "Asymptotically optimal sampling-based
kinodynamic planning", IJRR 2016) grows a tree of random controls: each iteration samples a
state, picks the cheapest tree state within ``selection_radius`` of it (the nearest if none),
applies a random control (a, omega) for a random number of steps (``control_steps``) and keeps
the end if it is the cheapest near its witness (``pruning_radius``), so the tree stays sparse.
OMPL's ``control.SST`` does all of that; this module gives it the car and the scene:

- the state space: (x, y, theta) in SE(2) on the map, (v, gamma) within the car's limits, and
  the step of the clock (time / dt), so that a state is checked against the moving cars where
  they are at its own time;
- the propagator: ``polamp_env.core``'s car model, 0.1 s a call (OMPL's propagation step);
  OMPL samples the controls uniformly in [-a_max, a_max] x [-omega_max, omega_max];
- the validity checker: ``core.hits_static`` (boxes, border) and ``core.hits_cars`` against
  the NPCs' known poses at the state's step, the robot grown by ``margin`` against the cars;
- the cost: the time driven (an OMPL optimisation objective), so that a witness keeps its
  earliest arrival;
- the goal: within the goal tolerance (0.5 m, pi/18). OMPL's SST tests it where a control ends;
  the propagator also tests it at every 0.1 s step (as the project's other planners do), and a
  motion that passes through the goal ends the search with its part up to there. With the car's
  second-order controls, ends of controls alone hardly ever land within 0.5 m and 10 degrees.

The paper's N_max = 3000 is ``max_samples``: SST's iterations, one random sample each, and the
reported samples count them. The search stops at its first solution that the verifier passes
(SST* is SST whose radii shrink in stages; up to its first stage they are one algorithm, and
OMPL has SST with fixed radii). The returned trajectory is the solution's controls driven again
from the start through the same car model: the rows are the car's own rollout.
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
    edges_of,
    goal_error,
    ompl,
    seed_ompl,
)
from planners.problem import Problem
from planners.result import PlanResult
from planners.search import is_non_negative, is_positive, is_whole, require, verify_trajectory


@dataclass
class SSTSettings(OMPLSettings):
    """SST*'s settings (with OMPLSettings': tolerance, time_limit, seed, progress)."""

    max_samples: int = 3000        # N_max (paper: 3000 for SST*): iterations, one random sample each
    control_steps: tuple[int, int] = (10, 40)  # a control is held for a uniform number of 0.1 s steps in this range
    selection_radius: float = 1.0  # SST's delta_BN, in the state metric below (OMPL's default: 0.2)
    pruning_radius: float = 1.0    # SST's delta_s (witness radius), in the state metric (OMPL's: 0.1)
    goal_bias: float = 0.1         # share of iterations that sample the goal state (OMPL's: 0.05)
    heading_weight: float = 2.0    # state metric: m per rad of heading ...
    speed_weight: float = 0.5      # ... per m/s of speed and per rad of steering ...
    time_weight: float = 0.1       # ... and per s of time (among moving cars; 0 in a static scene)
    margin: float = 0.15           # m: the robot is grown by this against the moving cars

    def check(self) -> None:
        super().check()
        require(is_non_negative(self.margin), "margin", "a number of metres >= 0", self.margin)
        require(is_whole(self.max_samples, 0), "max_samples", "a whole number >= 0", self.max_samples)
        steps = self.control_steps
        require(isinstance(steps, (tuple, list)) and len(steps) == 2 and all(is_whole(s, 1) for s in steps)
                and steps[0] <= steps[1], "control_steps", "(least, most) whole numbers of steps, 1 <= least <= most",
                steps)
        for name in ("selection_radius", "pruning_radius"):
            require(is_positive(getattr(self, name)), name, "a positive distance", getattr(self, name))
        require(is_non_negative(self.goal_bias) and self.goal_bias <= 1, "goal_bias", "a share in [0, 1]",
                self.goal_bias)
        for name in ("heading_weight", "speed_weight", "time_weight"):
            require(is_non_negative(getattr(self, name)), name, "a weight >= 0", getattr(self, name))


class CarSpace:
    """The car as OMPL sees it in SST: the state space, control space, propagator and validity
    checker of one query (a SpaceInformation ready for a planner)."""

    def __init__(self, problem: Problem, settings: SSTSettings) -> None:
        lib = ompl()
        self.lib, self.problem, self.settings = lib, problem, settings
        self.goal = problem.goal
        ob, oc = lib.base, lib.control
        lim, (width, height) = problem.limits, problem.size
        self.dt, self.p = problem.dt, problem.params
        se2 = ob.SE2StateSpace()
        bounds = ob.RealVectorBounds(2)
        bounds.setLow(0, 0.0), bounds.setHigh(0, width), bounds.setLow(1, 0.0), bounds.setHigh(1, height)
        se2.setBounds(bounds)
        se2.setSubspaceWeight(1, settings.heading_weight)
        motion = ob.RealVectorStateSpace(2)
        bounds = ob.RealVectorBounds(2)
        bounds.setLow(0, lim.v_min), bounds.setHigh(0, lim.v_max)
        bounds.setLow(1, -lim.gamma_max), bounds.setHigh(1, lim.gamma_max)
        motion.setBounds(bounds)
        clock = ob.RealVectorStateSpace(1)
        bounds = ob.RealVectorBounds(1)
        bounds.setLow(0.0), bounds.setHigh(float(problem.horizon_steps))
        clock.setBounds(bounds)
        moving = len(problem.npcs) > 0
        space = ob.CompoundStateSpace()
        space.addSubspace(se2, 1.0)
        space.addSubspace(motion, settings.speed_weight)
        space.addSubspace(clock, settings.time_weight * self.dt if moving else 0.0)  # the clock counts steps
        controls = oc.RealVectorControlSpace(space, 2)
        bounds = ob.RealVectorBounds(2)
        bounds.setLow(0, -lim.a_max), bounds.setHigh(0, lim.a_max)
        bounds.setLow(1, -lim.omega_max), bounds.setHigh(1, lim.omega_max)
        controls.setBounds(bounds)
        self.space, self.controls = space, controls
        si = oc.SpaceInformation(space, controls)
        si.setStatePropagator(oc.StatePropagatorFn(self.propagate))
        si.setStateValidityChecker(ob.StateValidityCheckerFn(self.is_valid))
        si.setPropagationStepSize(self.dt)
        si.setMinMaxControlDuration(*settings.control_steps)
        si.setup()
        self.si = si
        self.table = problem.npc_centers if moving else np.zeros((problem.horizon_steps + 1, 0, 3))
        self.propagations = 0
        # the goal test at every step: the motion being propagated (its tree state, control and
        # steps so far) and the first valid step found within the goal tolerance
        self.motion: tuple | None = None
        self.motion_steps = 0
        self.hit: tuple | None = None

    # ------------------------------------------------------------ states as numbers
    def state(self, values) -> object:
        """An OMPL state from (x, y, theta, v, gamma, step)."""
        s = self.lib.base.State(self.space)
        self.write(s(), values)
        return s

    @staticmethod
    def write(s, values) -> None:
        x, y, theta, v, gamma, step = (float(u) for u in values)
        s[0].setX(x), s[0].setY(y), s[0].setYaw(theta)
        s[1][0], s[1][1], s[2][0] = v, gamma, step

    @staticmethod
    def read(s) -> tuple[float, float, float, float, float, float]:
        """(x, y, theta, v, gamma, step) of an OMPL state."""
        return s[0].getX(), s[0].getY(), s[0].getYaw(), s[1][0], s[1][1], s[2][0]

    # ------------------------------------------------------------ OMPL's callbacks
    def new_motion(self) -> None:
        """SST starts an iteration: its next propagation starts a motion from a tree state."""
        self.motion = None

    def propagate(self, start, control, duration: float, result) -> None:
        """Hold (a, omega) for ``duration`` (whole 0.1 s steps) from ``start`` with the car model;
        note the first valid step of a motion within the goal tolerance."""
        x, y, theta, v, gamma, step = self.read(start)
        a, omega = control[0], control[1]
        if self.motion is None:
            self.motion, self.motion_steps = ((x, y, theta, v, gamma, step), (a, omega)), 0
        k = int(round(step))
        for _ in range(int(round(duration / self.dt))):
            x, y, theta, v, gamma = car_step(x, y, theta, v, gamma, a, omega, self.p)
            k += 1
            self.motion_steps += 1
            self.propagations += 1
            if (self.hit is None and goal_error(x, y, theta, self.goal, self.settings.tolerance) <= 1.0
                    and self.free(x, y, theta, k)):
                self.hit = (*self.motion, self.motion_steps)
        self.write(result, (x, y, theta, v, gamma, k))

    def is_valid(self, state) -> bool:
        """The car at the state's pose is on the map, off the boxes and off the moving cars at
        the state's step."""
        x, y, theta, _, _, step = self.read(state)
        return self.free(x, y, theta, int(round(step)))

    def free(self, x: float, y: float, theta: float, step: int) -> bool:
        """``is_valid`` on numbers (beyond the horizon, where the cars' poses are unknown, no state is)."""
        if step >= self.table.shape[0]:
            return False
        return bool(car_free(x, y, theta, self.problem.packed, self.p, self.table[step], self.table.shape[1], 0.0,
                             self.settings.margin))


class SST(OMPLPlanner):
    """SST* on ``problem``: ``SST(problem, settings=SSTSettings(...)).plan()``.

    It drives random controls through the car model: it takes no policy and no steer.
    """

    name = "SST*"
    settings_type = SSTSettings

    def plan(self) -> PlanResult:
        pr, s = self.problem, self.settings
        s.check()
        started = time.perf_counter()
        lib = ompl()
        seed_ompl(lib, s.seed)
        car = CarSpace(pr, s)
        ob, oc = lib.base, lib.control
        setup = oc.SimpleSetup(car.si)
        start = car.state([*pr.start, 0.0])
        setup.setStartState(start)
        goal = _goal(lib, car, pr.goal, s.tolerance)
        setup.setGoal(goal)
        objective = _time_objective(lib, car)
        objective.setCostThreshold(ob.Cost(math.inf))  # any solution is good enough: stop at the first
        setup.setOptimizationObjective(objective)
        planner = oc.SST(car.si)
        planner.setSelectionRadius(s.selection_radius)
        planner.setPruningRadius(s.pruning_radius)
        planner.setGoalBias(s.goal_bias)
        setup.setPlanner(planner)
        bar = tqdm(desc=self.name, unit="sample", disable=not s.progress, leave=False)
        iterations = [0]

        def out_of_time() -> bool:
            return s.time_limit is not None and time.perf_counter() - started >= s.time_limit

        def stop() -> bool:  # OMPL asks once per iteration, before it samples
            if car.hit is not None or iterations[0] >= s.max_samples or out_of_time():
                return True
            iterations[0] += 1
            bar.update(1)
            car.new_motion()
            return False

        rejected: list[str] = []
        traj, why = None, "no plan within the sample limit"
        startable = car.is_valid(start())
        if not startable:  # the Problem checked the start without the margin
            why = f"the start lies within the margin ({s.margin} m) of a moving car"
        try:
            while startable and traj is None and not (iterations[0] >= s.max_samples or out_of_time()):
                setup.solve(ob.PlannerTerminationCondition(ob.PlannerTerminationConditionFn(stop)))
                candidates, crossed = [], car.hit is not None
                if crossed:  # a motion passed through the goal: its part up to there
                    legs = self._legs_to(car, setup, car.hit)
                    candidates += [legs] if legs is not None else []
                    car.hit = None
                if setup.haveExactSolutionPath():  # SST's own solution: a motion ended in the goal
                    candidates.append(_legs(setup.getSolutionPath(), car))
                    setup.getProblemDefinition().clearSolutionPaths()
                if not (candidates or crossed):
                    break
                for legs in candidates:
                    candidate = self._drive(car, legs)
                    result = verify_trajectory(candidate, pr, s.tolerance)
                    if result.ok:
                        traj, why = candidate, "reached the goal"
                        break
                    rejected.append(result.problems[0])  # go on growing the tree
        finally:
            bar.close()
        if traj is None and startable and out_of_time():
            why = "time budget spent"
        if rejected:
            why += f"; {len(rejected)} path{'s' if len(rejected) > 1 else ''} failed verification, the first: " \
                   f"{rejected[0]}"
        data = oc.PlannerData(car.si)
        setup.getPlannerData(data)
        common = dict(planner=self.name, samples=iterations[0], rollouts=car.propagations,
                      runtime=time.perf_counter() - started, tree=edges_of(lib, data, _xy))
        if traj is None:
            return PlanResult(success=False, trajectory=np.zeros((0, 8)), time_to_reach=None, message=why, **common)
        return PlanResult(success=True, trajectory=traj, time_to_reach=float(traj[-1, 0]),
                          message=f"{why} ({len(traj) - 1} steps, {iterations[0]} samples)", **common)

    @staticmethod
    def _legs_to(car: CarSpace, setup, hit: tuple) -> list[tuple] | None:
        """The legs (a, omega, steps, end state) from the root to the tree state a goal-crossing
        motion left from, then that motion's steps up to the goal (``hit``), from SST's tree
        (None if that state has left the tree)."""
        node, (a, omega), steps = hit
        data = car.lib.control.PlannerData(car.si)
        setup.getPlannerData(data)
        parents = car.lib.util.vectorUint()
        for vertex in range(data.numVertices()):  # a state may also be held by a copy outside the tree
            if car.read(data.getVertex(vertex).getState()) != node:
                continue
            legs = [(a, omega, steps, None)]
            while not data.isStartVertex(vertex):
                data.getIncomingEdges(vertex, parents)
                if len(parents) == 0:
                    break
                edge = data.getEdge(parents[0], vertex)
                control = edge.getControl()
                legs.append((control[0], control[1], int(round(edge.getDuration() / car.dt)),
                             car.read(data.getVertex(vertex).getState())))
                vertex = parents[0]
            if data.isStartVertex(vertex):
                return legs[::-1]
        return None

    def _drive(self, car: CarSpace, legs: list[tuple]) -> np.ndarray:
        """The legs' controls (a, omega) held over their steps from the start, through the car
        model: the trajectory rows (t, x, y, theta, v, gamma, a, omega). Its states are the tree's."""
        x, y, theta, v, gamma = (float(u) for u in self.problem.start)
        rows = []
        for a, omega, steps, end in legs:
            for _ in range(steps):
                rows.append((x, y, theta, v, gamma, a, omega))
                x, y, theta, v, gamma = car_step(x, y, theta, v, gamma, a, omega, car.p)
            if end is not None and (x, y, theta, v, gamma) != tuple(end[:5]):
                raise AssertionError("a control driven again did not end where SST's tree has it end")
        rows.append((x, y, theta, v, gamma, 0.0, 0.0))
        traj = np.array(rows)
        return np.column_stack([np.arange(len(traj)) * self.problem.dt, traj])


def _legs(path, car: CarSpace) -> list[tuple]:
    """The legs (a, omega, steps, end state) of an OMPL PathControl."""
    legs = []
    for i in range(path.getControlCount()):
        control = path.getControl(i)
        legs.append((control[0], control[1], int(round(path.getControlDuration(i) / car.dt)),
                     car.read(path.getState(i + 1))))
    return legs


def _xy(state) -> tuple[float, float]:
    return state[0].getX(), state[0].getY()


def _goal(lib, car: CarSpace, goal: np.ndarray, tolerance: tuple[float, float]):
    """The goal as OMPL's GoalState (so that goal biasing samples it) whose distance is the
    goal tolerance's: a state satisfies it within the position and heading tolerance."""

    class ToleranceGoal(lib.base.GoalState):
        def distanceGoal(self, state) -> float:  # noqa: N802 (OMPL's name)
            x, y, theta = state[0].getX(), state[0].getY(), state[0].getYaw()
            return goal_error(x, y, theta, goal, tolerance)

    region = ToleranceGoal(car.si)
    region.setState(car.state([*goal, 0.0]))
    region.setThreshold(1.0)
    return region


def _time_objective(lib, car: CarSpace):
    """Cost = time driven (the clock's steps times dt), so SST keeps the earliest arrivals."""
    ob = lib.base
    dt = car.dt

    class TimeDriven(ob.OptimizationObjective):
        def stateCost(self, state):  # noqa: N802 (OMPL's name)
            return ob.Cost(0.0)

        def motionCost(self, s1, s2):  # noqa: N802
            return ob.Cost((s2[2][0] - s1[2][0]) * dt)

    return TimeDriven(car.si)

