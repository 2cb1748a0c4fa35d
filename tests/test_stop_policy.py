"""A stop policy (``plan(..., stop_policy=...)``): every extension steered twice, once by the
search's policy at any speed and once by the stop policy to a stop, both arrivals in the tree;
the goal attempted by both; what is refused and why."""

from __future__ import annotations

import numpy as np
import pytest

from agents.policy import DYNAMIC, REVERSE, SHIPPED, STATIC
from planners import plan, settings_for
from planners.astar import POLAMPAStar
from planners.policy import policy_net
from planners.problem import PlanningError, Problem
from planners.querylog import QueryLog
from planners.rrt import POLAMPRRT
from planners.search import verify_trajectory
from planners.steer import COLLISION, OUTCOMES, RLSteer, Segment
from scenarios.scene import Box, Scene

WALLED = Scene("walled", (70.0, 40.0), boxes=(Box(35.0, 20.0, 0.0, 8.0, 8.0),))
START, GOAL = [8.0, 20.0, 0.0], [60.0, 20.0, 0.0]  # beyond D: the tree must grow


@pytest.fixture(scope="module")
def nets():
    return policy_net(STATIC), policy_net(SHIPPED)


def logged(search_type, problem, nets, **settings):
    """A search whose two steers are logged: (search, its policy's log, its stop policy's log)."""
    s = settings_for("rrt" if search_type is POLAMPRRT else "astar", seed=0, time_limit=None, node_speed=0.5,
                     **settings)
    moving = QueryLog(RLSteer(nets[0], problem, s.tolerance, s.steer_steps), problem.goal)
    stops = QueryLog(RLSteer(nets[1], problem, s.tolerance, s.steer_steps), problem.goal)
    return search_type(problem, None, s, steer=moving, stop_steer=stops), moving, stops


@pytest.mark.parametrize("search_type, samples", [(POLAMPRRT, 300), (POLAMPAStar, 200)], ids=["rrt", "astar"])
def test_every_extension_is_steered_by_both_and_both_arrivals_join_the_tree(nets, search_type, samples):
    problem = Problem(WALLED, START, GOAL)
    search, moving, stops = logged(search_type, problem, nets, max_samples=samples)
    result = search.plan()
    assert result.success, result.message
    assert verify_trajectory(result.trajectory, problem).ok
    mine, theirs = moving.table(), stops.table()
    ext_mine, ext_theirs = mine["kind"] == 0, theirs["kind"] == 0
    # the same candidates, from the same starts to the same targets, in the same order
    np.testing.assert_array_equal(mine["start"][ext_mine], theirs["start"][ext_theirs])
    np.testing.assert_array_equal(mine["target"][ext_mine], theirs["target"][ext_theirs])
    assert np.isnan(mine["tolerance"][ext_mine, 2]).all()  # the search's policy: at any speed
    assert (theirs["tolerance"][ext_theirs, 2] == 0.5).all()  # the stop policy: at most node_speed
    speeds = search.tree.states[1:search.tree.size, 3]
    reached = int((mine["outcome"][ext_mine] == 0).sum() + (theirs["outcome"][ext_theirs] == 0).sum())
    assert len(speeds) == reached  # every arrival of either is a node
    assert (speeds == 0.0).sum() == int((theirs["outcome"][ext_theirs] == 0).sum())  # the stop policy's at rest
    assert (np.abs(speeds) > 0.5).sum() > 0  # and the moving ones drive on at speed


class NoGoals:
    """A steer whose goal attempts all fail (collision); its extensions are its inner steer's."""

    def __init__(self, inner, goal) -> None:
        self.inner, self.goal = inner, np.asarray(goal, dtype=float)

    @property
    def rollouts(self) -> int:
        return self.inner.rollouts

    def steer(self, starts, first_steps, targets, tolerance=None, max_steps=None):
        segments = self.inner.steer(starts, first_steps, targets, tolerance, max_steps)
        return [Segment(s.states, s.controls, s.first_step, OUTCOMES[COLLISION]) if np.array_equal(t, self.goal) else s
                for s, t in zip(segments, targets)]

    def hold(self, starts, first_steps, seconds):
        return self.inner.hold(starts, first_steps, seconds)


def test_the_goal_is_attempted_by_the_stop_policy_too(nets):
    """Where the search's policy fails every goal attempt, the stop policy attempts the goal from
    the same nodes, and the plan comes from one of its attempts."""
    problem = Problem(WALLED, START, GOAL)
    s = settings_for("rrt", seed=0, time_limit=None, node_speed=0.5, max_samples=300)
    moving = QueryLog(NoGoals(RLSteer(nets[0], problem, s.tolerance, s.steer_steps), problem.goal), problem.goal)
    stops = QueryLog(RLSteer(nets[1], problem, s.tolerance, s.steer_steps), problem.goal)
    result = POLAMPRRT(problem, None, s, steer=moving, stop_steer=stops).plan()
    assert result.success, result.message
    mine, theirs = moving.table(), stops.table()
    goal_mine, goal_theirs = mine["start"][mine["kind"] == 1], theirs["start"][theirs["kind"] == 1]
    assert len(goal_mine) == len(goal_theirs) > 0
    np.testing.assert_array_equal(goal_mine, goal_theirs)
    assert (mine["outcome"][mine["kind"] == 1] == COLLISION).all()  # so the plan's last edge is the stop policy's
    arrivals = theirs["end"][(theirs["kind"] == 1) & (theirs["outcome"] == 0)]
    assert np.isclose(arrivals, result.trajectory[-1, 1:6], rtol=0, atol=1e-9).all(axis=1).any()


def test_a_stop_policy_is_refused_where_it_cannot_serve(nets):
    problem = Problem(WALLED, START, GOAL)
    static = nets[0]
    with pytest.raises(PlanningError, match="set node_speed"):
        plan(problem, "rrt", static, stop_policy=static)
    with pytest.raises(PlanningError, match="rrt-es takes no stop policy"):
        plan(problem, "rrt-es", None, stop_policy=static, node_speed=0.5)
    with pytest.raises(PlanningError, match="not both"):
        POLAMPRRT(problem, static, settings_for("rrt", node_speed=0.5), stop_policy=static,
                  stop_steer=RLSteer(static, problem))
    with pytest.raises(PlanningError, match="reverse"):  # a stop policy of the other gear
        plan(problem, "rrt", static, stop_policy=REVERSE, node_speed=0.5)
    with pytest.raises(PlanningError, match="observe the scene alike"):  # the predictive lidar's policy
        plan(problem, "rrt", static, stop_policy=DYNAMIC, node_speed=0.5)
    with pytest.raises(PlanningError, match="PPO"):
        plan(problem, "rrt", static, stop_policy=object(), node_speed=0.5)


def test_polamp_plan_refuses_a_stop_checkpoint_without_node_speed(tmp_path, capsys):
    from polamp.cli import main

    assert main(["plan", "--static", "--map", "map1", "--stop-checkpoint", str(STATIC), "--out",
                 str(tmp_path / "p")]) == 2
    assert "set node_speed" in capsys.readouterr().err
    assert main(["plan", "--planner", "astar-cmp", "--static", "--stop-checkpoint", str(STATIC),
                 "--out", str(tmp_path / "p")]) == 2
    assert "astar-cmp takes no stop policy" in capsys.readouterr().err
