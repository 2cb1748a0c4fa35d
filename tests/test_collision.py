"""Exact collision: known overlaps and near misses, rotated bodies, moving NPCs, the border."""

import math

import numpy as np
import pytest
from shapely.geometry import Polygon

from polamp_env.world import World
from scenarios import kinematics
from tests.conftest import make_env

CAR = (3.8, 2.0)


def world_with(boxes, size=(100.0, 100.0)):
    return World(size, np.array(boxes, dtype=float).reshape(-1, 5), 0, CAR, CAR)


@pytest.mark.parametrize("gap, hit", [(0.01, False), (-0.01, True), (0.5, False), (-1.0, True)])
def test_box_ahead(gap, hit):
    # robot centre (50, 50) heading 0: front bumper at x = 51.9; box 2 m long starts at 51.9 + gap
    world = world_with([[51.9 + gap + 1.0, 50, 0, 2, 2]])
    world.place_robot((50, 50, 0))
    assert world.robot_collides() is hit


@pytest.mark.parametrize("gap, hit", [(0.01, False), (-0.01, True)])
def test_robot_turned_90_degrees_meets_box_with_its_side(gap, hit):
    # heading pi/2: the body spans x in [49, 51]; a box whose left face is at 51 + gap
    world = world_with([[51 + gap + 0.5, 50, 0, 1, 1]])
    world.place_robot((50, 50, math.pi / 2))
    assert world.robot_collides() is hit


def test_rotated_bodies_agree_with_shapely(rng):
    checked = 0
    while checked < 300:
        box = [rng.uniform(45, 55), rng.uniform(45, 55), rng.uniform(-3, 3), rng.uniform(0.5, 5), rng.uniform(0.5, 3)]
        pose = (50.0, 50.0, rng.uniform(-3, 3))
        robot = Polygon(kinematics.box_corners(*pose, *CAR))
        obstacle = Polygon(kinematics.box_corners(*box))
        if abs(robot.distance(obstacle)) < 1e-6 and not robot.intersects(obstacle):
            continue  # touching within rounding: no independent verdict
        if robot.intersects(obstacle) and robot.intersection(obstacle).area < 1e-9:
            continue
        world = world_with([box])
        world.place_robot(pose)
        assert world.robot_collides() == robot.intersects(obstacle), (box, pose)
        checked += 1


def test_npc_driving_into_the_stopped_robot_hits_at_the_predicted_step():
    # robot centre (50, 50) heading 0, front at 51.9; NPC facing it, its front 3.05 m away,
    # coming at 2 m/s (0.2 m a step): the gap closes between step 15 (0.05 m) and 16 (-0.15 m)
    npc_center_x = 51.9 + 3.05 + 1.9
    npc_rear_axle_x = npc_center_x + 1.25  # heading pi: the rear axle is behind the centre, at +x
    env = make_env(map_size=[100, 100], start=[48.75, 50, 0, 0, 0], goal=[10, 10, 0, 0, 0],
                   npcs=[{"state": [npc_rear_axle_x, 50, math.pi, 2.0, 0.0], "controls": [[0.0, 0.0]]}])
    env.reset(seed=0)
    for k in range(1, 20):  # noqa: B007 (k, the step that ended it, is checked below)
        _, reward, terminated, _, info = env.step(np.array([-1.0, 0.0]))
        if terminated:
            break
    assert k == 16 and info["is_collision"] and not info["is_success"]
    assert info["r_col"] == -1.0 and reward < -8.0


def test_npc_passing_alongside_is_a_near_miss():
    # the NPC drives past on a parallel lane 5 cm beside the robot's side
    env = make_env(map_size=[100, 100], start=[48.75, 50, 0, 0, 0], goal=[10, 10, 0, 0, 0],
                   npcs=[{"state": [30.0, 50 + 2.0 + 0.05, 0.0, 4.0, 0.0], "controls": [[0.0, 0.0]]}])
    env.reset(seed=0)
    for _ in range(100):
        _, _, terminated, _, info = env.step(np.array([-1.0, 0.0]))
        assert not terminated
    assert env.unwrapped.traffic.states_at_step(100)[0, 0] > 60  # it did drive past


def test_driving_into_the_border_ends_the_episode():
    # centre at x = 95, front at 96.9, heading +x at 4 m/s (0.4 m a step): the wall at
    # x = 100 is reached on the 8th step (96.9 + 3.2 > 100 > 96.9 + 2.8)
    env = make_env(map_size=[100, 60], start=[93.75, 30, 0, 4.0, 0], goal=[10, 30, 0, 0, 0])
    env.reset(seed=0)
    for k in range(1, 20):  # noqa: B007 (k, the step that ended it, is checked below)
        _, _, terminated, _, info = env.step(np.array([0.0, 0.0]))
        if terminated:
            break
    assert k == 8 and info["is_collision"]
