"""Every shipped scene runs in the env by name, and the batched env agrees with it there."""

import gymnasium as gym
import numpy as np
import pytest

import scenarios
from polamp_env.batched import BatchedParkingEnv


@pytest.mark.parametrize("name", [n for n in scenarios.available()])
def test_every_shipped_scene_runs_by_name(name):
    scene = scenarios.load(name)
    env = gym.make("polamp-parking-v0", config={"scene": name})
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    u = env.unwrapped
    assert u.scene_size == scene.size and len(u.world.boxes) == len(scene.boxes)
    if scene.tasks:  # the episode runs one of the scene's own tasks, with its moving cars
        match = [t for t in scene.tasks
                 if np.array_equal(t.start, u.task.start) and np.array_equal(t.goal, u.task.goal)]
        npc_starts = [np.array([n.state for n in t.npcs]).reshape(-1, 5) for t in match]
        assert any(np.array_equal(u.traffic.states_at_step(0), starts) for starts in npc_starts)
    for _ in range(5):
        obs, reward, terminated, truncated, info = env.step(np.array([0.5, 0.0]))
        if terminated or truncated:
            break
    assert np.isfinite(reward)


def test_batched_env_agrees_on_a_dynamic_evaluation_scene():
    name = "map2-dyn-20"
    scene = scenarios.load(name)
    batched = BatchedParkingEnv(len(scene.tasks), {"scene": name, "max_steps": 120})
    singles = [gym.make("polamp-parking-v0", config={"scene": name, "task_index": j, "max_steps": 120})
               for j in range(len(scene.tasks))]
    for j, task in enumerate(scene.tasks):
        batched.reset_one(j, task, 0)
    obs_s = np.array([env.reset(seed=0)[0] for env in singles])
    np.testing.assert_allclose(batched._obs, obs_s, atol=1e-5)
    rng = np.random.default_rng(0)
    alive = np.ones(len(singles), dtype=bool)
    for _ in range(120):
        actions = np.column_stack([rng.uniform(0, 1, len(singles)), rng.uniform(-1, 1, len(singles))])
        ob, rb, tb, trb, ib = batched.step(actions)
        for j in np.flatnonzero(alive):
            o, r, t, tr, i = singles[j].step(actions[j])
            np.testing.assert_allclose(ib["final_obs"][j] if (tb[j] or trb[j]) else ob[j], o, atol=1e-5)
            assert (tb[j], trb[j], ib["is_collision"][j]) == (t, tr, i["is_collision"]) and rb[j] == pytest.approx(r)
            alive[j] = not (t or tr)
