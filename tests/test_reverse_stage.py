"""The reverse curriculum stages: reverse gear, Reeds-Shepp shaping, goals behind and beside
(near first), and checkpoints that record the reverse car."""

from __future__ import annotations

import math

import numpy as np
import pytest
from stable_baselines3 import PPO

from agents.policy import trained_env_config
from agents.settings import train_settings
from agents.stages import policy_env, stage
from agents.train import train


def bearings_and_distances(scene):
    """Each goal's bearing from its start, in the start's frame (degrees, absolute), and distance (m)."""
    out = []
    for t in scene.tasks:
        dx, dy = t.goal[0] - t.start[0], t.goal[1] - t.start[1]
        c, s = math.cos(t.start[2]), math.sin(t.start[2])
        out.append((abs(math.degrees(math.atan2(-s * dx + c * dy, c * dx + s * dy))), math.hypot(dx, dy)))
    return np.array(out).T


@pytest.mark.parametrize("name, far", [("reverse-near", 12.0), ("reverse", 30.0)])
def test_the_reverse_stages_have_goals_behind_and_beside(name, far):
    current = stage(name, 2000)
    assert current.env == {"border": False, "reverse": True, "progress": "reeds_shepp"}
    for scene in (current.train[0], current.validation[0]):
        bearing, distance = bearings_and_distances(scene)
        assert 3.0 <= distance.min() and distance.max() <= far
        assert np.mean(bearing > 135) > 0.2 and np.mean((bearing > 45) & (bearing < 135)) > 0.4
        assert np.mean(distance < 12) > (0.99 if far == 12 else 0.2)  # near ones in both
    behind, _ = bearings_and_distances(current.report["behind"][0])
    beside, _ = bearings_and_distances(current.report["beside"][0])
    assert len(behind) > 50 and behind.min() >= 135
    assert len(beside) > 100 and 45 <= beside.min() and beside.max() <= 135


def test_the_near_stage_comes_first_with_nearer_goals():
    _, near = bearings_and_distances(stage("reverse-near", 2000).train[0])
    _, far = bearings_and_distances(stage("reverse", 2000).train[0])
    assert near.max() <= 12 and near.mean() < far.mean() - 3
    assert np.mean(far > 20) > 0.1  # the far ones (the 40 m map turns many of them away)


def test_a_run_of_forward_and_reverse_stages_is_refused():
    with pytest.raises(ValueError, match="train different cars"):
        policy_env(["empty", "reverse-near"], train_settings())
    # the same car throughout: the static stage with reverse joins the reverse stages
    assert policy_env(["reverse-near", "reverse", "static"], train_settings(extra={"reverse": True})) == \
        {"reverse": True}


def test_a_reverse_run_records_reverse_in_its_checkpoint(tmp_path):
    settings = train_settings(stages=("reverse-near",), n_envs=8, batch_size=64, eval_every=512, stage_budget=512,
                             n_empty_tasks=200, max_steps=20)
    state = train(tmp_path, settings, log=lambda *_: None)
    entry = state["history"][-1]
    assert entry["stage"] == "reverse-near" and "success_behind" in entry and "success_beside" in entry
    model = PPO.load(tmp_path / "latest.zip", device="cpu")
    assert trained_env_config(model) == {"reverse": True}
    assert model.observation_space.low[39 + 6] < 0  # the speed feature goes below 0


def test_the_lots_stage_parks_with_reverse_in_small_lots_of_every_task_kind():
    from agents.stages import LOT_ENV, lot_scenes
    from polamp_env.batched import BatchedParkingEnv
    from scenarios.lots import KINDS

    current = stage("lots", 1)
    assert current.env == LOT_ENV and LOT_ENV["reverse"] is True
    assert len(current.train) == 300 and sum(len(s.tasks) for s in current.validation) == 240
    assert {s.name for s in current.train}.isdisjoint(s.name for s in current.validation)
    assert {s.name for s in current.train + current.validation}.isdisjoint({"lot-stalls"})  # never trained on
    for scene in current.validation[:5]:
        assert [t["kind"] for t in scene.meta["tasks"]] == [k for k in KINDS for _ in range(2)]
        rows, per_row = scene.meta["params"]["rows"], len(scene.meta["stalls"]) // scene.meta["params"]["rows"]
        assert rows in (2, 4) and 8 <= per_row <= 12 and 6.0 <= scene.meta["params"]["aisle"] <= 7.0
    again = lot_scenes.__wrapped__("lots-val", 30, 2029)  # seeded: drawn anew (not the cached ones), the same
    assert again[3].box_array().tolist() == current.validation[3].box_array().tolist()
    env = BatchedParkingEnv(4, {"scene": current.train, **current.env})  # its tasks drive in the env
    env.reset(seed=0)
    obs, *_ = env.step(np.zeros((4, 2)))
    assert obs.shape == (4, 49) and np.isfinite(obs).all()


def test_the_corridor_stage_puts_half_its_goals_behind_in_corridors_too_narrow_to_turn_in():
    from agents.stages import CORRIDOR_WIDTH
    from polamp_env import config as env_config
    from scenarios.io import task_problems

    current = stage("reverse-corridor", 400)
    assert current.env == {"reverse": True, "progress": "reeds_shepp"}  # the map's border stays: corridor ends
    car, _ = env_config.vehicle_model(env_config.default_config())
    assert CORRIDOR_WIDTH < car.length  # the car cannot stand across it: it never turns round, however it shunts
    scene = current.validation[0]
    walls = scene.box_array()
    gaps = np.diff(np.sort(np.r_[walls[:, 1] - walls[:, 4] / 2, walls[:, 1] + walls[:, 4] / 2]))[1::2]
    assert np.allclose(gaps, CORRIDOR_WIDTH)  # between one wall's top and the next one's bottom
    assert not any(task_problems(scene, k) for k in range(len(scene.tasks)))  # starts and goals are free
    bearing, distance = bearings_and_distances(scene)
    assert 0.4 < np.mean(bearing > 135) < 0.6 and 3.0 <= distance.min() and distance.max() <= 12.7
    behind = current.report["behind"][0]
    assert len(behind.tasks) == np.count_nonzero(bearing > 135)
    assert behind.box_array().tolist() == walls.tolist()  # reported in the same corridors, not an empty map
