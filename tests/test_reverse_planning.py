"""Planning with reverse gear: ``polamp plan --reverse`` and ``--scene``, the errors for a policy
trained for the other gear, and A*-CMP backing into a stall of ``lot-stalls`` (verified)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from stable_baselines3 import PPO

from agents.policy import STATIC, stamp_env_config
from planners import PlanningError, Problem, plan, planning_config, policy_net
from planners.search import verify_trajectory
from polamp.cli import main
from polamp_env.batched import BatchedParkingEnv
from polamp_env.sb3 import PolampVecEnv

REVERSE_IN = 11  # a reverse-in task of lot-stalls (scene meta "kind"), with no forward-only path


@pytest.fixture(scope="module")
def reverse_checkpoint(tmp_path_factory):
    """An (untrained) PPO policy of the reverse env, recording reverse: True as training does."""
    model = PPO("MlpPolicy", PolampVecEnv(BatchedParkingEnv(1, {"reverse": True})), n_steps=8, batch_size=8,
                policy_kwargs={"net_arch": [16]}, device="cpu", seed=0)
    stamp_env_config(model, {"reverse": True})
    path = tmp_path_factory.mktemp("ckpt") / "reverse.zip"
    model.save(path)
    return path


def test_the_task_is_a_reverse_in_one():
    import scenarios

    assert scenarios.load("lot-stalls").meta["tasks"][REVERSE_IN]["kind"] == "reverse-in"


def test_a_forward_policy_asked_to_reverse_says_so():
    with pytest.raises(PlanningError, match="trained forward-only"):
        planning_config(policy_net(STATIC), reverse=True)
    assert "reverse" not in planning_config(policy_net(STATIC), reverse=False)


def test_a_reverse_policy_without_reverse_says_so(reverse_checkpoint):
    net = policy_net(reverse_checkpoint)
    with pytest.raises(PlanningError, match="trained with reverse gear"):
        planning_config(net, reverse=False)
    assert planning_config(net, reverse=True)["reverse"] is True


def test_the_steer_names_the_gear_when_problem_and_policy_disagree(reverse_checkpoint):
    problem = Problem.from_scene("lot-stalls", REVERSE_IN, config={"reverse": True})
    with pytest.raises(PlanningError, match="trained forward-only"):
        plan(problem, "rrt", policy=None, max_samples=1)
    with pytest.raises(PlanningError, match="trained with reverse gear"):
        plan(Problem.from_scene("lot-stalls", REVERSE_IN), "rrt", policy=reverse_checkpoint, max_samples=1)


@pytest.mark.parametrize("args, message", [
    (["--reverse"], "trained forward-only"),
    (["--reverse", "--planner", "rrt-es"], "drives forward only"),
    (["--map", "map1"], "leave out --map"),
    (["--checkpoint", "REVERSE"], "trained with reverse gear"),
])
def test_plan_refuses_a_gear_mismatch_before_planning(reverse_checkpoint, tmp_path, capsys, args, message):
    args = [str(reverse_checkpoint) if a == "REVERSE" else a for a in args]
    rc = main(["plan", "--scene", "lot-stalls", "--task", str(REVERSE_IN), *args, "--out", str(tmp_path / "p")])
    assert rc == 2
    assert message in capsys.readouterr().err


def test_astar_cmp_backs_into_a_stall():
    """Forward-only there is no path (benchmarks/lot_stalls.py); with reverse A*-CMP finds one, and
    it passes the independent verifier, backwards driving and gear changes through stops included."""
    problem = Problem.from_scene("lot-stalls", REVERSE_IN, config={"reverse": True})
    result = plan(problem, "astar-cmp", seed=0, time_limit=30)
    assert result.success, result.message
    assert result.trajectory[:, 4].min() < -0.1  # column 4 is v: it drove backwards
    verdict = verify_trajectory(result.trajectory, problem)
    assert verdict.ok, verdict.problems
    v = result.trajectory[:, 4]
    moving = np.sign(v[np.abs(v) > 1e-3])
    assert np.count_nonzero(np.diff(moving)), "a reverse-in from the aisle changes gear at least once"


def test_polamp_plan_reverse_with_astar_cmp(tmp_path, capsys):
    out = tmp_path / "plan"
    rc = main(["plan", "--planner", "astar-cmp", "--reverse", "--scene", "lot-stalls", "--task", str(REVERSE_IN),
               "--time-limit", "30", "--out", str(out)])
    printed = capsys.readouterr().out
    assert rc == 0, printed
    metrics = json.loads(printed[:printed.index("}") + 1])
    assert metrics["scene"] == "lot-stalls" and metrics["reverse"] is True and metrics["success"] is True
    trajectory = np.array(json.loads((out / "plan.json").read_text())["trajectory"])
    assert trajectory[:, 4].min() < 0
