"""The car model against eq. 1 in closed form, and the compiled kernels against numpy."""

import math

import numpy as np
import pytest

from polamp_env import core
from scenarios import kinematics
from scenarios.kinematics import CarShape, VehicleLimits
from tests.conftest import make_env

L = 2.5


def drive(env, actions):
    states = [env.unwrapped.state.copy()]
    for action in actions:
        env.step(action)
        states.append(env.unwrapped.state.copy())
    return np.array(states)


def test_straight_line_at_constant_speed():
    env = make_env(map_size=[200, 40], start=[10, 20, 0, 3.0, 0], goal=[190, 20, 0, 0, 0], max_steps=500)
    env.reset(seed=0)
    states = drive(env, [np.zeros(2)] * 100)
    t = 0.1 * np.arange(101)
    np.testing.assert_allclose(states[:, 0], 10 + 3.0 * t, atol=1e-9)
    np.testing.assert_allclose(states[:, 1], 20, atol=1e-12)
    np.testing.assert_allclose(states[:, 2], 0, atol=1e-12)


@pytest.mark.parametrize("gamma", [0.3, -0.45, 0.05])
def test_constant_steering_follows_the_circle_of_radius_L_over_tan_gamma(gamma):
    x0, y0, th0, v = 50.0, 50.0, 0.4, 2.0
    env = make_env(map_size=[100, 100], start=[x0, y0, th0, v, gamma], goal=[90, 90, 0, 0, 0], max_steps=500)
    env.reset(seed=0)
    states = drive(env, [np.zeros(2)] * 150)
    radius = L / math.tan(gamma)
    cx, cy = x0 - radius * math.sin(th0), y0 + radius * math.cos(th0)
    np.testing.assert_allclose(np.hypot(states[:, 0] - cx, states[:, 1] - cy), abs(radius), atol=1e-9)
    t = 0.1 * np.arange(151)
    heading = th0 + v * t / radius
    np.testing.assert_allclose(np.cos(states[:, 2]), np.cos(heading), atol=1e-9)
    np.testing.assert_allclose(np.sin(states[:, 2]), np.sin(heading), atol=1e-9)
    # and the position on the circle is where the closed form puts it at time t
    np.testing.assert_allclose(states[:, 0], cx + radius * np.sin(heading), atol=1e-9)
    np.testing.assert_allclose(states[:, 1], cy - radius * np.cos(heading), atol=1e-9)


def test_controls_and_states_are_clipped_to_the_papers_bounds():
    env = make_env(map_size=[400, 400], start=[200, 200, 0, 0, 0], goal=[390, 390, 0, 0, 0], max_steps=500)
    env.reset(seed=0)
    states = drive(env, [np.array([1.0, 1.0])] * 120)
    # a = 5 m/s^2 for 0.8 s reaches v_max = 4; omega = pi/12 rad/s for 2 s reaches gamma_max = pi/6
    np.testing.assert_allclose(states[1:9, 3], 0.5 * np.arange(1, 9), atol=1e-12)
    assert states[:, 3].max() == pytest.approx(4.0) and states[-1, 3] == pytest.approx(4.0)
    np.testing.assert_allclose(states[1:21, 4], math.pi / 12 * 0.1 * np.arange(1, 21), atol=1e-12)
    assert states[:, 4].max() == pytest.approx(math.pi / 6)
    _, _, _, _, info = env.step(np.array([1.0, 1.0]))
    assert info["r_vmax"] == -1.0 and info["r_gammamax"] == -1.0
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([-1.0, 0.0]))  # braking at rest is not speeding
    assert env.unwrapped.state[3] == 0.0 and info["r_vmax"] == 0.0 and info["r_backward"] == 0.0


def test_reverse_is_a_config_option_and_is_penalised():
    env = make_env(map_size=[100, 100], start=[50, 50, 0, 0, 0], goal=[80, 50, 0, 0, 0], reverse=True)
    env.reset(seed=0)
    states = drive(env, [np.array([-1.0, 0.0])] * 10)
    assert states[-1, 3] == pytest.approx(-2.0)  # reverse_speed
    assert states[-1, 0] < 50 - 1.0
    _, _, _, _, info = env.step(np.array([0.0, 0.0]))
    assert info["r_backward"] == -1.0


def test_the_gear_changes_at_a_stop():
    """Backing at 0.2 m/s, full throttle forward: v would be +0.3 after 0.1 s, but the step ends at
    rest where it was (the pose follows the new v = 0); the next one drives forward at 0.5 m/s."""
    env = make_env(map_size=[100, 100], start=[50, 50, 0, -0.2, 0], goal=[80, 50, 0, 0, 0], reverse=True)
    env.reset(seed=0)
    states = drive(env, [np.array([1.0, 0.0])] * 2)
    np.testing.assert_allclose(states[1], [50, 50, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(states[2], [50.05, 50, 0, 0.5, 0], atol=1e-12)


def test_compiled_kernel_equals_the_numpy_reference(rng):
    limits, shape = VehicleLimits(v_min=-2.0), CarShape()
    states = np.column_stack([rng.uniform(-50, 50, (500, 2)), rng.uniform(-4, 4, 500),
                              rng.uniform(-3, 5, 500), rng.uniform(-0.7, 0.7, 500)])
    states[:50, 4] = 0.0  # straight-line branch
    a, omega = rng.uniform(-8, 8, 500), rng.uniform(-0.5, 0.5, 500)
    assert np.sum((states[:, 3] + np.clip(a, -5, 5) * 0.1) * states[:, 3] < 0) > 20  # steps across v = 0
    ref, v_w, g_w = kinematics.step(states, a, omega, limits, shape)
    out, wanted = np.empty_like(states), np.empty((500, 2))
    core.step_into(states, a, omega, core.car_params(limits, shape), out, wanted)
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(wanted, np.column_stack([v_w, g_w]), rtol=0, atol=1e-12)


@pytest.mark.parametrize("v_min", [0.0, -2.0], ids=["forward", "reverse"])
def test_braking_exactly_to_rest_ends_at_v_zero(v_min):
    """a = -v / dt asks for v = 0 this step; v - (v / dt) * dt rounds to about 1e-17 for some v
    (0.41749554799239996 among them), which must still be a stop, in both implementations,
    while a speed of 1e-6 m/s is left as it is."""
    limits, shape = VehicleLimits(v_min=v_min), CarShape()
    v = np.concatenate([[0.41749554799239996], np.linspace(0.01, 0.5, 200)])
    v = np.concatenate([v, -v]) if v_min < 0 else v
    assert np.any(np.abs(v + (-v / limits.dt) * limits.dt) > 0.0)  # the rounding this is about
    states = np.column_stack([np.zeros((len(v), 3)), v, np.zeros(len(v))])
    a = -v / limits.dt
    ref, _, _ = kinematics.step(states, a, np.zeros(len(v)), limits, shape)
    out, wanted = np.empty_like(states), np.empty((len(v), 2))
    core.step_into(states, a, np.zeros(len(v)), core.car_params(limits, shape), out, wanted)
    assert (ref[:, 3] == 0.0).all() and (out[:, 3] == 0.0).all()
    slow = states.copy()
    slow[:, 3] = 1e-6
    ref, _, _ = kinematics.step(slow, np.zeros(len(v)), np.zeros(len(v)), limits, shape)
    core.step_into(slow, np.zeros(len(v)), np.zeros(len(v)), core.car_params(limits, shape), out, wanted)
    assert (ref[:, 3] == 1e-6).all() and (out[:, 3] == 1e-6).all()
