"""RRT-ES and RRT-DWA, the paper's classical-steer baselines: the ExpStab law in closed form,
DWA's choices before an obstacle, both planners on small hand-checked scenes, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planners import PLANNERS, PlanningError, Problem, plan, settings_for
from planners.baselines.rrt_baselines import DWASettings, ESSettings
from planners.controllers import exp_stab, polar_errors
from planners.result import stitch
from planners.search import verify_trajectory
from planners.steer import DWASteer, ExpStabSteer
from polamp_env import core
from scenarios.scene import Box, Scene

# A*-CMP's hand-checked scenes (tests/ is on pytest's path): an open map; a 6 m corridor (y 7-13,
# x 20-40) from below it to above it; a walled 5 m lane (y 12.5-17.5) crossed by a street (x 24-32)
# up which CROSSER drives at 1.5 m/s, filling the lane for t in (6.0, 7.9) s; a closed pen of boxes
# (x 55.5-64.5, y 16-24)
from test_astar_cmp import CORRIDOR, CROSSER, CROSSROADS, OPEN, PEN

GAINS = (0.5, 1.5, -0.5)  # k_rho, k_alpha, k_beta
# the window RRT-DWA steers with (its settings' defaults)
DWA = {name: getattr(DWASettings(), name) for name in ("horizon", "n_steering", "accelerations", "margin", "weights")}
POSITION_ONLY = (0.5, math.pi)


def replay_exactly(traj: np.ndarray, params: np.ndarray) -> None:
    """The rows are their controls' rollout through core.step_into, no control clipped."""
    state, out, wanted = traj[:1, 1:6].copy(), np.empty((1, 5)), np.empty((1, 2))
    for k in range(len(traj) - 1):
        core.step_into(state, traj[k, 6:7], traj[k, 7:8], params, out, wanted)
        np.testing.assert_array_equal(out[0], traj[k + 1, 1:6])
        assert np.all(np.abs(wanted[0] - out[0, 3:]) < 1e-9)
        state = out.copy()


def check_plan(problem: Problem, result, tolerance) -> None:
    """A returned plan: verified (the planner's tolerance), from the start, its rows its controls' own."""
    assert result.success, result.message
    traj = result.trajectory
    assert verify_trajectory(traj, problem, tolerance).ok
    np.testing.assert_array_equal(traj[0, 1:6], problem.start)
    assert math.hypot(*(traj[-1, 1:3] - problem.goal[:2])) <= tolerance[0]
    replay_exactly(traj, problem.params)


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


# ------------------------------------------------------------- the ExpStab law
@pytest.mark.parametrize("v, gamma", [(1.0, 0.1), (3.9, 0.13)], ids=["at-the-limits", "inside-them"])
def test_exp_stab_is_astolfis_law_taken_to_the_cars_controls(v, gamma):
    p = Problem(OPEN, [5.0, 15.0, 0.0], [50.0, 15.0, 0.0]).params
    state, target = np.array([10.0, 10.0, 0.2, v, gamma]), np.array([20.0, 14.0, 0.5, 0.0, 0.0])
    rho, direction = math.hypot(10.0, 4.0), math.atan2(4.0, 10.0)
    alpha, beta = direction - 0.2, 0.5 - direction
    assert polar_errors(state, target) == pytest.approx((rho, alpha, beta), abs=1e-12)
    speed = min(GAINS[0] * rho, p[core.V_MAX])                        # 4 m/s: capped
    steer = math.atan(p[core.WHEELBASE] * (GAINS[1] * alpha + GAINS[2] * beta) / speed)
    u = np.empty(2)
    exp_stab(state, target, np.array(GAINS), p, u)
    dt = p[core.DT]
    assert u[0] == pytest.approx(float(np.clip((speed - v) / dt, -p[core.A_MAX], p[core.A_MAX])), abs=1e-12)
    assert u[1] == pytest.approx(float(np.clip((steer - gamma) / dt, -p[core.OMEGA_MAX], p[core.OMEGA_MAX])),
                                 abs=1e-12)
    if v == 1.0:
        assert (u[0], u[1]) == (p[core.A_MAX], p[core.OMEGA_MAX])  # both saturate: 30 m/s^2, 0.31 rad/s asked


def test_on_the_targets_axis_behind_it_the_steer_drives_straight():
    """alpha = beta = 0: no turn at all, and the speed is k_rho rho (at most v_max) every step."""
    problem = Problem(OPEN, [10.0, 15.0, 0.0], [30.0, 15.0, 0.0])
    seg = ExpStabSteer(problem, GAINS).steer(problem.start[None], [0], problem.goal[None])[0]
    assert seg.reached
    assert np.all(seg.controls[:, 1] == 0.0) and np.all(seg.states[:, 4] == 0.0)
    assert np.all(seg.states[:, 1] == 15.0) and np.all(seg.states[:, 2] == 0.0)
    p = problem.params
    for state, (a, _) in zip(seg.states[:-1], seg.controls):
        wanted = min(GAINS[0] * (30.0 - state[0]), 4.0)
        assert a == pytest.approx(min(max((wanted - state[3]) / 0.1, -p[core.A_MAX]), p[core.A_MAX]), abs=1e-9)
    assert 29.5 <= seg.end[0] < 30.0  # stops short of the target: it slows to k_rho rho near it
    assert seg.end[3] == pytest.approx(GAINS[0] * (30.0 - seg.states[-2, 0])) and seg.end[3] < 0.3


def test_from_open_ground_it_converges_and_the_polar_errors_decrease():
    problem = Problem(OPEN, [8.0, 8.0, 0.0], [30.0, 18.0, 0.8])
    start, target = problem.start, problem.goal
    seg = ExpStabSteer(problem, GAINS, (0.5, math.pi / 18), 300).steer(start[None], [0], target[None])[0]
    assert seg.reached
    errors = np.array([polar_errors(s, target) for s in seg.states])
    assert np.all(np.abs(errors[:, 1]) < math.pi / 2)  # the target stays ahead: so rho shrinks at every step
    assert np.all(np.diff(errors[1:, 0]) < 0)
    assert abs(wrap(seg.end[2] - target[2])) <= math.pi / 18 and errors[-1, 0] <= 0.5
    start_error = abs(wrap(target[2] - start[2]))
    heading_error = np.abs([wrap(target[2] - s[2]) for s in seg.states])
    assert heading_error[-1] < start_error / 5 and heading_error[len(heading_error) // 2:].max() < start_error


def test_it_reaches_the_targets_rrt_gives_it():
    """The RRT's extension targets (the end of a tangent circle, 10 m or wider than 1.5 times the
    least turning radius) on open ground: the law reaches them within the node tolerance."""
    problem = Problem(Scene("wide", (100.0, 100.0)), [50.0, 50.0, 0.0], [90.0, 90.0, 0.0])
    bearing = np.random.default_rng(0).uniform(-math.pi / 3, math.pi / 3, 60)
    chord = np.maximum(10.0, 2 * 1.5 * 2.5 / math.tan(math.pi / 6) * np.abs(np.sin(bearing)))
    targets = np.column_stack([50 + chord * np.cos(bearing), 50 + chord * np.sin(bearing), 2 * bearing,
                               np.zeros((60, 2))])
    segs = ExpStabSteer(problem, GAINS, (1.0, math.radians(20)), 80).steer(np.tile(problem.start, (60, 1)),
                                                                          np.zeros(60, int), targets)
    assert all(s.reached for s in segs)


# ------------------------------------------------------------- DWA's choices
def wall_ahead() -> tuple[Problem, np.ndarray]:
    """A wall across the whole map 2 m in front of the car's bumper, the car at 4 m/s towards it."""
    problem = Problem(Scene("wall", (60.0, 30.0), boxes=(Box(21.0, 15.0, 0.0, 2.0, 30.0),)), [5.0, 15.0, 0.0],
                      [40.0, 15.0, 0.0])
    front = problem.car.length - problem.car.rear_overhang
    return problem, np.array([20.0 - 2.0 - front, 15.0, 0.0, 4.0, 0.0])


def test_dwa_brakes_for_a_wall_dead_ahead_and_es_drives_into_it():
    problem, state = wall_ahead()
    steer = DWASteer(problem, **DWA)
    u = np.empty(2)
    from planners.controllers import dwa

    tol = np.array([0.5, math.pi, -1.0])
    dwa(state, problem.goal, tol, 0, problem.packed, problem.npc_centers, problem.params, steer.params, u)
    assert u[0] == -problem.limits.a_max  # the one window that stops in time (1.6 m at 4 m/s)
    seg = steer.steer(state[None], [0], problem.goal[None], max_steps=60)[0]
    assert seg.outcome == "timeout" and seg.end[3] == 0.0  # stopped before the wall and stood
    blind = ExpStabSteer(problem, GAINS).steer(state[None], [0], problem.goal[None], max_steps=60)[0]
    assert blind.outcome == "collision"  # the law ignores the wall; the rollout's check catches it


def test_dwa_steers_round_a_box_in_its_way():
    problem = Problem(Scene("pillar", (60.0, 30.0), boxes=(Box(25.0, 15.0, 0.0, 2.0, 2.0),)), [8.0, 15.0, 0.0],
                      [42.0, 15.0, 0.0])
    seg = DWASteer(problem, **DWA).steer(problem.start[None], [0], problem.goal[None], POSITION_ONLY, 300)[0]
    assert seg.reached
    beside = seg.states[np.abs(seg.states[:, 0] + 1.25 - 25.0) < 1.0]
    assert len(beside) and np.abs(beside[:, 1] - 15.0).min() > 1.5  # went round it (the verifier: clear of it)
    blind = ExpStabSteer(problem, GAINS).steer(problem.start[None], [0], problem.goal[None], max_steps=300)[0]
    assert blind.outcome == "collision"
    assert verify_trajectory(stitch([seg], problem.dt), problem, POSITION_ONLY).ok


def test_dwa_lets_a_crossing_car_pass_where_es_hits_it():
    """In the walled lane the only way on is after the crossing car: ES drives on (blind to it)
    and its rollout is caught hitting the car; DWA holds back and passes behind it."""
    free = Problem(CROSSROADS, [4.0, 15.0, 0.0], [54.0, 15.0, 0.0])
    problem = Problem(CROSSROADS, [4.0, 15.0, 0.0], [54.0, 15.0, 0.0], (CROSSER,))
    start, goal = problem.start[None], problem.goal[None]
    assert ExpStabSteer(free, GAINS, max_steps=300).steer(start, [0], goal)[0].reached
    assert ExpStabSteer(problem, GAINS, max_steps=300).steer(start, [0], goal)[0].outcome == "collision"
    seg = DWASteer(problem, **DWA, max_steps=300).steer(start, [0], goal)[0]
    assert seg.reached, seg.outcome
    assert verify_trajectory(stitch([seg], problem.dt), problem, POSITION_ONLY).ok
    fast = DWASteer(free, **DWA, max_steps=300).steer(start, [0], goal)[0]
    assert len(seg.controls) > len(fast.controls)  # later than on the empty lane


# ------------------------------------------------------------- the planners
@pytest.mark.parametrize("planner, tolerance", [("rrt-es", (0.5, math.pi / 18)), ("rrt-dwa", POSITION_ONLY)])
def test_it_passes_a_corridor(planner, tolerance):
    problem = Problem(CORRIDOR, [4.0, 5.0, 0.0], [56.0, 15.0, 0.0])
    result = plan(problem, planner, seed=0, time_limit=30)
    check_plan(problem, result, tolerance)
    assert result.planner == {"rrt-es": "RRT-ES", "rrt-dwa": "RRT-DWA"}[planner]
    inside = result.trajectory[(result.trajectory[:, 1] > 21) & (result.trajectory[:, 1] < 38)]
    assert len(inside) and np.all(np.abs(inside[:, 2] - 10.0) < 2.0)  # through the corridor
    assert result.samples >= 1 and result.rollouts >= 1 and result.time_to_reach > 52 / 4.0


@pytest.mark.parametrize("planner, tolerance", [("rrt-es", (0.5, math.pi / 18)), ("rrt-dwa", POSITION_ONLY)])
def test_among_a_crossing_car_every_plan_is_verified(planner, tolerance):
    problem = Problem(CROSSROADS, [4.0, 15.0, 0.0], [54.0, 15.0, 0.0], (CROSSER,))
    result = plan(problem, planner, seed=0, time_limit=30)
    check_plan(problem, result, tolerance)
    traj = result.trajectory
    front = traj[:, 1] + (problem.car.length - problem.car.rear_overhang) * np.cos(traj[:, 3])
    assert np.all(front[(traj[:, 0] >= 6.1) & (traj[:, 0] <= 7.8)] < 27.0)  # held back while the car filled the lane


@pytest.mark.parametrize("planner", ["rrt-es", "rrt-dwa"])
def test_a_walled_off_goal_gives_no_plan(planner):
    result = plan(Problem(PEN, [8.0, 20.0, 0.0], [58.5, 20.0, 0.0]), planner, max_samples=30, time_limit=10)
    assert not result.success and result.time_to_reach is None and result.trajectory.shape == (0, 8)
    assert "sample limit" in result.message or "time budget" in result.message


def test_the_heading_counts_for_es_but_not_for_dwa():
    """Both drive an empty map to a goal turned 90 degrees from the start: RRT-DWA's plan ends
    within 0.5 m whatever its heading, RRT-ES's also within pi/18 of the goal's."""
    problem = Problem(OPEN, [8.0, 8.0, 0.0], [40.0, 20.0, math.pi / 2])
    es, dwa = plan(problem, "rrt-es", seed=0, time_limit=20), plan(problem, "rrt-dwa", seed=0, time_limit=20)
    check_plan(problem, es, (0.5, math.pi / 18))
    check_plan(problem, dwa, POSITION_ONLY)
    assert abs(wrap(es.trajectory[-1, 3] - math.pi / 2)) <= math.pi / 18
    from planners.show import replay

    summary = replay(problem, dwa, tolerance=POSITION_ONLY)  # in the pymunk env, with the plan's own tolerance
    assert summary["is_success"] and not summary["is_collision"]


# ------------------------------------------------------------- settings and bad input
def test_settings_and_names():
    assert settings_for("rrt-es").max_samples == 3000 and settings_for("rrt").max_samples == 1500
    s = settings_for("rrt-dwa")
    assert isinstance(s, DWASettings) and s.tolerance == (0.5, math.pi) and s.node_tolerance[1] == math.pi
    assert isinstance(settings_for("rrt-es", max_samples=10), ESSettings)
    assert (s.n_neighbors, s.extend_radius, s.goal_distance) == (5, 10.0, 30.0)
    assert not PLANNERS["rrt-es"].takes_policy and not PLANNERS["rrt-dwa"].takes_policy and PLANNERS["rrt"].takes_policy


@pytest.mark.parametrize("planner, name, value", [
    ("rrt-es", "k_rho", 0.0), ("rrt-es", "k_beta", 0.5), ("rrt-es", "k_alpha", 0.3), ("rrt-es", "k_beta", math.nan),
    ("rrt-es", "max_samples", -1), ("rrt-dwa", "tolerance", (0.5, 0.2)), ("rrt-dwa", "node_tolerance", (1.0, 1.0)),
    ("rrt-dwa", "horizon", 0.0), ("rrt-dwa", "n_steering", 0), ("rrt-dwa", "accelerations", ()),
    ("rrt-dwa", "margin", -0.1), ("rrt-dwa", "weights", (1.0, 1.0, 1.0)), ("rrt-dwa", "n_neighbors", 0)])
def test_a_bad_setting_is_refused(planner, name, value):
    with pytest.raises(PlanningError, match=f"^{name} must be .*, got "):
        plan(Problem(OPEN, [5.0, 15.0, 0.0], [50.0, 15.0, 0.0]), planner, **{name: value})


def test_bad_input_is_a_planning_error():
    problem = Problem(OPEN, [5.0, 15.0, 0.0], [50.0, 15.0, 0.0])
    with pytest.raises(PlanningError, match=r"unknown setting 'n_steering' for rrt-es; its settings are .*k_rho"):
        plan(problem, "rrt-es", n_steering=3)
    with pytest.raises(PlanningError, match=r"unknown setting 'k_rho' for rrt-dwa"):
        plan(problem, "rrt-dwa", k_rho=1.0)
    for planner in ("rrt-es", "rrt-dwa"):
        with pytest.raises(PlanningError, match="steers with its own controller; it takes no policy, got str"):
            plan(problem, planner, "polamp_ppo_static.zip")
        with pytest.raises(PlanningError, match="steers with its own controller; it takes no steer"):
            plan(problem, planner, steer=object())
    with pytest.raises(PlanningError, match="start .* inside an obstacle"):
        plan(Problem(CORRIDOR, [30.0, 3.0, 0.0], [56.0, 15.0, 0.0]), "rrt-es")
    with pytest.raises(PlanningError, match="start must be"):
        plan(Problem(OPEN, [1.0, 2.0], [50.0, 15.0, 0.0]), "rrt-dwa")
    with pytest.raises(PlanningError, match="finite"):
        Problem(OPEN, [5.0, 15.0, 0.0], [np.nan, 15.0, 0.0])
    with pytest.raises(PlanningError, match="moving car"):
        Problem(OPEN, CROSSER.state, [50.0, 15.0, 0.0], (CROSSER,))


def test_the_cli_knows_them_and_refuses_a_checkpoint(tmp_path, capsys):
    from polamp.cli import main

    assert main(["plan", "--planner", "rrt-es", "--max-samples", "-5", "--out", str(tmp_path / "p")]) == 2
    assert "max_samples must be a whole number >= 0, got -5" in capsys.readouterr().err
    assert main(["plan", "--planner", "rrt-dwa", "--checkpoint", "x.zip", "--out", str(tmp_path / "p")]) == 2
    assert "rrt-dwa steers with its own controller; it takes no policy" in capsys.readouterr().err


def test_a_sweep_hands_them_no_policy(tmp_path):
    """The sweep loads the checkpoint for every planner; the baselines must not get it."""
    from polamp.sweeps import run_sweep

    query = {"planner": "rrt-es", "scene": "map3", "task": 0, "seed": 0}
    (row,) = run_sweep([query], tmp_path / "r.jsonl", None, 10.0)
    assert row["planner_name"] == "RRT-ES" and row["success"], row["message"]
