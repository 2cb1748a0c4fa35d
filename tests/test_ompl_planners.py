"""The OMPL baselines, SST* and RRTX-Dubins: OMPL's Dubins distances and the SST propagator
against hand-computed values, each planner on small hand-checked scenes (seeded: OMPL is pinned,
so a seed draws the same numbers), and bad input."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from shapely.geometry import Polygon

from planners import PLANNERS, PlanningError, Problem, plan
from planners.baselines.ompl_support import ompl
from planners.baselines.rrtx_dubins import RRTXDubins, RRTXSettings
from planners.baselines.sst import SST, CarSpace, SSTSettings
from planners.search import verify_trajectory
from polamp_env import core
from scenarios.kinematics import box_corners, footprint
from scenarios.scene import Box, NPCScript, Scene

OPEN = Scene("open", (40.0, 20.0))
# walls leave a 5 m lane (y 7.5-12.5) for x 12-28: the straight run from (4, 10) to (34, 10) passes it
CORRIDOR = Scene("corridor", (40.0, 20.0), boxes=(Box(20.0, 3.75, 0.0, 16.0, 7.5), Box(20.0, 16.25, 0.0, 16.0, 7.5)))
# a car drives north across the robot's line y = 10 at x = 17 (body x 16-18) at 2 m/s from y = 4: its body
# (y +- 1.9) overlaps the robot's (y 9-11) while its centre is in (7.1, 12.9), i.e. for t in (1.55, 4.45) s
CROSSER = NPCScript(np.array([17.0, 2.75, math.pi / 2, 2.0, 0.0]), np.zeros((1, 2)))  # rear axle 1.25 m behind
# the goal sits in a closed pen of boxes
PEN = Scene("pen", (50.0, 30.0), boxes=(Box(40.0, 19.0, 0.0, 10.0, 1.0), Box(40.0, 11.0, 0.0, 10.0, 1.0),
                                        Box(35.5, 15.0, 0.0, 1.0, 7.0), Box(44.5, 15.0, 0.0, 1.0, 7.0)))
RADIUS = 2.5 / math.tan(math.pi / 6)  # the car's least turning radius, L / tan(gamma_max)


def check_plan(problem: Problem, traj: np.ndarray) -> None:
    """What every returned plan must be: verified, from the start, ending in the tolerance, its
    rows the controls' own rollout through core.step_into, off every NPC at every stamp."""
    assert verify_trajectory(traj, problem).ok
    np.testing.assert_array_equal(traj[0, 1:6], problem.start)
    assert math.hypot(*(traj[-1, 1:3] - problem.goal[:2])) <= 0.5
    assert abs((traj[-1, 3] - problem.goal[2] + math.pi) % (2 * math.pi) - math.pi) <= math.pi / 18
    state, out, wanted = traj[:1, 1:6].copy(), np.empty((1, 5)), np.empty((1, 2))
    for k in range(len(traj) - 1):
        core.step_into(state, traj[k:k + 1, 6], traj[k:k + 1, 7], problem.params, out, wanted)
        np.testing.assert_array_equal(out[0], traj[k + 1, 1:6])
        state = out.copy()
    if len(problem.npcs):
        poses = problem.npc_poses_at_steps(np.rint(traj[:, 0] / problem.dt).astype(int))
        for k, row in enumerate(traj[:, 1:6]):
            car = Polygon(footprint(row, problem.car))
            assert all(not car.intersects(Polygon(box_corners(*p[k], problem.car.length, problem.car.width)))
                       for p in poses)


# ------------------------------------------------------------- OMPL's pieces
def test_the_dubins_distance_is_ompls_with_the_cars_turning_radius():
    problem = Problem(OPEN, [4.0, 10.0, 0.0], [34.0, 10.0, 0.0])
    planner = RRTXDubins(problem)
    assert planner.radius == pytest.approx(RADIUS)
    lib = ompl()
    space = planner._space(lib)
    a, b = lib.base.State(space), lib.base.State(space)

    def distance(p, q) -> float:
        for state, (x, y, theta) in ((a, p), (b, q)):
            state().setX(x), state().setY(y), state().setYaw(theta)
        return space.distance(a(), b())

    assert distance((5, 5, 0), (15, 5, 0)) == pytest.approx(10.0)                      # straight ahead
    assert distance((5, 5, 0), (5, 5 + 2 * RADIUS, math.pi)) == pytest.approx(math.pi * RADIUS)  # a half circle left
    assert distance((5, 5, 0), (5 + RADIUS, 5 - RADIUS, -math.pi / 2)) == pytest.approx(math.pi / 2 * RADIUS)
    # forward only: a pose 10 m behind, same heading, needs far more than 10 m (asymmetric)
    assert distance((15, 5, 0), (5, 5, 0)) > 10.0 + 2 * math.pi * RADIUS - 1e-6


def test_the_sst_propagator_is_the_car_model():
    """Constant speed and steering trace the circle of radius L / tan(gamma); random controls
    give exactly core.rollout_into's states; the clock counts the steps."""
    problem = Problem(OPEN, [4.0, 10.0, 0.0], [34.0, 10.0, 0.0])
    car = CarSpace(problem, SSTSettings())
    control = car.controls.allocControl()
    start, end = car.state([10.0, 5.0, 0.3, 2.0, 0.25, 7.0]), car.state([0.0] * 6)
    control[0], control[1] = 0.0, 0.0
    car.propagate(start(), control, 5.0, end())
    x, y, theta, v, gamma, step = car.read(end())
    r = problem.car.wheelbase / math.tan(0.25)
    turn = 2.0 * 5.0 / r
    assert (v, gamma, step) == (2.0, 0.25, 57.0)
    assert theta == pytest.approx(0.3 + turn)
    centre = (10.0 - r * math.sin(0.3), 5.0 + r * math.cos(0.3))
    assert x == pytest.approx(centre[0] + r * math.sin(0.3 + turn), abs=1e-9)
    assert y == pytest.approx(centre[1] - r * math.cos(0.3 + turn), abs=1e-9)
    rng = np.random.default_rng(3)
    lim = problem.limits
    state = np.array([10.0, 5.0, 0.3, 1.0, 0.0, 0.0])
    states = np.zeros((41, 1, 5))
    states[0, 0] = state[:5]
    controls = np.column_stack([rng.uniform(-lim.a_max, lim.a_max, 4), rng.uniform(-lim.omega_max, lim.omega_max, 4)])
    core.rollout_into(states, controls[None], 0, 10, problem.params)
    here = car.state(state)
    for a, omega in controls:
        control[0], control[1] = a, omega
        car.propagate(here(), control, 1.0, end())
        car.write(here(), car.read(end()))
    np.testing.assert_array_equal(np.array(car.read(here())[:5]), states[-1, 0])


def test_sst_validity_sees_each_car_where_it_is_at_the_states_time():
    problem = Problem(OPEN, [4.0, 10.0, 0.0], [34.0, 10.0, 0.0], (CROSSER,))
    car = CarSpace(problem, SSTSettings())
    assert car.free(15.0, 10.0, 0.0, 0)              # the car is still at y = 4
    assert not car.free(15.0, 10.0, 0.0, 30)          # at 3 s its centre is at y = 10
    assert car.free(15.0, 10.0, 0.0, 60)              # and at 6 s gone north
    assert not car.free(15.0, 19.5, 0.0, 0)           # over the border
    assert not car.free(15.0, 10.0, 0.0, problem.horizon_steps + 1)  # no poses known beyond the horizon


# ------------------------------------------------------------------ SST*
def test_sst_passes_a_corridor():
    problem = Problem(CORRIDOR, [4.0, 10.0, 0.0], [34.0, 10.0, 0.0])
    result = plan(problem, "sst", seed=0)
    assert result.success and result.planner == "SST*", result.message
    check_plan(problem, result.trajectory)
    inside = result.trajectory[(result.trajectory[:, 1] > 13) & (result.trajectory[:, 1] < 26)]
    assert len(inside) and np.all(np.abs(inside[:, 2] - 10.0) < 2.5)  # through the lane
    assert 0 < result.samples <= 3000 and f"{result.samples} samples" in result.message
    assert result.time_to_reach >= 29.5 / 4.0 and result.runtime > 0 and len(result.tree) > 0
    again = SST(problem, settings=SSTSettings(seed=0)).plan()  # the same seed, the same plan
    np.testing.assert_array_equal(again.trajectory, result.trajectory)


def test_sst_keeps_clear_of_a_crossing_car():
    """Full throttle along the line meets the crossing car (its rows hit it at about 2.7 s);
    SST's plan, checked against the car at every state's own time, is verified clear of it."""
    problem = Problem(OPEN, [4.0, 10.0, 0.0], [30.0, 10.0, 0.0], (CROSSER,))
    state, step, out, wanted, body = problem.start.copy(), 0, np.empty((1, 5)), np.empty((1, 2)), np.empty(core.RECT)
    hit = False
    while state[0] < 30.0 and not hit:
        step += 1
        hit = core.drive(state, np.array([5.0]), np.array([0.0]), problem.params, problem.packed, 0,
                         problem.npc_centers[step], 1, out, wanted, body)
        state = out[0].copy()
    assert hit and 2.0 < step * problem.dt < 3.5
    result = plan(problem, "sst", seed=2)
    assert result.success, result.message
    check_plan(problem, result.trajectory)


def test_sst_gives_up_on_a_goal_it_cannot_reach():
    problem = Problem(PEN, [8.0, 15.0, 0.0], [40.0, 15.0, 0.0])
    result = plan(problem, "sst", max_samples=300)
    assert not result.success and result.trajectory.shape == (0, 8) and result.time_to_reach is None
    assert result.samples == 300 and "sample limit" in result.message
    result = plan(problem, "sst", time_limit=0.2)
    assert not result.success and "time budget" in result.message and result.runtime < 2


# ------------------------------------------------------------- RRTX-Dubins
def test_rrtx_passes_a_corridor_in_one_plan():
    problem = Problem(CORRIDOR, [4.0, 10.0, 0.0], [34.0, 10.0, 0.0])
    result = plan(problem, "rrtx-dubins", seed=0)
    assert result.success and result.planner == "RRTX-Dubins", result.message
    check_plan(problem, result.trajectory)
    assert result.samples is None and result.rollouts == 1  # one plan: nothing moved
    assert np.all(result.trajectory[:, 4] <= 2.0 + 1e-9)  # its cruise speed


def test_rrtx_replans_around_a_car_it_sees_within_20_m():
    """A car parked on the straight line 26 m ahead is beyond the 20 m the robot looks at
    first: the first plan runs straight through it; nearer, RRTX plans around it."""
    parked = NPCScript(np.array([30.0, 10.0, 0.0, 0.0, 0.0]), np.zeros((1, 2)))
    problem = Problem(Scene("open", (60.0, 20.0)), [4.0, 10.0, 0.0], [56.0, 10.0, 0.0], (parked,))
    result = plan(problem, "rrtx-dubins", seed=1)
    assert result.success, result.message
    check_plan(problem, result.trajectory)
    assert result.rollouts >= 2
    first = result.tree[0]  # the first plan's path (x, y), made before the car was seen
    np.testing.assert_allclose(problem.npc_centers[0, 0], [31.25, 10.0, 0.0])  # the car's body centre
    assert np.any((np.abs(first[:, 0] - 31.25) < 1.9) & (np.abs(first[:, 1] - 10.0) < 2.0))  # through it
    traj = result.trajectory
    assert np.abs(traj[(traj[:, 1] > 26) & (traj[:, 1] < 34), 2] - 10.0).min() > 1.5  # around it


def test_rrtx_gives_up_on_a_goal_it_cannot_reach():
    problem = Problem(PEN, [8.0, 15.0, 0.0], [40.0, 15.0, 0.0])
    result = plan(problem, "rrtx-dubins", plan_samples=200, max_time=5.0)
    assert not result.success and result.trajectory.shape == (0, 8)
    assert "did not reach the goal in 5 s" in result.message and result.rollouts == 5  # one try a second
    result = plan(problem, "rrtx-dubins", time_limit=0.5)
    assert not result.success and "time budget" in result.message and result.runtime < 3


# ----------------------------------------------------------------- wiring, bad input
def test_both_are_planners_without_a_policy():
    assert {"sst", "rrtx-dubins"} <= set(PLANNERS)
    assert not PLANNERS["sst"].takes_policy and not PLANNERS["rrtx-dubins"].takes_policy
    problem = Problem(OPEN, [4.0, 10.0, 0.0], [34.0, 10.0, 0.0])
    for name in ("sst", "rrtx-dubins"):
        with pytest.raises(PlanningError, match="takes no policy"):
            plan(problem, name, "some/policy.zip")
        with pytest.raises(PlanningError, match="takes no steer"):
            plan(problem, name, steer=object())
        with pytest.raises(PlanningError, match=f"unknown setting 'n_neighbors' for {name}; its settings are"):
            plan(problem, name, n_neighbors=3)
    with pytest.raises(PlanningError, match="takes SSTSettings"):
        SST(problem, settings=RRTXSettings())


@pytest.mark.parametrize("name, setting, value", [
    ("sst", "max_samples", -1), ("sst", "control_steps", (0, 5)), ("sst", "control_steps", (9, 3)),
    ("sst", "pruning_radius", 0.0), ("sst", "goal_bias", 1.5), ("sst", "time_weight", -1.0),
    ("sst", "margin", -0.1), ("sst", "tolerance", (0.5,)), ("sst", "seed", -1),
    ("rrtx-dubins", "plan_samples", 0), ("rrtx-dubins", "replan_period", 0.0), ("rrtx-dubins", "sensing_radius", -5),
    ("rrtx-dubins", "cruise_speed", math.nan), ("rrtx-dubins", "goal_bias", 2), ("rrtx-dubins", "progress", 1)])
def test_a_bad_setting_is_refused(name, setting, value):
    with pytest.raises(PlanningError, match=f"^{setting} must be .*, got "):
        plan(Problem(OPEN, [4.0, 10.0, 0.0], [34.0, 10.0, 0.0]), name, **{setting: value})


def test_bad_states_are_the_problems_errors():
    with pytest.raises(PlanningError, match="start .* inside an obstacle"):
        plan(Problem(CORRIDOR, [20.0, 3.0, 0.0], [34.0, 10.0, 0.0]), "sst")
    with pytest.raises(PlanningError, match="start must be"):
        Problem(OPEN, [1.0, 2.0], [34.0, 10.0, 0.0])
    with pytest.raises(PlanningError, match="moving car"):
        Problem(OPEN, CROSSER.state, [34.0, 10.0, 0.0], (CROSSER,))


def test_without_ompl_the_names_say_how_to_install_it(monkeypatch):
    problem = Problem(OPEN, [4.0, 10.0, 0.0], [34.0, 10.0, 0.0])
    monkeypatch.setitem(sys.modules, "ompl", None)  # import ompl now raises ImportError
    for name in ("sst", "rrtx-dubins"):
        with pytest.raises(PlanningError, match=r'pip install "polamp\[ompl\]"'):
            plan(problem, name)


def test_the_cli_runs_them(tmp_path, capsys):
    from polamp.cli import main

    assert main(["plan", "--planner", "sst", "--static", "--map", "map1", "--max-samples", "20",
                 "--out", str(tmp_path / "sst")]) == 1  # no plan in 20 samples, but a record of the search
    assert (tmp_path / "sst" / "plan.json").exists() and '"samples": 20' in capsys.readouterr().out
    assert main(["plan", "--planner", "rrtx-dubins", "--checkpoint", "x.zip", "--out", str(tmp_path / "r")]) == 2
    assert "takes no policy" in capsys.readouterr().err


def test_the_sweeps_leave_rrtxs_samples_out_of_the_mean():
    from polamp.sweeps import summarise

    rows = [{"success": True, "time_to_reach_s": 60.0, "samples": None, "runtime_s": 2.0},
            {"success": False, "time_to_reach_s": None, "samples": None, "runtime_s": 4.0}]
    assert summarise(rows) == {"queries": 2, "sr": 50.0, "ttr": 60.0, "samples": None, "runtime": 3.0,
                               "median_runtime": 3.0}
    assert summarise([{**rows[0], "samples": 900}, {**rows[0], "samples": 100}])["samples"] == 500
