"""A*-CMP (the paper's strongest baseline) on small hand-checked scenes, its settings and bad
input, and ``solve_local``, the expert interface for behaviour cloning."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import Polygon

from planners import PlanningError, Problem, plan
from planners.baselines.astar_cmp import AStarCMP, CMPSettings, LocalPlan, solve_local
from planners.search import verify_trajectory
from planners.verify import verify
from polamp_env import core
from scenarios.kinematics import box_corners, footprint
from scenarios.scene import Box, NPCScript, Scene

OPEN = Scene("open", (60.0, 30.0))
# a 6 m wide corridor (y 7-13) between two walls, x 20-40; start below it, goal above it
CORRIDOR = Scene("corridor", (60.0, 20.0), boxes=(Box(30.0, 3.5, 0.0, 20.0, 7.0), Box(30.0, 16.5, 0.0, 20.0, 7.0)))
# a 5 m lane (y 12.5-17.5) walled on both sides, crossed by a street (x 24-32)
CROSSROADS = Scene("crossroads", (60.0, 30.0), boxes=(
    Box(12.0, 6.25, 0.0, 24.0, 12.5), Box(46.0, 6.25, 0.0, 28.0, 12.5),
    Box(12.0, 23.75, 0.0, 24.0, 12.5), Box(46.0, 23.75, 0.0, 28.0, 12.5)))
# a car drives north up the street (body x 27-29) at 1.5 m/s, rear axle at y = 3.35 + 1.5 t. Its
# body (y - 0.65 to y + 3.15) leaves no 2 m gap in the lane while 12.35 < y < 15.15, i.e. for t in
# (6.0, 7.87) s; a robot driving the lane at once has its front at x = 27 at about 5.1 s and is
# clear of x = 29 at about 6.6 s, so it must hold back
CROSSER = NPCScript(np.array([28.0, 3.35, math.pi / 2, 1.5, 0.0]), np.zeros((1, 2)))
PEN = Scene("pen", (70.0, 40.0), boxes=(Box(60.0, 24.0, 0.0, 10.0, 1.0), Box(60.0, 16.0, 0.0, 10.0, 1.0),
                                        Box(55.5, 20.0, 0.0, 1.0, 7.0), Box(64.5, 20.0, 0.0, 1.0, 7.0)))


def body(state, car) -> Polygon:
    return Polygon(footprint(state, car))


def npc_body(pose, car) -> Polygon:
    return Polygon(box_corners(pose[0], pose[1], pose[2], car.length, car.width))


def check_plan(problem: Problem, traj: np.ndarray) -> None:
    """What every returned plan must be: verified, from the start, ending in the tolerance, its
    rows the controls' own rollout through core.step_into, and off every NPC at every stamp."""
    assert verify_trajectory(traj, problem).ok
    np.testing.assert_array_equal(traj[0, 1:6], problem.start)
    assert math.hypot(*(traj[-1, 1:3] - problem.goal[:2])) <= 0.5
    assert abs((traj[-1, 3] - problem.goal[2] + math.pi) % (2 * math.pi) - math.pi) <= math.pi / 18
    replay_exactly(traj[:, 1:6], traj[:-1, 6:8], problem.params)
    if len(problem.npcs):
        steps = np.rint(traj[:, 0] / problem.dt).astype(int)
        poses = problem.npc_poses_at_steps(steps)
        for k, state in enumerate(traj[:, 1:6]):
            assert all(not body(state, problem.car).intersects(npc_body(p[k], problem.car)) for p in poses)


def replay_exactly(states: np.ndarray, controls: np.ndarray, params: np.ndarray) -> None:
    """The controls, one step at a time through core.step_into, give exactly the states."""
    state, out, wanted = states[:1].copy(), np.empty((1, 5)), np.empty((1, 2))
    for k, (a, omega) in enumerate(controls):
        core.step_into(state, np.array([a]), np.array([omega]), params, out, wanted)
        np.testing.assert_array_equal(out[0], states[k + 1])
        assert np.all(np.abs(wanted[0] - out[0, 3:]) < 1e-9)  # no control was clipped
        state = out.copy()


# --------------------------------------------------------------------- plans
def test_it_passes_a_corridor():
    problem = Problem(CORRIDOR, [4.0, 5.0, 0.0], [56.0, 15.0, 0.0])
    result = plan(problem, "astar-cmp")
    assert result.success and result.planner == "A*-CMP", result.message
    check_plan(problem, result.trajectory)
    inside = result.trajectory[(result.trajectory[:, 1] > 21) & (result.trajectory[:, 1] < 38)]
    assert len(inside) and np.all(np.abs(inside[:, 2] - 10.0) < 2.0)  # through the corridor, not around it
    assert result.time_to_reach >= 52 / 4.0  # no faster than v_max allows
    assert result.samples > 0 and result.rollouts >= result.samples and result.runtime > 0
    assert len(result.tree) > 0 and result.tree[0].shape == (2, 2)


def test_it_waits_for_a_crossing_car():
    """In the walled lane the robot can only let the crossing car pass: a plan that drives on
    at once hits it (hand-timed above), A*-CMP's plan is verified, misses it and is later."""
    free = Problem(CROSSROADS, [4.0, 15.0, 0.0], [54.0, 15.0, 0.0])
    problem = Problem(CROSSROADS, [4.0, 15.0, 0.0], [54.0, 15.0, 0.0], (CROSSER,))
    at_once = plan(free, "astar-cmp")
    assert at_once.success
    assert not verify_trajectory(at_once.trajectory, problem).ok  # driving on would hit the car
    result = plan(problem, "astar-cmp")
    assert result.success, result.message
    check_plan(problem, result.trajectory)
    traj = result.trajectory
    front = traj[:, 1] + (problem.car.length - problem.car.rear_overhang) * np.cos(traj[:, 3])
    blocked = (traj[:, 0] >= 6.1) & (traj[:, 0] <= 7.8)  # it cannot be past x = 29 by then (22.8 m at most)
    assert np.all(front[blocked] < 27.0)  # held back while the car filled the lane
    assert result.time_to_reach > at_once.time_to_reach


def test_it_avoids_a_crossing_car_in_the_open():
    problem = Problem(OPEN, [5.0, 15.0, 0.0], [50.0, 15.0, 0.0],
                      (NPCScript(np.array([28.0, 2.05, math.pi / 2, 2.0, 0.0]), np.zeros((1, 2))),))
    at_once = plan(Problem(OPEN, [5.0, 15.0, 0.0], [50.0, 15.0, 0.0]), "astar-cmp")
    assert not verify_trajectory(at_once.trajectory, problem).ok
    result = plan(problem, "astar-cmp")
    assert result.success, result.message
    check_plan(problem, result.trajectory)


def test_a_goal_it_cannot_reach_is_a_clean_no_plan():
    """The goal sits in a closed pen of boxes: refused at once, by the map's distance field."""
    problem = Problem(PEN, [8.0, 20.0, 0.0], [58.5, 20.0, 0.0])
    result = plan(problem, "astar-cmp", time_limit=10)
    assert not result.success and result.time_to_reach is None
    assert result.trajectory.shape == (0, 8)
    assert "cannot be reached" in result.message and result.runtime < 5


def test_a_spent_budget_is_a_clean_no_plan():
    result = plan(Problem(OPEN, [5.0, 15.0, 0.0], [50.0, 15.0, 0.0]), "astar-cmp", time_limit=0)
    assert not result.success and "time budget" in result.message and len(result.trajectory) == 0
    result = plan(Problem(CORRIDOR, [4.0, 5.0, 0.0], [56.0, 15.0, 0.0]), "astar-cmp", max_samples=1)
    assert not result.success and "sample limit" in result.message


def test_plans_are_deterministic_and_the_seed_is_taken():
    problem = Problem(CORRIDOR, [4.0, 5.0, 0.0], [56.0, 15.0, 0.0])
    a, b = plan(problem, "astar-cmp", seed=0), plan(problem, "astar-cmp", seed=3)
    np.testing.assert_array_equal(a.trajectory, b.trajectory)
    assert a.samples == b.samples


def test_primitives_follow_the_settings():
    """With one steering angle (straight) and only +5 m/s^2 the plan is a straight run at top speed."""
    problem = Problem(OPEN, [5.0, 15.0, 0.0], [45.0, 15.0, 0.0])
    result = plan(problem, "astar-cmp", n_steering=1, accelerations=(5.0,), approach_speeds=(4.0,))
    assert result.success, result.message
    traj = result.trajectory
    np.testing.assert_allclose(traj[:, 2], 15.0, atol=1e-9)
    assert traj[:, 4].max() == pytest.approx(4.0) and np.all(np.diff(traj[:, 4]) >= -1e-12)
    # 1.8 m in the 0.8 s to 4 m/s, then 0.4 m a step until within 0.5 m of the goal: 8 + 95 steps
    assert result.time_to_reach == pytest.approx(10.3)


# ----------------------------------------------------------------- bad input
def test_bad_states_are_the_problems_errors():
    with pytest.raises(PlanningError, match="start .* inside an obstacle"):
        plan(Problem(CORRIDOR, [30.0, 3.0, 0.0], [56.0, 15.0, 0.0]), "astar-cmp")
    with pytest.raises(PlanningError, match="goal .* inside an obstacle"):
        Problem(CORRIDOR, [4.0, 5.0, 0.0], [30.0, 17.0, 0.0])
    with pytest.raises(PlanningError, match="start must be"):
        Problem(OPEN, [1.0, 2.0], [50.0, 15.0, 0.0])
    with pytest.raises(PlanningError, match="finite"):
        Problem(OPEN, [5.0, 15.0, 0.0], [np.nan, 15.0, 0.0])
    with pytest.raises(PlanningError, match="moving car"):
        Problem(OPEN, CROSSER.state, [50.0, 15.0, 0.0], (CROSSER,))


@pytest.mark.parametrize("name, value", [
    ("wait", -2), ("max_samples", -5), ("max_samples", 2.5), ("seed", -1), ("tolerance", (0.0, 0.1)),
    ("time_limit", -1), ("goal_distance", math.inf), ("n_steering", 0), ("horizon", 0.0), ("epsilon", -1.0),
    ("cell", 0.0), ("heading_cell", math.nan), ("margin", -0.1), ("accelerations", ()),
    ("accelerations", (1.0, math.nan)), ("lookaheads", (0.0,)), ("approach_speeds", (-1.0,)),
    ("heuristic_headings", 0), ("truncate", -1.0), ("progress", 1)])
def test_a_bad_setting_is_refused(name, value):
    with pytest.raises(PlanningError, match=f"^{name} must be .*, got "):
        plan(Problem(OPEN, [5.0, 15.0, 0.0], [50.0, 15.0, 0.0]), "astar-cmp", **{name: value})


def test_the_messages_are_the_polamp_planners():
    problem = Problem(OPEN, [5.0, 15.0, 0.0], [50.0, 15.0, 0.0])
    for setting, message in [({"max_samples": -5}, "max_samples must be a whole number >= 0, got -5"),
                             ({"wait": -2}, "wait must be a number of seconds >= 0 (0: never stand still), got -2")]:
        with pytest.raises(PlanningError) as caught:
            plan(problem, "astar-cmp", **setting)
        assert str(caught.value) == message
    with pytest.raises(PlanningError, match=r"unknown setting 'n_neighbors' for astar-cmp; its settings are .*"
                                            r"accelerations"):
        plan(problem, "astar-cmp", n_neighbors=3)
    with pytest.raises(PlanningError, match=r"unknown settings 'colour', 'size' for astar-cmp"):
        plan(problem, "astar-cmp", size=1, colour="red")
    with pytest.raises(PlanningError, match="drives its own motion primitives; it takes no steer"):
        plan(problem, "astar-cmp", steer=object())
    with pytest.raises(PlanningError, match="takes CMPSettings"):
        AStarCMP(problem, settings=object())


def test_the_cli_knows_it_and_refuses_its_bad_settings(tmp_path, capsys):
    from polamp.cli import main

    assert main(["plan", "--planner", "astar-cmp", "--max-samples", "-5", "--out", str(tmp_path / "p")]) == 2
    assert "max_samples must be a whole number >= 0, got -5" in capsys.readouterr().err


# ------------------------------------------------------- the expert interface
def test_solve_local_controls_reproduce_its_states_exactly():
    """From a moving, steering state at step 37 of the NPC clock, among the crossing car."""
    problem = Problem(OPEN, [5.0, 15.0, 0.0], [50.0, 15.0, 0.0],
                      (NPCScript(np.array([28.0, 2.05, math.pi / 2, 2.0, 0.0]), np.zeros((1, 2))),))
    start, target = np.array([12.0, 14.0, 0.1, 2.0, 0.2]), np.array([40.0, 18.0, 0.3])
    local = solve_local(problem, start, 37, target, tolerance=(0.3, math.pi / 18), time_limit=10)
    assert isinstance(local, LocalPlan) and local.first_step == 37
    assert local.states.shape == (len(local.controls) + 1, 5) and local.controls.shape[1] == 2
    np.testing.assert_array_equal(local.states[0], start)
    replay_exactly(local.states, local.controls, problem.params)
    assert math.hypot(*(local.states[-1, :2] - target[:2])) <= 0.3
    assert abs((local.states[-1, 2] - target[2] + math.pi) % (2 * math.pi) - math.pi) <= math.pi / 18
    traj = np.column_stack([(37 + np.arange(len(local.states))) * problem.dt, local.states,
                            np.vstack([local.controls, np.zeros((1, 2))])])
    npcs = problem.npc_poses_at_steps(37 + np.arange(len(traj)))
    checked = verify(traj, problem.size, problem.scene.box_array(), npcs, np.r_[target, 0, 0], problem.car,
                     problem.limits, start, (0.3, math.pi / 18))
    assert checked.ok, checked.problems


def test_solve_local_can_match_the_targets_speed():
    problem = Problem(OPEN, [5.0, 15.0, 0.0], [50.0, 15.0, 0.0])
    local = solve_local(problem, [8.0, 15.0, 0.0, 3.0, 0.0], 0, [30.0, 20.0, 0.0, 0.0, 0.0],
                        tolerance=(0.3, math.pi / 18, 0.2))
    assert local is not None
    assert local.states[-1, 3] <= 0.2
    replay_exactly(local.states, local.controls, problem.params)


def test_solve_local_sees_the_npcs_at_its_own_clock():
    """In the crossroads the crossing car is in the lane from 5 s to 8.9 s: from the start at
    step 0 the robot must hold back, from step 100 (10 s) it drives straight through."""
    problem = Problem(CROSSROADS, [4.0, 15.0, 0.0], [54.0, 15.0, 0.0], (CROSSER,))
    early = solve_local(problem, problem.start, 0, problem.goal)
    late = solve_local(problem, problem.start, 100, problem.goal)
    assert early is not None and late is not None
    assert len(late.controls) < len(early.controls)


def test_solve_local_gives_none_when_it_cannot():
    problem = Problem(PEN, [8.0, 20.0, 0.0], [30.0, 20.0, 0.0])
    assert solve_local(problem, problem.start, 0, [58.5, 20.0, 0.0]) is None
    assert solve_local(problem, problem.start, 0, [40.0, 20.0, 0.0], time_limit=0) is None


def test_solve_local_refuses_bad_input():
    problem = Problem(CROSSROADS, [4.0, 15.0, 0.0], [54.0, 15.0, 0.0], (CROSSER,))
    goal = problem.goal
    with pytest.raises(PlanningError, match=r"the start \[12.0, 5.0, 0.0\] puts the car inside an obstacle"):
        solve_local(problem, [12.0, 5.0, 0.0], 0, goal)
    with pytest.raises(PlanningError, match="the target .* inside an obstacle"):
        solve_local(problem, problem.start, 0, [12.0, 5.0, 0.0])
    on_car = problem.traffic.states_at_step(60)[0]  # where the crossing car is at 6 s
    with pytest.raises(PlanningError, match="on a moving car at step 60"):
        solve_local(problem, on_car, 60, goal)
    assert solve_local(problem, [4.0, 15.0, 0.0], 60, goal) is not None
    with pytest.raises(PlanningError, match="the start must be"):
        solve_local(problem, [1.0, 2.0], 0, goal)
    with pytest.raises(PlanningError, match="the target must be finite"):
        solve_local(problem, problem.start, 0, [np.inf, 15.0, 0.0])
    with pytest.raises(PlanningError, match="speed and steering must lie within"):
        solve_local(problem, [4.0, 15.0, 0.0, 9.0, 0.0], 0, goal)
    with pytest.raises(PlanningError, match="first_step must be a whole number"):
        solve_local(problem, problem.start, -1, goal)
    with pytest.raises(PlanningError, match="first_step must be a whole number"):
        solve_local(problem, problem.start, 1.5, goal)
    with pytest.raises(PlanningError, match="^tolerance must be"):
        solve_local(problem, problem.start, 0, goal, tolerance=(0.3,))
    with pytest.raises(PlanningError, match=r"unknown setting 'n_neighbors' for solve_local"):
        solve_local(problem, problem.start, 0, goal, n_neighbors=3)
    with pytest.raises(PlanningError, match="^margin must be"):
        solve_local(problem, problem.start, 0, goal, margin=-1.0)


def test_settings_are_checked_when_made():
    with pytest.raises(PlanningError, match="^horizon must be"):
        CMPSettings(horizon=-1)
    assert CMPSettings().n_steering == 7 and CMPSettings().accelerations == (-5.0, 0.0, 5.0)


def test_a_path_the_verifier_rejects_is_pruned_not_returned():
    """The search plans blind to a box (on the open map) while the verifier checks the map with
    it: every path through the box is rejected and its first faulty edge pruned with its
    subtree, until a path around the box passes."""
    from planners.baselines.astar_cmp import _Lattice

    start, goal = [5.0, 15.0, 0.0], [50.0, 15.0, 0.0]
    walled = Problem(Scene("walled", (60.0, 30.0), boxes=(Box(25.0, 15.0, 0.0, 4.0, 4.0),)), start, goal)
    blind = Problem(OPEN, start, goal)
    lattice = _Lattice(blind, CMPSettings(time_limit=30), blind.start, 0, blind.goal, (0.5, math.pi / 18))
    lattice._verify = lambda traj: verify_trajectory(traj, walled)
    traj, why = lattice.run()
    assert traj is not None, why
    assert verify_trajectory(traj, walled).ok
    assert lattice.rejected and all("static box 0" in r for r in lattice.rejected)
    assert not lattice.alive[:lattice.size].all()
