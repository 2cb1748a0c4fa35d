"""The arcs of POLAMP-A*'s motion primitives as tasks (the ``lot-arcs`` training stage).

Ends against the circle in closed form, freedom against a hand-placed wall, and the stage's
targets against POLAMP-A*'s own primitives from the same pose.
"""

import math

import numpy as np
import pytest

from scenarios.generators import arc_tasks, free_arcs, pose_is_free
from scenarios.geometry import corners_of
from scenarios.kinematics import CarShape, arc_ends
from scenarios.scene import Box, Scene

L = CarShape().wheelbase


def test_arc_ends_lie_on_the_turning_circle_forward_and_backward():
    gamma = math.pi / 6
    ends = arc_ends([10.0, 5.0, 0.0], [2.0, -2.0], [0.0, gamma], 3.0, L)
    assert ends.shape == (4, 5) and np.all(ends[:, 3:] == 0.0)  # at rest; speed-major order
    np.testing.assert_allclose(ends[0, :3], [16.0, 5.0, 0.0], atol=1e-12)   # 6 m straight ahead
    np.testing.assert_allclose(ends[2, :3], [4.0, 5.0, 0.0], atol=1e-12)    # 6 m straight back
    radius = L / math.tan(gamma)
    turn = 6.0 / radius  # arc length over radius
    # left turn about the centre (10, 5 + R): forwards to angle +turn, backwards to -turn
    np.testing.assert_allclose(ends[1, :3], [10 + radius * math.sin(turn), 5 + radius * (1 - math.cos(turn)), turn],
                               atol=1e-9)
    np.testing.assert_allclose(ends[3, :3], [10 - radius * math.sin(turn), 5 + radius * (1 - math.cos(turn)), -turn],
                               atol=1e-9)


def test_an_arc_is_free_only_if_the_car_clears_every_box_along_it():
    # a 1 x 2 m post 4.25 m ahead of the rear axle, between the car's front now (x = 13.15) and its
    # tail after the straight arc (15.35): that arc's end pose is free, the way to it is not; the
    # turns hit it too (the front corner at 6.2 m from the turning centre (10, 24.33) sweeps through
    # y = 19.4 at x = 13.75); every arc backwards is clear
    scene = Scene("post", (40.0, 40.0), (Box(14.25, 20.0, 0.0, 1.0, 2.0),))
    start = np.array([10.0, 20.0, 0.0, 0.0, 0.0])
    speeds, steering = [2.0, -2.0], [-math.pi / 6, 0.0, math.pi / 6]
    free = free_arcs(start, speeds, steering, 3.0, scene.size, corners_of(scene.boxes))
    assert free.tolist() == [False, False, False, True, True, True]
    ends = arc_ends(start, speeds, steering, 3.0, L)
    assert pose_is_free(ends[1], scene.size, corners_of(scene.boxes))  # the end is free, the way to it is not
    tasks = arc_tasks(scene, [start], speeds, steering, 3.0)
    assert len(tasks) == 3 and all(np.array_equal(t.start, start) and t.goal[0] < 10.0 for t in tasks)


def test_the_lot_arcs_stage_asks_what_polamp_astar_asks_in_a_lot():
    from agents.policy import REVERSE
    from agents.stages import ARC_DURATION, ARC_SPEED, ARC_STEERING, LOT_ENV, lot_arc_scenes, stage
    from planners.astar import AStarSettings, POLAMPAStar
    from planners.problem import Problem
    from polamp_env.batched import BatchedParkingEnv
    from polamp_env.config import default_config, vehicle_model

    defaults = AStarSettings()
    assert (ARC_SPEED, ARC_DURATION, ARC_STEERING) == (defaults.speed, defaults.horizon, defaults.n_steering)
    _, limits = vehicle_model({**default_config(), **LOT_ENV})
    assert -limits.v_min >= ARC_SPEED  # backwards at the same speed
    lot = lot_arc_scenes("lots-val", 2, 2029)[0]
    task = lot.tasks[0]
    by_start = [t.goal for t in lot.tasks if np.array_equal(t.start, task.start)]
    # POLAMP-A*'s primitives from the same pose (a reverse problem; the policy is never run)
    problem = Problem(lot, task.start, task.goal, config=dict(LOT_ENV))
    search = POLAMPAStar(problem, REVERSE)
    primitives = search.primitives(0)  # those whose end pose is free: a superset of the free arcs
    for goal in by_start:
        assert np.abs(primitives - goal).max(axis=1).min() < 1e-9
    current = stage("lot-arcs", 1)
    assert current.env == LOT_ENV and len(current.train) == 300
    assert sum(len(s.tasks) for s in current.validation) == 600
    behind = sum(len(s.tasks) for s in current.report["behind"])
    assert 0.3 < behind / 600 < 0.7  # about half the arcs back up
    starts = np.array([t.start for s in current.validation for t in s.tasks])
    assert 0.3 < np.mean(starts[:, 3] != 0.0) < 0.7  # half of them arrive moving, as the search's nodes do
    assert starts[:, 3].max() <= 4.0 and starts[:, 3].min() >= -2.0 and np.abs(starts[:, 4]).max() <= math.pi / 6
    for scene in current.validation[:3]:
        corners = corners_of(scene.boxes)
        for t in scene.tasks:
            assert t.goal[3] == t.goal[4] == 0.0
            assert pose_is_free(t.start, scene.size, corners) and pose_is_free(t.goal, scene.size, corners)
            assert math.dist(t.start[:2], t.goal[:2]) == pytest.approx(6.0, abs=1.3)  # chords of 6 m arcs
    env = BatchedParkingEnv(len(starts), {"scene": list(current.validation), **current.env, "task_index": None})
    pairs = [(i, t) for i, s in enumerate(current.validation) for t in s.tasks]
    for j, (i, t) in enumerate(pairs):  # the env takes every start, moving ones too
        env.reset_one(j, t, i)
    np.testing.assert_allclose(env.state[:, 3], starts[:, 3])


def test_the_lot_stops_stage_drives_the_arcs_from_rest_to_rest_out_of_and_into_the_poses():
    from agents.stages import ARC_DURATION, ARC_SPEED, ARC_STEERING, STOP_SPEED, lot_arc_scenes, stage
    from scenarios.kinematics import VehicleLimits

    plain = lot_arc_scenes("lots-val", 2, 2029)[0]
    stops = lot_arc_scenes("lots-val", 2, 2029, None, STOP_SPEED)[0]
    out = [t for t in plain.tasks if t.start[3] == 0.0]  # from the lot's own poses, at rest
    at_rest = [t for t in stops.tasks if t.start[3] == 0.0]
    assert len(out) > 10 and len(at_rest) == 2 * len(out)
    for t, same, into in zip(out, at_rest[:len(out)], at_rest[len(out):]):
        assert np.array_equal(t.start, same.start) and np.array_equal(t.goal, same.goal)
        assert np.array_equal(into.start, t.goal) and np.array_equal(into.goal, t.start)
    gamma_max = VehicleLimits().gamma_max
    steering = np.linspace(-gamma_max, gamma_max, ARC_STEERING)
    for into in at_rest[len(out):][:20]:  # each is one primitive: some arc from its start ends at its goal
        ends = arc_ends(into.start, [ARC_SPEED, -ARC_SPEED], steering, ARC_DURATION, L)
        assert np.abs(ends[:, :2] - into.goal[:2]).max(axis=1).min() < 1e-9
    assert max(abs(t.start[3]) for t in stops.tasks) <= STOP_SPEED  # the moving starts, too, nearly stopped
    assert all(t.goal[3] == 0.0 for t in stops.tasks)
    current = stage("lot-stops", 1)
    assert current.env["goal_tolerance"] == {"speed": STOP_SPEED} and current.target == 0.90
    assert sum(len(s.tasks) for s in current.validation) == 600 and len(current.train) == 300
