"""NPC poses are a pure function of time, equal to the numpy reference rollout of their script."""

import numpy as np
import pytest

from polamp_env.traffic import Traffic
from scenarios import kinematics
from scenarios.scene import NPCScript


def scripts(rng, n=4):
    return [NPCScript([rng.uniform(0, 50), rng.uniform(0, 50), rng.uniform(-3, 3), rng.uniform(0, 3), 0.0],
                      np.column_stack([rng.uniform(-5, 5, m), rng.uniform(-0.3, 0.3, m)]))
            for m in rng.integers(1, 12, n)]


def test_states_equal_the_reference_rollout(rng):
    s = scripts(rng)
    traffic = Traffic(s, control_period=10)
    for i, script in enumerate(s):
        ref = kinematics.rollout(script.state, script.controls, 300, 10)
        got = np.array([traffic.states_at_step(k)[i] for k in range(301)])
        np.testing.assert_allclose(got, ref, atol=1e-9)


def test_query_order_does_not_matter(rng):
    s = scripts(rng)
    late_first, in_order = Traffic(s), Traffic(s)
    far = late_first.states_at_step(2500).copy()
    for k in range(0, 2501, 7):
        in_order.states_at_step(k)
    np.testing.assert_array_equal(in_order.states_at_step(2500), far)
    np.testing.assert_array_equal(late_first.states_at(12.3), in_order.states_at(12.3))


def test_between_stamps_the_pose_lies_on_the_steps_arc():
    # constant v and gamma: every intermediate pose is on the circle of radius L / tan(gamma)
    gamma, v = 0.3, 2.0
    traffic = Traffic([NPCScript([10.0, 10.0, 0.0, v, gamma], np.zeros((1, 2)))])
    radius = 2.5 / np.tan(gamma)
    for t in np.linspace(0, 7, 71) + 0.037:
        x, y, theta, *_ = traffic.states_at(t)[0]
        assert np.hypot(x - 10.0, y - (10.0 + radius)) == pytest.approx(radius, abs=1e-9)
        assert theta == pytest.approx(kinematics.wrap_angle(v * t / radius), abs=1e-9)
    np.testing.assert_array_equal(traffic.states_at(0.5), traffic.states_at_step(5))


def test_bad_times_raise():
    traffic = Traffic([])
    with pytest.raises(ValueError, match="time"):
        traffic.states_at(float("nan"))
    with pytest.raises(ValueError, match="step index"):
        traffic.states_at_step(-1)
