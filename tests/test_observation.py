"""The observation is the same when the whole scene is moved rigidly; episodes repeat by seed."""

import math

import numpy as np
import pytest

from tests.conftest import make_env

SCENE = dict(
    obstacles=[[70, 62, 0.3, 4.0, 2.0], [60, 48, -0.5, 6.0, 1.5], [78, 50, 1.2, 3.0, 3.0], [52, 60, 0.0, 2.0, 8.0]],
    start=[55, 52, 0.2, 0.0, 0.0], goal=[75, 57, 0.6, 0.0, 0.0],
    npcs=[{"state": [66, 40, 1.4, 1.5, 0.0], "controls": [[0.5, 0.1], [-0.3, -0.2], [0.0, 0.25]]},
          {"state": [80, 65, 3.0, 2.0, 0.1], "controls": [[0.0, 0.0], [1.0, -0.2]]}],
)


def moved(scene, angle, shift, pivot=(65.0, 55.0)):
    """The scene rotated by ``angle`` about ``pivot`` and then shifted by ``shift``."""
    c, s = math.cos(angle), math.sin(angle)

    def pose(p):
        x, y = p[0] - pivot[0], p[1] - pivot[1]
        return [pivot[0] + c * x - s * y + shift[0], pivot[1] + s * x + c * y + shift[1], p[2] + angle, *p[3:]]

    return dict(obstacles=[pose(b) for b in scene["obstacles"]], start=pose(scene["start"]), goal=pose(scene["goal"]),
                npcs=[{"state": pose(n["state"]), "controls": n["controls"]} for n in scene["npcs"]])


def run(scene, actions):
    env = make_env(map_size=[200, 200], max_steps=len(actions), **scene)
    obs, _ = env.reset(seed=0)
    out, rewards = [obs], []
    for action in actions:
        obs, reward, terminated, truncated, _ = env.step(action)
        out.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(out), np.array(rewards)


def test_observation_is_invariant_to_a_rigid_motion_of_the_scene(rng):
    actions = rng.uniform(-1, 1, (80, 2))
    actions[:, 0] = np.abs(actions[:, 0]) * 0.6  # drive forward, mostly
    base_obs, base_rewards = run(SCENE, actions)
    assert len(base_obs) > 20 and base_obs[:, :39].min() < 0.9  # obstacles and NPCs are seen
    for angle, shift in [(0.0, (30.0, -20.0)), (1.1, (0.0, 0.0)), (-2.5, (40.0, 35.0)), (math.pi, (-10.0, 20.0))]:
        obs, rewards = run(moved(SCENE, angle, shift), actions)
        assert obs.shape == base_obs.shape
        np.testing.assert_allclose(obs, base_obs, atol=1e-5)
        np.testing.assert_allclose(rewards, base_rewards, atol=1e-6)


def test_observation_layout_and_scaling():
    env = make_env(map_size=[100, 100], start=[50, 50, 0.0, 0, 0], goal=[50, 60, math.pi / 2, 0, 0])
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == (49,)
    dx, dy, dtheta, dv, dgamma, theta, v, gamma, a, omega = obs[39:]
    # the goal is 10 m to the car's left, a quarter turn away
    assert (dx, dy) == (0.0, np.float32(10 / 20))
    assert dtheta == np.float32(0.5) and theta == 0.0 and v == 0.0 and gamma == 0.0
    obs, *_ = env.step(np.array([1.0, -1.0]))
    assert obs[39 + 6] == np.float32(0.5 / 4)  # v = 0.5 m/s of v_max 4
    assert obs[39 + 8] == 1.0 and obs[39 + 9] == -1.0  # a and omega at their bounds


def test_same_seed_same_episode():
    def episode(seed):
        env = make_env(map_size=[40, 40], obstacles=[[20, 20, 0.4, 5, 3]])
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        out = [obs]
        for _ in range(100):
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            out.append(np.append(obs, reward))
            if terminated or truncated:
                obs, _ = env.reset()
                out.append(obs)
        return out

    a, b, c = episode(3), episode(3), episode(4)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_lidar_deltas_show_an_approaching_car():
    """A car standing still, an NPC driving at it at 3 m/s along the beam straight ahead: that
    beam shortens by 0.3 m a step (hand-computed), the beams that see only walls do not change."""
    npc = {"state": [30.0, 20.0, math.pi, 3.0, 0.0], "controls": [[0.0, 0.0]]}
    env = make_env(map_size=[60, 40], start=[10.0, 20.0, 0.0, 0.0, 0.0], goal=[40.0, 30.0, 0.0, 0.0, 0.0],
                   npcs=[npc], lidar={"beams": 39, "range": 20.0, "deltas": True})
    obs, _ = env.reset(seed=0)
    assert obs.shape == (88,) and env.observation_space.contains(obs)
    np.testing.assert_array_equal(obs[49:], 0.0)  # no change before the first step
    obs, *_ = env.step(np.array([-1.0, 0.0]))  # brake: stays at rest
    deltas = obs[49:]
    assert deltas[0] == pytest.approx(-0.3, abs=1e-4)  # the NPC's nose came 0.3 m closer
    assert np.abs(deltas[10:30]).max() < 1e-6        # beams pointing away from it see fixed walls
