"""The planner registry and ``prepare``: what a planner can do is read from its declaration, a
query is refused before any search (without a scene too, as the sweeps check each planner), and
a prepared query plans as ``plan`` does; ``polamp plan --no-video`` prints its compile time apart."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agents.policy import DYNAMIC, STATIC
from planners import PLANNERS, PlanningError, plan, policy_net, prepare


def test_each_capability_is_read_from_the_declaration():
    assert [n for n, s in PLANNERS.items() if s.stops] == ["rrt", "astar", "rrt+wait", "astar+wait"]
    assert [n for n, s in PLANNERS.items() if not s.reverses] == ["rrt-es", "rrt-dwa", "sst", "rrtx-dubins"]
    assert PLANNERS["astar-cmp"].takes_policy and not PLANNERS["astar-cmp"].steers_with_policy
    assert PLANNERS["rl-rrt"].policy == "ddpg" and PLANNERS["rrt"].policy == "ppo"
    assert PLANNERS["rrt+wait"].make_settings().wait == 2.0 and PLANNERS["rrt"].make_settings().wait == 0.0


def test_prepare_refuses_without_a_scene_what_a_search_would_refuse():
    with pytest.raises(PlanningError, match="rrt-es drives forward only; reverse gear is planned by rrt, astar"):
        prepare("rrt-es", reverse=True)
    with pytest.raises(PlanningError, match="RL-RRT steers with a DDPG policy and none ships with the package"):
        prepare("rl-rrt")
    with pytest.raises(PlanningError, match="astar-cmp takes no stop policy; rrt, astar, rrt\\+wait, astar\\+wait do"):
        prepare("astar-cmp", stop_policy=STATIC)
    with pytest.raises(PlanningError, match="sst steers with its own controller; it takes no policy, got str"):
        prepare("sst", policy=str(STATIC))
    with pytest.raises(PlanningError, match="trained forward-only"):
        prepare("rrt", policy=STATIC, reverse=True)
    query = prepare("astar-cmp", policy=STATIC, reverse=True)  # checked, then ignored
    assert query.problem is None and query.policy is None and query.settings.tolerance == (0.5, np.pi / 18)


def test_a_prepared_query_plans_as_plan_does():
    """A scene's problem is built as its policy observes it (the moving-car policy's predictive
    lidar), and running the query gives plan's trajectory on that problem."""
    query = prepare("rrt", "map1", 0, policy=DYNAMIC, max_samples=20, time_limit=None)
    assert query.problem.config == {"lidar": {"predict": [1.0, 2.0]}}
    assert query.policy is policy_net(query.policy) and query.policy.n_inputs == 127
    ours = query.run(seed=3)
    theirs = plan(query.problem, "rrt", query.policy, seed=3, max_samples=20, time_limit=None)
    assert np.array_equal(ours.trajectory, theirs.trajectory) and ours.samples == theirs.samples
    assert query.settings.seed == 0  # a run's changes are its own


def test_polamp_plan_no_video_prints_the_compile_time_apart(tmp_path, capsys):
    from polamp.cli import main

    out = tmp_path / "p"
    rc = main(["plan", "--static", "--map", "map1", "--max-samples", "300", "--no-video", "--out", str(out)])
    printed = capsys.readouterr().out
    metrics = json.loads(printed[:printed.index("}") + 1])
    assert list(metrics)[list(metrics).index("runtime_s") + 1] == "compile_s" and metrics["compile_s"] > 0
    assert all(round(v, 3) == v for v in metrics.values() if isinstance(v, float))
    assert rc == 0 and metrics["success"] and (out / "plan.json").exists()
    assert "replayed in polamp-parking-v0: success True" in printed and not (out / "plan.mp4").exists()
