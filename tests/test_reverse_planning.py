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
from polamp import sweeps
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
    assert result.metrics()["gear_changes"] >= 1, "a reverse-in from the aisle changes gear at least once"


@pytest.mark.parametrize("speeds, changes", [
    ([0, 1, 2, 0, 0, -1, -2, -0.0005, 0, 1], 2),  # forward, stop, reverse, creep (a stop), forward
    ([0, 1, 2, 1, 0], 0),
    ([0, -1, -2, 0], 0),  # reversing all the way is no change
    ([1, -1], 1),  # a jump across zero (the verifier refuses it) still counts
    ([], 0),
])
def test_gear_changes_count_the_switches_between_forward_and_reverse(speeds, changes):
    from planners.result import gear_changes

    trajectory = np.zeros((len(speeds), 8))
    trajectory[:, 4] = speeds  # column 4 is v
    assert gear_changes(trajectory) == changes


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


# ------------------------------------------------- the POLAMP planners' reverse targets
OPEN_REVERSE = dict(config={"reverse": True})


@pytest.fixture(scope="module")
def open_problems():
    from scenarios.scene import Scene

    scene = Scene("open", (60.0, 40.0))
    start, goal = [30.0, 20.0, 0.0], [50.0, 20.0, 0.0]
    return Problem(scene, start, goal, **OPEN_REVERSE), Problem(scene, start, goal)


def test_rrt_extends_backwards_to_a_sample_behind_a_car_that_may_reverse(open_problems, reverse_checkpoint):
    """Hand-worked: from (30, 20) heading 0, a sample 10 m straight behind is reached by backing
    straight to it; one at (20, 10) lies pi/4 off the rear, so the circle leaving backwards ends
    R_ext = 10 m away along pi + pi/4 with heading 2 * pi/4 (arc(): dtheta = 2 x the chord's turn).
    A forward-only car turns towards the same samples instead, at most max_bearing (pi/3)."""
    from planners.rrt import POLAMPRRT, RRTSettings
    from scenarios.kinematics import arc

    reverse, forward = open_problems
    search = POLAMPRRT(reverse, reverse_checkpoint, RRTSettings(max_samples=0))
    assert search.reverse
    np.testing.assert_allclose(search.extend(0, np.array([20.0, 20.0, 0.0, 0.0, 0.0])), [20.0, 20.0, 0.0, 0.0, 0.0],
                               atol=1e-12)
    target = search.extend(0, np.array([20.0, 10.0, 1.0, 0.0, 0.0]))
    np.testing.assert_allclose(target[:3], [30 - 10 / np.sqrt(2), 20 - 10 / np.sqrt(2), np.pi / 2], atol=1e-12)
    # the same pose by the car model: backwards at 1 m/s for the arc's length, steering for its curvature
    radius = 10 / (2 * np.sin(np.pi / 4))
    gamma = -np.arctan(reverse.car.wheelbase / radius)
    x, y, theta = arc(30.0, 20.0, 0.0, -1.0, gamma, radius * np.pi / 2, reverse.car.wheelbase)
    np.testing.assert_allclose([x, y, theta], target[:3], atol=1e-9)
    assert search.reachable(0, target)
    ahead = POLAMPRRT(forward, settings=RRTSettings(max_samples=0)).extend(0, np.array([20.0, 10.0, 1.0, 0, 0]))
    assert ahead[0] > 30.0 and ahead[2] == pytest.approx(-2 * np.pi / 3)  # bearing -3pi/4 clipped to -pi/3


def test_rrt_nearest_counts_the_turn_to_back_towards_a_sample(open_problems, reverse_checkpoint):
    from planners.rrt import POLAMPRRT, RRTSettings
    from planners.steer import Segment

    reverse, _ = open_problems
    search = POLAMPRRT(reverse, reverse_checkpoint, RRTSettings(max_samples=0, n_neighbors=1))
    # a second node 5 m further from the sample than the root but facing away from it
    far = np.array([[30.0, 20.0, 0.0, 0.0, 0.0], [35.0, 20.0, np.pi, 0.0, 0.0]])
    search.tree.add(0, Segment(far, np.zeros((1, 2)), 0, "reached"))
    sample = np.array([10.0, 20.0, 0.0, 0.0, 0.0])  # behind the root, ahead of the second node
    assert search.nearest(sample).tolist() == [0]  # both need no turn (the root backs), the root is nearer


def test_rrt_reeds_shepp_metric_counts_the_sample_heading(open_problems, reverse_checkpoint):
    from planners.rrt import POLAMPRRT, RRTSettings
    from planners.rs_table import ReedsSheppLength
    from planners.steer import Segment

    reverse, _ = open_problems
    search = POLAMPRRT(reverse, reverse_checkpoint, RRTSettings(max_samples=0, n_neighbors=1, metric="reeds_shepp"))
    # beside the root (at 30, 20 facing +x), a node 8 m up the same line facing the other way
    away = np.array([[30.0, 20.0, 0.0, 0.0, 0.0], [22.0, 20.0, np.pi, 0.0, 0.0]])
    search.tree.add(0, Segment(away, np.zeros((1, 2)), 0, "reached"))
    sample = np.array([20.0, 20.0, 0.0, 0.0, 0.0])  # facing +x, 10 m behind the root, 2 m ahead of the node
    # the root backs 10 m straight into it; the node, 2 m off but facing the other way, must turn about
    assert search.nearest(sample).tolist() == [0]
    turn = POLAMPRRT(reverse, reverse_checkpoint, RRTSettings(max_samples=0, n_neighbors=1))
    turn.tree.add(0, Segment(away, np.zeros((1, 2)), 0, "reached"))
    assert turn.nearest(sample).tolist() == [1]  # the turn metric: the node is 2 m off and faces it
    radius = reverse.car.wheelbase / np.tan(reverse.limits.gamma_max)
    ompl_length = ReedsSheppLength(radius)
    states = search.tree.states[:2]
    got = reverse.reeds_shepp_lengths(states, sample)
    want = [ompl_length(tuple(s[:3]), tuple(sample[:3])) for s in states]
    np.testing.assert_allclose(got, want, rtol=0.02)
    assert got[0] == pytest.approx(10.0, abs=0.05) and got[1] > 10.0


def test_rrt_goal_cone_lies_on_both_sides_of_the_goal_for_a_car_that_may_reverse(reverse_checkpoint):
    from planners.rrt import POLAMPRRT, RRTSettings
    from scenarios.scene import Scene

    scene = Scene("open", (100.0, 60.0))
    start, goal = [20.0, 30.0, 0.0], [50.0, 30.0, 0.0]
    for reverse, problem in ((True, Problem(scene, start, goal, **OPEN_REVERSE)), (False, Problem(scene, start, goal))):
        search = POLAMPRRT(problem, reverse_checkpoint if reverse else None,
                           RRTSettings(max_samples=0, goal_bias=1.0, seed=3))
        samples = np.array([search.random_pose() for _ in range(400)])
        offset = samples[:, :2] - np.array(goal[:2])
        distance = np.hypot(offset[:, 0], offset[:, 1])
        assert np.all(samples[:, 2] == 0.0) and np.all((distance >= 5 - 1e-9) & (distance <= 25 + 1e-9))
        # within 30 degrees of the goal's axis, on either side of the goal
        assert np.all(np.abs(offset[:, 1]) <= distance * np.sin(np.pi / 6) + 1e-9)
        ahead = np.mean(offset[:, 0] > 0)
        assert (0.4 < ahead < 0.6) if reverse else ahead == 0.0


def test_astar_h_with_reverse_counts_the_turn_to_the_goal_heading(open_problems, reverse_checkpoint):
    """On open ground the map distance ignores the heading once the car may reverse; h is then
    the Reeds-Shepp length (OMPL's, at the car's least turning radius) wherever that is longer."""
    from planners.astar import POLAMPAStar
    from planners.rs_table import ReedsSheppLength

    reverse, _ = open_problems
    search = POLAMPAStar(reverse, reverse_checkpoint)
    goal = reverse.goal  # (50, 20) facing +x
    at_goal_facing_back = np.array([[50.0, 20.0, np.pi, 0.0, 0.0]])
    beside = np.array([[50.0, 17.0, 0.0, 0.0, 0.0]])  # 3 m to the right, facing the goal's way: a sideways shift
    behind = np.array([[30.0, 20.0, 0.0, 0.0, 0.0]])  # 20 m straight behind it, facing it
    ompl_length = ReedsSheppLength(reverse.car.wheelbase / np.tan(reverse.limits.gamma_max))
    speed = search.settings.speed
    for state in (at_goal_facing_back, beside):
        want = ompl_length(tuple(state[0, :3]), tuple(goal[:3])) / speed
        assert want > 2.0 * search.cost_to_go.metres(state)[0] / speed + 1.0  # the turns dominate
        assert search._h(state)[0] == pytest.approx(want, rel=0.02)
    assert search._h(behind)[0] == pytest.approx(20.0 / speed, rel=0.05)  # straight on: both bounds agree


def test_astar_drives_its_primitives_backwards_too_for_a_car_that_may_reverse(open_problems, reverse_checkpoint):
    from planners.astar import POLAMPAStar

    reverse, forward = open_problems
    ends = POLAMPAStar(reverse, reverse_checkpoint).primitives(0)
    assert len(ends) == 14
    behind, ahead = ends[ends[:, 0] < 30.0], ends[ends[:, 0] > 30.0]
    assert len(behind) == 7 and len(ahead) == 7
    # the straight ones: 2 m/s for 3 s either way (reverse speed capped at the car's -v_min)
    v_back = min(2.0, -reverse.limits.v_min)
    assert np.min(behind[:, 0]) == pytest.approx(30.0 - 3.0 * v_back, abs=1e-9)
    assert sorted(np.round(ahead[:, 2], 9)) == sorted(np.round(-behind[:, 2], 9))  # mirrored headings
    assert len(POLAMPAStar(forward).primitives(0)) == 7


class LatticeSteer:
    """RLSteer's interface with A*-CMP's local solver (a small budget of expansions, so only near
    targets) in the policy's place: a steer that reverses wherever its car may, to test the
    planners' reverse targets without a trained reverse policy."""

    def __init__(self, problem: Problem, expansions: int = 30) -> None:
        self.problem, self.expansions, self.rollouts = problem, expansions, 0

    def steer(self, starts, first_steps, targets, tolerance=None, max_steps=None):
        from planners.baselines.astar_cmp import solve_local
        from planners.steer import Segment

        out = []
        for start, step, target in zip(starts, first_steps, targets):
            self.rollouts += 1
            local = solve_local(self.problem, start, int(step), target, tolerance=tolerance or (0.5, np.pi / 18),
                                time_limit=None, max_samples=self.expansions)
            if local is None or (max_steps is not None and len(local.controls) > max_steps):
                out.append(Segment(np.asarray(start, dtype=float)[None], np.zeros((0, 2)), int(step), "timeout"))
            else:
                out.append(Segment(local.states, local.controls, int(step), "reached"))
        return out

    def hold(self, starts, first_steps, seconds):
        raise AssertionError("no moving cars here: the planners never stand")


@pytest.mark.parametrize("planner", ["rrt", "astar"])
def test_the_planners_back_down_a_corridor_too_narrow_to_turn_in(planner):
    """A 7 m wide corridor (a forward car needs about 2 x 4.33 m + its width to turn round) and a
    goal 45 m behind the start, beyond D = 30 m: only a tree grown backwards reaches it. With
    reverse the plan passes the verifier and backs most of the way; forward only there is none."""
    from scenarios.scene import Scene

    scene = Scene("corridor", (60.0, 7.0))
    reverse = Problem(scene, [50.0, 3.5, 0.0], [5.0, 3.5, 0.0], config={"reverse": True})
    result = plan(reverse, planner, steer=LatticeSteer(reverse), seed=0, max_samples=200)
    assert result.success, result.message
    assert not result.message.startswith("reached the goal (1 ")  # the tree grew: no single goal attempt
    assert verify_trajectory(result.trajectory, reverse).ok
    v = result.trajectory[:, 4]  # column 4 is v
    assert -v[v < 0].sum() * reverse.dt > 30.0  # backed further than D
    forward = Problem(scene, [50.0, 3.5, 0.0], [5.0, 3.5, 0.0])
    assert not plan(forward, planner, steer=LatticeSteer(forward), seed=0, max_samples=200).success


# ------------------------------------------------- the sweeps with reverse gear
def test_a_sweep_with_reverse_refuses_what_cannot_reverse(tmp_path):
    """The same refusals as polamp plan --reverse, before anything is planned or written."""
    query = {"planner": "rrt-es", "scene": "lot-stalls", "task": REVERSE_IN, "seed": 0}
    results = tmp_path / "r.jsonl"
    with pytest.raises(PlanningError, match="drives forward only"):
        sweeps.run_sweep([query], results, None, 60.0, reverse=True)
    with pytest.raises(PlanningError, match="trained forward-only"):
        sweeps.run_sweep([{**query, "planner": "rrt"}], results, None, 60.0, reverse=True)
    assert not results.exists()


def test_a_sweep_with_reverse_plans_reverse_and_keys_its_rows_so(tmp_path, reverse_checkpoint):
    """Rows of a reverse sweep say so and count gear changes; the forward sweep of the same
    queries cannot resume them (nor the other way round)."""
    query = {"planner": "astar-cmp", "scene": "lot-stalls", "task": REVERSE_IN, "seed": 0}
    results = tmp_path / "r.jsonl"
    (row,) = sweeps.run_sweep([query], results, None, 30.0, reverse=True)
    assert row["reverse"] is True and row["success"] and row["gear_changes"] >= 1
    with pytest.raises(sweeps.ResultsError, match="reverse gear"):
        sweeps.run_sweep([query], results, None, 30.0)
    (row,) = sweeps.run_sweep([{**query, "planner": "rrt"}], tmp_path / "p.jsonl", reverse_checkpoint, 30.0,
                              settings={"max_samples": 2}, reverse=True)
    assert row["reverse"] is True and row["planner_name"] == "POLAMP-RRT"
