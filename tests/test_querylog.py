"""The logging steer (planners.querylog) and the shipped planner-query scenes."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import scenarios
from agents.policy import STATIC
from planners import Problem, plan
from planners.policy import policy_net
from planners.querylog import KINDS, QueryLog
from planners.search import SearchSettings
from planners.steer import OUTCOMES, RLSteer
from polamp_env.batched import BatchedParkingEnv
from scenarios.io import check_scene
from scenarios.scene import Box, NPCScript, Scene
from test_scenarios_checks import task_violations

# a wall between start and goal, 52 m apart: beyond D, so the tree grows and goal attempts come later
WALLED = Scene("walled", (70.0, 40.0), boxes=(Box(35.0, 20.0, 0.0, 8.0, 8.0),))
START, GOAL = [8.0, 20.0, 0.0], [60.0, 20.0, 0.0]
SETTINGS = SearchSettings()


@pytest.fixture(scope="module")
def net():
    return policy_net(STATIC)  # the mechanics, with the plain 49-input static-stage policy


class Spy(RLSteer):
    """RL-Steer that remembers what every call passed (the independent record of the calls)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.calls, self.holds = [], 0

    def steer(self, starts, first_steps, targets, tolerance=None, max_steps=None):
        segments = super().steer(starts, first_steps, targets, tolerance, max_steps)
        self.calls.append((np.array(starts).reshape(-1, 5), np.array(first_steps).reshape(-1),
                           np.array(targets).reshape(-1, 5), [s.outcome for s in segments]))
        return segments

    def hold(self, starts, first_steps, seconds):
        self.holds += 1
        return super().hold(starts, first_steps, seconds)


def logged(problem: Problem, net, planner: str, **settings):
    spy = Spy(net, problem, SETTINGS.tolerance, SETTINGS.steer_steps)
    log = QueryLog(spy, problem.goal)
    result = plan(problem, planner, steer=log, time_limit=None, **settings)
    return result, log, spy


@pytest.mark.parametrize("planner, samples", [("rrt", 40), ("astar", 15)])
def test_node_speed_makes_every_reached_node_a_stop(net, planner, samples):
    """With node_speed the extensions ask for it (the log's speed column) and every one that
    arrives ends that slow; the goal attempts keep the goal tolerance, any speed."""
    _, log, _ = logged(Problem(WALLED, START, GOAL), net, planner, seed=0, max_samples=samples, node_speed=0.5)
    t = log.table()
    goal, reached = t["kind"] == KINDS.index("goal"), t["outcome"] == OUTCOMES.index("reached")
    assert (t["tolerance"][~goal, 2] == 0.5).all() and np.isnan(t["tolerance"][goal, 2]).all()
    assert (reached & ~goal).sum() > 0 and (np.abs(t["end"][reached & ~goal, 3]) <= 0.5).all()


@pytest.mark.parametrize("planner, samples", [("rrt", 40), ("astar", 15)])
def test_log_records_exactly_the_calls_and_labels_kinds(net, planner, samples):
    problem = Problem(WALLED, START, GOAL)
    result, log, spy = logged(problem, net, planner, seed=0, max_samples=samples)
    t = log.table()
    assert len(log) == result.rollouts == spy.rollouts == sum(len(c[0]) for c in spy.calls) > 0
    np.testing.assert_array_equal(t["start"], np.concatenate([c[0] for c in spy.calls]))
    np.testing.assert_array_equal(t["first_step"], np.concatenate([c[1] for c in spy.calls]))
    np.testing.assert_array_equal(t["target"], np.concatenate([c[2] for c in spy.calls]))
    assert log.outcomes() == [o for c in spy.calls for o in c[3]]
    assert log.batches == len(spy.calls)
    # the label against the other signal: goal attempts pass the goal tolerance and its step
    # limit (the env's), extensions the node tolerance and node_steps
    goal = t["kind"] == KINDS.index("goal")
    assert goal.any() and (~goal).any()
    np.testing.assert_allclose(t["tolerance"][goal], np.tile([*SETTINGS.tolerance, np.nan], (goal.sum(), 1)))
    np.testing.assert_allclose(t["tolerance"][~goal],
                               np.tile([*SETTINGS.node_tolerance, np.nan], ((~goal).sum(), 1)))
    assert (t["max_steps"][goal] == -1).all() and (t["max_steps"][~goal] == SETTINGS.node_steps).all()
    np.testing.assert_array_equal(t["target"][goal], np.tile(problem.goal, (goal.sum(), 1)))
    # the root is 52 m away: the first queries are extensions from it, at rest, at step 0
    assert t["kind"][0] == KINDS.index("extension") and np.allclose(t["start"][0], problem.start)
    counts = log.counts()
    assert sum(sum(v.values()) for v in counts.values()) == len(log)
    assert counts["extension"]["reached"] > 0
    if planner == "astar":  # an A* expansion steers at most its 7 primitives in one batch
        assert np.bincount(t["batch"][~goal]).max() <= 7


def test_goal_within_reach_is_attempted_first_from_the_root(net):
    problem = Problem(WALLED, [40.0, 10.0, 0.0], [58.0, 10.0, 0.0])  # 18 m straight ahead: in D and the cone
    result, log, _ = logged(problem, net, "rrt", seed=0, max_samples=5)
    t = log.table()
    assert log.kinds()[0] == "goal" and np.allclose(t["start"][0], problem.start) and t["first_step"][0] == 0
    assert result.success and len(log) == 1 and log.outcomes() == ["reached"]


@pytest.mark.parametrize("planner", ["rrt", "astar"])
def test_injecting_the_log_leaves_the_plan_unchanged(net, planner):
    problem = Problem(WALLED, START, GOAL)
    plain = plan(problem, planner, net, seed=1, max_samples=60, time_limit=None)
    result, log, _ = logged(problem, net, planner, seed=1, max_samples=60)
    assert (result.success, result.samples, result.rollouts) == (plain.success, plain.samples, plain.rollouts)
    np.testing.assert_array_equal(result.trajectory, plain.trajectory)
    assert len(result.tree) == len(plain.tree)
    for a, b in zip(result.tree, plain.tree):
        np.testing.assert_array_equal(a, b)


def test_holds_pass_through_unlogged(net):
    npc = NPCScript([30.0, 32.0, -math.pi / 2, 0.0, 0.0], np.array([[1.0, 0.0], [0.0, 0.0], [-2.0, 0.0]]))
    problem = Problem(WALLED, [40.0, 10.0, 0.0], [58.0, 10.0, 0.0], npcs=(npc,))
    result, log, spy = logged(problem, net, "rrt+wait", seed=0, max_samples=3)
    assert spy.holds > 0
    assert len(log) == result.rollouts == sum(len(c[0]) for c in spy.calls)


def test_an_empty_log_has_empty_columns(net):
    log = QueryLog.for_problem(Problem(WALLED, START, GOAL), net)
    t = log.table()
    assert len(log) == 0 and t["start"].shape == (0, 5) and t["kind"].shape == (0,)
    assert log.counts() == {k: dict.fromkeys(OUTCOMES, 0) for k in KINDS}


def test_the_log_observes_the_problem_as_its_policy_was_trained():
    from agents.policy import DYNAMIC

    log = QueryLog.for_problem(Problem(WALLED, START, GOAL), DYNAMIC)  # a problem of the default env
    assert log.inner.problem.observation_space.shape == (39 + 10 + 2 * 39,)


def test_env_accepts_starts_in_motion():
    """Tree states are in motion: both envs start there (v and gamma kept), with one observation."""
    start, goal = [40.0, 10.0, 0.2, 3.6, 0.35], [50.0, 14.0, 0.6, 0.0, 0.0]
    env = gym.make("polamp-parking-v0", config={"scene": WALLED, "start": start, "goal": goal})
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(env.unwrapped.state, start)
    batched = BatchedParkingEnv(1, {"scene": WALLED, "start": start, "goal": goal})
    batched.reset(seed=0)
    np.testing.assert_allclose(batched.state[0], start)
    np.testing.assert_allclose(batched.observations()[0], obs, atol=1e-5)
    o1, *_ = env.step(np.array([0.0, 0.0]))
    o2, *_ = batched.step(np.array([[0.0, 0.0]]))
    np.testing.assert_allclose(o2[0], o1, atol=1e-5)
    assert env.unwrapped.state[3] == pytest.approx(3.6)  # no acceleration: the speed is kept


# ------------------------------------------------------------------ the shipped query scenes
TRAIN = ["map1-queries-train"] + [f"fragment{k}-queries-train" for k in range(12)]
VAL = [f"map{m}-window{k}-queries-val" for m in (2, 3) for k in range(6)]
SIZES = {"map1-queries-train": 1200, **{f"fragment{k}-queries-train": 150 for k in range(12)}}


@pytest.mark.parametrize("name", TRAIN + VAL)
def test_query_scene_loads_and_passes_the_checks(name):
    scene = scenarios.load(name)  # read() validates: check_scene
    check_scene(scene)
    meta = scene.meta
    source = scenarios.load(meta["from_scene"])
    assert scene.size == source.size and scene.box_array().tolist() == source.box_array().tolist()
    assert len(scene.tasks) == SIZES.get(name, 20)
    q = meta["queries"]
    assert all(len(v) == len(scene.tasks) for v in q.values())
    assert set(q["kind"]) <= set(KINDS) and set(q["outcome"]) <= set(OUTCOMES)
    assert sum(meta["kept_by_cell"].values()) == len(scene.tasks)
    assert meta["dropped"]["count"] == sum(meta["dropped"]["reasons"].values())
    assert meta["dropped"]["examined"] == meta["dropped"]["count"] + len(scene.tasks)
    failed = sum(o != "reached" for o in q["outcome"])
    assert failed <= len(scene.tasks) // 2 + 1  # failures over-weighted, not kept alone
    assert "extension" in q["kind"]
    stride = 1 if name in VAL else 10  # the independent shapely check (every 10th train task: speed)
    for task in scene.tasks[::stride]:
        assert task_violations(scene, task) == []
        assert not task.npcs
    batched = BatchedParkingEnv(len(scene.tasks), {"scene": scene, "task_index": None})
    for j, task in enumerate(scene.tasks):
        batched.reset_one(j, task, 0)  # raises on a start or goal the env refuses


def test_query_sets_mix_kinds_and_moving_starts():
    scenes = [scenarios.load(n) for n in TRAIN]
    kinds = [k for s in scenes for k in s.meta["queries"]["kind"]]
    outcomes = [o for s in scenes for o in s.meta["queries"]["outcome"]]
    assert 0.3 <= kinds.count("goal") / len(kinds) <= 0.6
    assert 0.45 <= sum(o != "reached" for o in outcomes) / len(outcomes) <= 0.55
    speeds = np.array([t.start[3] for s in scenes for t in s.tasks])
    assert (speeds > 0.5).mean() > 0.3 and speeds.max() <= 4.0
    assert sum(len(scenarios.load(n).tasks) for n in VAL) == 240
