"""The plan verifier against trajectories built by a second implementation of the car model
(``scenarios.kinematics``), clean and with planted faults."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planners.verify import verify, verify_record
from scenarios.kinematics import CarShape, VehicleLimits, rollout

DT = 0.1
SIZE = (60.0, 40.0)


def drive(start, controls, steps_per_row=10) -> np.ndarray:
    """Rows (t, x, y, theta, v, gamma, a, omega) of the reference model under piecewise controls."""
    controls = np.asarray(controls, dtype=float)
    n = len(controls) * steps_per_row
    states = rollout(np.asarray(start, dtype=float), controls, n, steps_per_row)
    limits = VehicleLimits()
    per_step = np.repeat(controls, steps_per_row, axis=0)
    per_step = np.column_stack([np.clip(per_step[:, 0], -limits.a_max, limits.a_max),
                                np.clip(per_step[:, 1], -limits.omega_max, limits.omega_max)])
    per_step = np.vstack([per_step, [0.0, 0.0]])
    t = np.arange(len(states)) * DT
    return np.column_stack([t, states, per_step])


@pytest.fixture
def straight() -> np.ndarray:
    # accelerate for 1 s, cruise, brake to a stop: 10 m/s^2-free, all within limits
    return drive([5.0, 20.0, 0.0, 0.0, 0.0], [[2.0, 0.0]] + [[0.0, 0.0]] * 3 + [[-2.0, 0.0]])


def goal_of(traj: np.ndarray) -> np.ndarray:
    return np.concatenate([traj[-1, 1:4], [0.0, 0.0]])


def no_npcs(traj):
    return np.zeros((0, len(traj), 3))


def test_clean_trajectory_passes(straight):
    result = verify(straight, SIZE, np.zeros((0, 5)), no_npcs(straight), goal_of(straight), start=straight[0, 1:6])
    assert result.ok, result.problems
    # the car moved as integrated by hand: 1 s at 2 m/s^2 -> 1 m, 3 s at 2 m/s -> 6 m, braking 1 s -> 1 m
    assert straight[-1, 1] - straight[0, 1] == pytest.approx(8.0, abs=0.11)


def test_a_turning_trajectory_passes():
    traj = drive([10.0, 10.0, 0.3, 1.0, 0.0], [[1.0, 0.2], [0.0, 0.2], [0.0, -0.25], [0.5, 0.0], [-3.0, 0.0]])
    result = verify(traj, SIZE, np.zeros((0, 5)), no_npcs(traj), goal_of(traj))
    assert result.ok, result.problems


def test_box_on_the_path_is_found(straight):
    boxes = np.array([[9.0, 20.0, 0.3, 1.0, 1.0]])
    result = verify(straight, SIZE, boxes, no_npcs(straight), goal_of(straight))
    assert not result.ok
    assert "static box 0" in result.problems[0]


def test_box_beside_the_path_is_fine(straight):
    boxes = np.array([[9.0, 22.6, 0.0, 1.0, 1.0]])  # car's side at y = 21, box from 22.1
    assert verify(straight, SIZE, boxes, no_npcs(straight), goal_of(straight)).ok


def test_jump_in_state_is_found(straight):
    bad = straight.copy()
    bad[12:, 1] += 0.3
    result = verify(bad, SIZE, np.zeros((0, 5)), no_npcs(bad), goal_of(bad))
    assert not result.ok and "jump" in result.problems[0] and result.first_bad_row == 12


def test_control_out_of_bounds_is_found(straight):
    bad = straight.copy()
    bad[3, 6] = 6.0
    result = verify(bad, SIZE, np.zeros((0, 5)), no_npcs(bad), goal_of(bad))
    assert not result.ok and any("a = 6 outside" in p for p in result.problems)


def test_speed_out_of_bounds_is_found():
    traj = drive([5.0, 20.0, 0.0, 3.9, 0.0], [[0.0, 0.0]])
    traj[:, 4] = 4.5  # claims 4.5 m/s everywhere
    result = verify(traj, SIZE, np.zeros((0, 5)), no_npcs(traj), goal_of(traj))
    assert not result.ok and any("v = 4.5 outside" in p for p in result.problems)


def test_border_is_a_wall():
    traj = drive([50.0, 20.0, 0.0, 4.0, 0.0], [[0.0, 0.0]] * 3)  # 12 m east from x = 50: the nose leaves at 60
    result = verify(traj, SIZE, np.zeros((0, 5)), no_npcs(traj), goal_of(traj))
    assert not result.ok and "right border" in result.problems[0]


def test_npc_passing_through_between_stamps_is_found(straight):
    """An NPC that jumps 12 m across the car's path within one step: clear at both stamps,
    overlapping in between."""
    n = len(straight)
    npc = np.zeros((1, n, 3))
    x_car = straight[20, 1] + 1.25  # the car's body centre at row 20
    npc[0, :21] = [x_car, 8.0, 0.0]
    npc[0, 21:] = [x_car, 32.0, 0.0]
    at_stamps_only = [abs(npc[0, k, 1] - straight[k, 2]) > 2.0 for k in range(n)]
    assert all(at_stamps_only)  # no overlap at any stamp
    result = verify(straight, SIZE, np.zeros((0, 5)), npc, goal_of(straight))
    assert not result.ok
    assert "NPC 0" in result.problems[0] and "between stamps" in result.problems[0]


def test_npc_crossing_far_away_is_fine(straight):
    n = len(straight)
    npc = np.zeros((1, n, 3))
    npc[0, :21] = [40.0, 8.0, 0.0]
    npc[0, 21:] = [40.0, 32.0, 0.0]
    assert verify(straight, SIZE, np.zeros((0, 5)), npc, goal_of(straight)).ok


def test_npc_sharing_the_lane_ahead_is_found(straight):
    """A car standing in the lane, found at the stamp where the fronts meet (hand-computed)."""
    n = len(straight)
    npc = np.tile([12.0, 20.0, 0.0], (1, n, 1))  # rear bumper at 10.1; the car's nose reaches 10.1 at x = 6.95
    result = verify(straight, SIZE, np.zeros((0, 5)), npc, goal_of(straight))
    assert not result.ok and "NPC 0" in result.problems[0]
    row = result.first_bad_row
    nose = straight[:, 1] + 3.8 - 0.65
    assert nose[row] >= 10.1 - 1e-9 and nose[row - 1] < 10.1


def test_goal_missed_is_found(straight):
    goal = goal_of(straight).copy()
    goal[0] += 0.8
    result = verify(straight, SIZE, np.zeros((0, 5)), no_npcs(straight), goal)
    assert not result.ok and "from the goal" in result.problems[-1]
    goal = goal_of(straight).copy()
    goal[2] += math.radians(12)
    assert not verify(straight, SIZE, np.zeros((0, 5)), no_npcs(straight), goal).ok


def test_record_round_trip(straight):
    car, lim = CarShape(), VehicleLimits()
    record = {"trajectory": straight.round(6).tolist(), "scene": {"size": list(SIZE), "boxes": []},
              "npc_poses": {"poses": []}, "start": straight[0, 1:6].tolist(), "goal": goal_of(straight).tolist(),
              "car": {"length": car.length, "width": car.width, "wheelbase": car.wheelbase,
                      "rear_overhang": car.rear_overhang},
              "limits": {"a_max": lim.a_max, "omega_max": lim.omega_max, "v_min": lim.v_min, "v_max": lim.v_max,
                         "gamma_max": lim.gamma_max, "dt": lim.dt}}
    assert verify_record(record).ok
