"""The map's cost-to-go (``planners.cost_to_go``), the heuristic of both lattice planners: on open
ground against OMPL's Dubins distance (a second implementation of the forward car's shortest
path), hand-checked cases, a walled-off goal, and POLAMP-A*'s use of it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planners.cost_to_go import CostToGo
from planners.problem import Problem
from scenarios.scene import Box, Scene

OPEN = Scene("open", (100.0, 60.0))
GOAL = np.array([50.0, 30.0, 0.0, 0.0, 0.0])
# the goal in a closed pen of boxes
PEN = Scene("pen", (70.0, 40.0), boxes=(Box(60.0, 24.0, 0.0, 10.0, 1.0), Box(60.0, 16.0, 0.0, 10.0, 1.0),
                                        Box(55.5, 20.0, 0.0, 1.0, 7.0), Box(64.5, 20.0, 0.0, 1.0, 7.0)))


@pytest.fixture(scope="module")
def open_cost():
    problem = Problem(OPEN, [10.0, 30.0, 0.0], GOAL)
    return problem, CostToGo(problem, problem.goal)


def test_straight_behind_the_goal_it_is_the_distance(open_cost):
    _, cost = open_cost
    for d in (5.0, 12.0, 25.0):
        got = cost.metres(np.array([GOAL[0] - d, GOAL[1], 0.0]))[0]
        assert got == pytest.approx(d, abs=1.5)  # cells of 1 m and arcs of 1.5 m


def test_it_knows_from_which_side_the_goal_is_entered(open_cost):
    """Ahead of the goal and facing its way, a forward car must turn a full loop first: at least
    a circle of the least radius R (here 4.33 m) more than the straight line from behind."""
    problem, cost = open_cost
    radius = problem.car.wheelbase / math.tan(problem.limits.gamma_max)
    ahead = cost.metres(np.array([GOAL[0] + 5.0, GOAL[1], 0.0]))[0]
    behind = cost.metres(np.array([GOAL[0] - 5.0, GOAL[1], 0.0]))[0]
    assert ahead > behind + 2 * math.pi * radius - 3.0
    facing = cost.metres(np.array([GOAL[0] + 10.0, GOAL[1], math.pi]))[0]  # ahead, facing the goal
    assert facing > 10.0  # it must pass the goal and come back around


def test_it_follows_the_dubins_distance_on_open_ground(open_cost):
    """Forward arcs at curvatures 0, 1/(2R) and 1/R on 1 m x 15 deg cells against OMPL's exact
    Dubins distance at radius R, over 200 random poses 8 m or more from the goal: the median
    within 0-20 % above it, 90 % of them within -10 / +35 %. (Single poses stray further where
    the Dubins distance jumps: one a cell away from needing a full loop.)"""
    ompl = pytest.importorskip("planners.baselines.ompl_support").ompl()
    problem, cost = open_cost
    radius = problem.car.wheelbase / math.tan(problem.limits.gamma_max)
    space = ompl.base.DubinsStateSpace(radius)
    a, b = ompl.base.State(space), ompl.base.State(space)
    rng = np.random.default_rng(3)
    ratios = []
    while len(ratios) < 200:
        x, y = rng.uniform(25.0, 75.0), rng.uniform(15.0, 45.0)
        if math.hypot(x - GOAL[0], y - GOAL[1]) < 8.0:
            continue
        heading = rng.uniform(-math.pi, math.pi)
        for state, (px, py, yaw) in ((a, (x, y, heading)), (b, GOAL[:3])):
            state().setX(px)
            state().setY(py)
            state().setYaw(yaw)
        ratios.append(cost.metres(np.array([x, y, heading]))[0] / space.distance(a(), b()))
    low, median, high = np.percentile(ratios, [5, 50, 95])
    assert 1.0 <= median <= 1.2
    assert low >= 0.9 and high <= 1.35


def test_a_walled_off_goal_cannot_be_reached_from_outside():
    goal = [60.0, 20.0, 0.0]
    problem = Problem(PEN, [10.0, 20.0, 0.0], goal)
    cost = CostToGo(problem, problem.goal)
    outside = np.array([[10.0, 20.0, 0.0], [40.0, 30.0, 1.0], [30.0, 5.0, -2.0]])
    assert np.all(np.isinf(cost.metres(outside)))
    assert math.isfinite(cost.metres(np.array([58.0, 20.0, 0.0]))[0])  # inside the pen, behind the goal


def test_polamp_astar_drops_what_the_map_says_cannot_reach_the_goal():
    """With the map heuristic every successor of a start outside the pen is dropped: the search
    empties at once; with the straight-line one it expands to its limit."""
    from planners import plan  # the policy loads with the planners

    problem = Problem(PEN, [10.0, 20.0, 0.0], [60.0, 20.0, 0.0])
    mapped = plan(problem, "astar", max_samples=30, time_limit=120.0)
    assert not mapped.success and "ran out of states" in mapped.message
    assert mapped.samples <= 7  # one expansion: the start's primitives
    straight = plan(problem, "astar", heuristic="euclidean", max_samples=30, time_limit=120.0)
    assert not straight.success and straight.samples > 7


def test_without_turning_it_is_the_map_distance(open_cost):
    """For a car that may reverse: no turning-aware part, so ahead of the goal and facing away
    costs what behind it and facing it does (the body centre's grid distance)."""
    problem, _ = open_cost
    cost = CostToGo(problem, problem.goal, turning=False)
    ahead = cost.metres(np.array([GOAL[0] + 10.0, GOAL[1], 0.0]))[0]
    behind = cost.metres(np.array([GOAL[0] - 10.0, GOAL[1], 0.0]))[0]
    assert ahead == pytest.approx(10.0, abs=1.0) and behind == pytest.approx(10.0, abs=1.0)
