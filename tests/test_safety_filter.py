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
                                    *safety.workspace(table.shape[1]))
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
