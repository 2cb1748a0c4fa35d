"""The safety filter against hand-computed braking distances (planners.safety).

The car: 5 m/s^2, dt = 0.1 s. Braking from 3 m/s covers 0.25 + 0.20 + 0.15 + 0.10 + 0.05 = 0.75 m
(each step moves v_new * dt); keeping 3 m/s one step first adds 0.30 (1.05 m); full throttle to
3.5 m/s first covers 0.35 + 1.05 = 1.40 m.
"""

import math

import numpy as np
import pytest

from planners import safety
from polamp_env import core
from scenarios import kinematics
from scenarios.kinematics import CarShape, VehicleLimits

P = core.car_params(VehicleLimits(), CarShape())
SCENE = core.pack_scenes([np.zeros((0, 5))], [(60.0, 60.0)], border=True)
HORIZON = 20  # steps: 2 s
START = np.array([10.0, 30.0, 0.0, 3.0, 0.0])


def parked_ahead(gap: float, steps: int = 40) -> np.ndarray:
    """One car standing ``gap`` m beyond the robot's front bumper, for ``steps`` steps."""
    front = START[0] + P[core.CENTER_OFFSET] + P[core.HALF_LENGTH]
    centre = (front + gap + P[core.HALF_LENGTH], START[1], 0.0)
    return np.tile(np.array(centre), (steps, 1, 1))


def run_filter(control, table, state=START, now=0):
    control = np.array(control, dtype=np.float64)
    changed = safety.filter_control(state, control, now, HORIZON, P, SCENE, table, table.shape[1],
                                    safety.workspace(table.shape[1]))
    return changed, control


def test_a_safe_action_passes_unchanged():
    changed, control = run_filter([5.0, 0.1], parked_ahead(gap=2.0))
    assert not changed and control.tolist() == [5.0, 0.1]


def test_full_throttle_at_a_parked_car_1_m_ahead_becomes_a_straight_brake():
    # 1.40 m (throttle) and 1.05 m (keep speed) hit the car 1.0 m ahead; braking now (0.75 m) does
    # not, and of the brakes the one with the policy's own steering (0) is the nearest
    changed, control = run_filter([5.0, 0.0], parked_ahead(gap=1.0))
    assert changed and control.tolist() == [-5.0, 0.0]


def test_keeping_the_speed_is_kept_where_it_still_stops_in_time():
    # gap 1.2 m: keeping 3 m/s (1.05 m) is safe, throttle (1.40 m) is not; a = 0 is nearer a = 5
    changed, control = run_filter([5.0, 0.0], parked_ahead(gap=1.2))
    assert changed and control.tolist() == [0.0, 0.0]


def test_no_car_near_means_no_change_even_towards_a_wall():
    far = np.tile(np.array([55.0, 5.0, 0.0]), (40, 1, 1))
    changed, control = run_filter([5.0, 0.0], far, state=np.array([50.0, 30.0, 0.0, 4.0, 0.0]))
    assert not changed and control.tolist() == [5.0, 0.0]


def test_a_car_that_will_drive_into_the_standing_robot_leaves_no_safe_action_and_it_brakes():
    # the robot at rest; a car comes up from below at 4 m/s and crosses the robot's body in 1-2 s:
    # at rest no action moves it more than 0.05 m in one step, so nothing is safe
    still = np.array([10.0, 30.0, 0.0, 0.0, 0.0])
    x = still[0] + P[core.CENTER_OFFSET]
    ys = 30.0 - 6.0 + 0.4 * np.arange(40)
    table = np.stack([np.stack([np.full(40, x), ys, np.full(40, math.pi / 2)], axis=1)], axis=1)
    changed, control = run_filter([0.0, 0.2], table, state=still)
    assert changed and control.tolist() == [0.0, 0.2]


def test_beyond_the_cars_known_future_nothing_is_refused():
    changed, control = run_filter([5.0, 0.0], parked_ahead(gap=1.0, steps=1))
    assert not changed


@pytest.mark.parametrize("bad", [-1.0, math.nan, "2"])
def test_a_bad_horizon_is_named(bad):
    with pytest.raises(ValueError, match="safety_horizon"):
        safety.horizon_steps(bad, 0.1)


# ---------------------------------------------------------------- inside RL-Steer

@pytest.fixture(scope="module")
def full_throttle():
    """The shipped policy's layers with the output forced to full throttle, straight on."""
    from numba.typed import List

    from agents.policy import DYNAMIC
    from planners import policy_net

    net = policy_net(DYNAMIC)  # a fresh load: the layers changed below are this object's own
    weights, biases = [w.copy() for w in net.weights], [b.copy() for b in net.biases]
    weights[-1][:] = 0.0
    biases[-1][:] = np.array([1.0, 0.0])
    net.weights, net.biases = List(weights), List(biases)
    return net


def test_in_rl_steer_the_filter_stops_a_policy_that_drives_into_a_parked_car(full_throttle):
    from planners.problem import Problem
    from planners.steer import RLSteer
    from scenarios.scene import NPCScript, Scene

    start = np.array([10.0, 30.0, 0.0, 0.0, 0.0])
    front = start[0] + P[core.CENTER_OFFSET] + P[core.HALF_LENGTH]
    npc_rear_axle = front + 6.0 + P[core.HALF_LENGTH] - P[core.CENTER_OFFSET]  # its rear bumper 6 m ahead
    parked = NPCScript(np.array([npc_rear_axle, 30.0, 0.0, 0.0, 0.0]), np.zeros((1, 2)))
    goal = np.array([45.0, 30.0, 0.0, 0.0, 0.0])
    problem = Problem(Scene("open", (60.0, 60.0)), start, goal, (parked,), horizon=30.0)
    problem = problem.for_policy(full_throttle.trained_env)
    target = goal[None]
    blind = RLSteer(full_throttle, problem, max_steps=100).steer(start[None], np.zeros(1, dtype=np.int64), target)[0]
    safe = RLSteer(full_throttle, problem, max_steps=100, safety_horizon=2.0).steer(
        start[None], np.zeros(1, dtype=np.int64), target)[0]
    assert blind.outcome == "collision"
    assert safe.outcome == "timeout"  # it stood behind the car to the end of its steps
    nose = safe.states[:, 0] + P[core.CENTER_OFFSET] + P[core.HALF_LENGTH]
    assert nose.max() < front + 6.0 and safe.states[-1, 3] == 0.0
    assert safe.controls[0, 0] == pytest.approx(P[core.A_MAX])  # far from the car it let the policy drive


def test_partial_extensions_keep_the_braked_prefix_of_rollouts_that_do_not_arrive(full_throttle):
    """A policy that cannot turn arrives only where a target lies straight ahead, at full speed;
    without partial extensions no node is at rest. With them the tree grows by the kept prefixes:
    each ends at rest, stood there at least 3 s, and its path is clear of the box and the car (the
    independent verifier's check)."""
    from planners.problem import Problem
    from planners.result import stitch
    from planners.rrt import POLAMPRRT, RRTSettings
    from planners.verify import verify
    from scenarios.scene import Box, NPCScript, Scene

    start = np.array([10.0, 30.0, 0.0, 0.0, 0.0])
    parked = NPCScript(np.array([30.0, 30.0, 0.0, 0.0, 0.0]), np.zeros((1, 2)))
    scene = Scene("open", (60.0, 60.0), (Box(20.0, 45.0, 0.0, 4.0, 2.0),))
    problem = Problem(scene, start, np.array([50.0, 10.0, 0.0, 0.0, 0.0]), (parked,), horizon=60.0)
    grown = {}
    for partial in (0.0, 3.0):
        settings = RRTSettings(max_samples=8, seed=0, partial=partial, goal_distance=1.0)
        search = POLAMPRRT(problem, full_throttle, settings)
        search.plan()
        grown[partial] = search
    plain, tree = grown[0.0].tree, grown[3.0].tree
    assert all(plain.states[node, 3] != 0.0 for node in range(1, plain.size))
    kept = [node for node in range(1, tree.size) if tree.states[node, 3] == 0.0]
    assert kept and tree.size > plain.size
    for node in kept:
        segment = tree.segments[node]
        assert np.all(segment.states[-31:, 3] == 0.0)  # 3 s at rest at its end
        traj = stitch(tree.path(node), problem.dt)
        steps = np.rint(traj[:, 0] / problem.dt).astype(np.int64)
        checked = verify(traj, problem.size, problem.scene.box_array(), problem.npc_poses_at_steps(steps),
                         traj[-1, 1:6], problem.car, problem.limits, problem.start)
        assert checked.ok, checked.problems


@pytest.mark.parametrize("choices, waited", [((), None), ((1.0,), None), ((1.0, 4.0), 4.0)])
def test_a_steer_goes_on_after_the_shortest_wait_that_lets_the_crossing_car_pass(full_throttle, choices, waited):
    """Full throttle from rest to 15 m ahead: the body sweeps x = 17-19 m from about 1.4 s to 2.8 s
    after it sets off, while a car crossing at x = 18 m (4 m/s) fills the lane from about 1.8 s to
    3.2 s. At once or after 1 s they meet; after 4 s it is gone. Standing meanwhile is safe."""
    from planners.problem import Problem
    from planners.rrt import POLAMPRRT, RRTSettings
    from scenarios.scene import NPCScript, Scene

    start = np.array([10.0, 30.0, 0.0, 0.0, 0.0])
    offset = P[core.CENTER_OFFSET]
    crossing = NPCScript(np.array([18.0, 20.0 - offset, math.pi / 2, 4.0, 0.0]), np.zeros((1, 2)))
    problem = Problem(Scene("open", (60.0, 80.0)), start, np.array([50.0, 70.0, 0.0, 0.0, 0.0]), (crossing,),
                      horizon=60.0).for_policy(full_throttle.trained_env)
    search = POLAMPRRT(problem, full_throttle, RRTSettings(wait_choices=choices))
    target = np.array([[25.0, 30.0, 0.0, 0.0, 0.0]])
    (hold, segment), = search.steer_or_wait([0], target, (1.0, math.radians(20)), 80)
    if waited is None:
        assert not segment.reached and hold is None
    else:
        assert segment.reached and len(hold.controls) == round(waited / problem.dt)
        assert segment.first_step == hold.last_step


def test_a_sample_beyond_a_wall_still_extends_along_a_circle_the_car_can_drive(full_throttle):
    """In a 6 m corridor a sample 20 m to the side asks for a turn into the wall: no tangent circle
    is clear; ``reachable_target`` finds one along the corridor, its end inside it (shapely)."""
    from shapely.geometry import Polygon as ShapelyPolygon

    from planners.problem import Problem
    from planners.rrt import POLAMPRRT, RRTSettings
    from scenarios.scene import Box, Scene

    walls = (Box(50.0, 26.0, 0.0, 100.0, 2.0), Box(50.0, 34.0, 0.0, 100.0, 2.0))  # the lane is y = 27-33
    start = np.array([10.0, 30.0, 0.0, 0.0, 0.0])
    problem = Problem(Scene("corridor", (100.0, 60.0), walls), start, np.array([90.0, 30.0, 0.0, 0.0, 0.0]))
    search = POLAMPRRT(problem, full_throttle, RRTSettings(reach_tries=16, seed=3))
    sample = np.array([15.0, 50.0, 1.5, 0.0, 0.0])
    assert not search.reachable(0, search.extend(0, sample))  # Alg. 1 drops this sample
    point = search.reachable_target(0, sample)
    assert point is not None
    body = ShapelyPolygon(kinematics.footprint(point))
    assert not any(body.intersects(ShapelyPolygon(kinematics.box_corners(b.x, b.y, b.theta, b.length, b.width)))
                   for b in walls)
    assert 2.0 - 1e-9 <= math.hypot(point[0] - start[0], point[1] - start[1]) <= 10.0 + 1e-9
    blocked = POLAMPRRT(problem, full_throttle, RRTSettings(reach_tries=0, seed=3))
    assert blocked.reachable_target(0, sample) is None
