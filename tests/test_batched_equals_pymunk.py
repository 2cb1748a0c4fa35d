"""The batched numba env and the pymunk env agree step by step on the same tasks and actions.

Observations to 1e-5, identical rewards, terminations, successes and collisions, over more
than 10,000 steps across empty, static and dynamic scenes, collisions and goals included.
"""

import math

import gymnasium as gym
import numpy as np
import pytest

from polamp_env.batched import BatchedParkingEnv
from scenarios.generators import sample_static_task
from scenarios.scene import Box, NPCScript, Scene, Task


def random_boxes(rng, n, size):
    return tuple(Box(rng.uniform(3, size[0] - 3), rng.uniform(3, size[1] - 3), rng.uniform(-math.pi, math.pi),
                     rng.uniform(1.5, 6), rng.uniform(1, 3)) for _ in range(n))


def straight_task(rng, boxes, size):
    """A task whose goal lies straight ahead with the start's heading: driving straight reaches it."""
    while True:
        t = sample_static_task(rng, boxes, size, min_distance=15, max_distance=30)
        d = rng.uniform(4, 10)
        goal = t.start.copy()
        goal[0] += d * math.cos(goal[2])
        goal[1] += d * math.sin(goal[2])
        try:
            return Task(t.start, goal) if _free(goal, boxes, size) else None
        except ValueError:
            return None


def _free(state, boxes, size):
    from scenarios.generators import corners_of, pose_is_free
    return pose_is_free(state, size, corners_of(boxes), 0.5)


def make_scene(rng, kind, n_tasks=128):
    size = (40.0, 40.0)
    boxes = () if kind == "empty" else random_boxes(rng, 10, size)
    tasks = []
    while len(tasks) < n_tasks:
        if len(tasks) % 3 == 0:
            t = straight_task(rng, boxes, size)
            if t is None:
                continue
        else:
            t = sample_static_task(rng, boxes, size)
        if kind == "dynamic":
            t = Task(t.start, t.goal, tuple(random_npcs(rng, t, size)))
        tasks.append(t)
    return Scene(f"test-{kind}", size, boxes, tuple(tasks))


def random_npcs(rng, task, size, n=3):
    """NPCs on random scripts, starting well clear of the robot (they may cross boxes: no matter here)."""
    npcs = []
    while len(npcs) < n:
        x, y = rng.uniform(3, size[0] - 3), rng.uniform(3, size[1] - 3)
        if math.hypot(x - task.start[0], y - task.start[1]) < 7:
            continue
        controls = np.column_stack([rng.uniform(-2, 2, 25), rng.uniform(-0.26, 0.26, 25)])
        npcs.append(NPCScript([x, y, rng.uniform(-math.pi, math.pi), rng.uniform(0, 3), 0.0], controls))
    return npcs


def policy(rng, obs, straight):
    """Forward-biased noise; on straight tasks, drive straight at the goal."""
    if straight:
        return np.array([0.4, 0.0])
    return np.array([rng.uniform(-0.3, 1.0), rng.uniform(-1, 1)])


CHANNELS = {"deltas": {"lidar": {"deltas": True}}, "predict": {"lidar": {"predict": [1.0, 2.0]}},
            "nearest": {"nearest_cars": 2}}
SIZES = {"": 49, "deltas": 88, "predict": 127, "nearest": 63}


@pytest.mark.parametrize("kind", ["empty", "static", "dynamic", "dynamic+deltas", "dynamic+predict",
                                  "dynamic+nearest"])
def test_batched_env_matches_pymunk_env(kind):
    """dynamic+deltas: the observation also holds each beam's change since the last step;
    +predict: the beams cast against the NPCs' poses 1 s and 2 s ahead (pymunk casts them by
    moving its NPC bodies there); +nearest: the two nearest NPCs' relative states."""
    rng = np.random.default_rng({"empty": 1, "static": 2, "dynamic": 3, "dynamic+deltas": 4, "dynamic+predict": 5,
                                 "dynamic+nearest": 6}[kind])
    base, _, channel = kind.partition("+")
    scene = make_scene(rng, base)
    n = len(scene.tasks)
    config = {"scene": scene, "max_steps": 250, **CHANNELS.get(channel, {})}
    batched = BatchedParkingEnv(n, config)
    singles = [gym.make("polamp-parking-v0", config={**config, "task_index": j}) for j in range(n)]
    for j in range(n):
        batched.reset_one(j, scene.tasks[j], 0)
    obs_b = batched.observations()
    obs_s = np.array([env.reset(seed=j)[0] for j, env in enumerate(singles)])
    np.testing.assert_allclose(obs_b, obs_s, atol=1e-5)
    alive = np.ones(n, dtype=bool)
    counts = {"steps": 0, "success": 0, "collision": 0, "truncated": 0}
    for _ in range(250):
        actions = np.array([policy(rng, None, j % 3 == 0) for j in range(n)])
        ob, rb, tb, trb, ib = batched.step(actions)
        for j in np.flatnonzero(alive):
            os_, rs, ts, trs, is_ = singles[j].step(actions[j])
            final = ib["final_obs"][j] if (tb[j] or trb[j]) else ob[j]
            np.testing.assert_allclose(final, os_, atol=1e-5, err_msg=f"task {j}")
            assert rb[j] == pytest.approx(rs, abs=1e-9), j
            assert (tb[j], trb[j], ib["is_success"][j], ib["is_collision"][j]) == \
                   (ts, trs, is_["is_success"], is_["is_collision"]), j
            counts["steps"] += 1
            if ts or trs:
                alive[j] = False
                counts["success"] += is_["is_success"]
                counts["collision"] += is_["is_collision"]
                counts["truncated"] += trs
        if not alive.any():
            break
    assert counts["steps"] >= 3400, counts  # three scene kinds: > 10,000 steps in all
    assert counts["success"] >= 4, counts
    if kind != "empty":
        assert counts["collision"] >= 3, counts
    assert obs_b.shape[1] == SIZES[channel]
