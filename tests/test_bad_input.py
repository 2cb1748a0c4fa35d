"""Bad input a new user may give: each is refused with an error naming the problem, never a
silent wrong answer or a raw crash (env config: ConfigError; scene files: SceneError)."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

import polamp_env  # noqa: F401  (registers polamp-parking-v0)
from polamp_env.batched import BatchedParkingEnv
from polamp_env.tasks import ConfigError
from scenarios.io import SceneError, read, scene_from_dict
from tests.conftest import make_env

TASK = {"start": [10, 20, 0, 0, 0], "goal": [30, 20, 0, 0, 0]}
NPC = {"state": [20, 30, 0, 0, 0], "controls": [[0.0, 0.0]]}


def refused(config: dict, words: str) -> None:
    """Building the env and resetting it raises a ConfigError matching ``words``."""
    with pytest.raises(ConfigError, match=words):
        make_env(**config).reset(seed=0)


# ---------------------------------------------------------------- numbers: finite, integer

@pytest.mark.parametrize("key", ["dt", "a_max", "v_max", "gamma_max", "omega_max"])
def test_every_limit_must_be_finite(key):
    refused({"limits": {key: math.inf}}, rf"limits\.{key} must be a finite positive number, got inf")


@pytest.mark.parametrize("weights", [[math.nan] * 7, [20, 8, 1, 0.1, 0.3, 0.5, math.inf]])
def test_reward_weights_must_be_finite(weights):
    refused({"reward_weights": weights}, r"reward_weights\[\d\] must be a finite number")


@pytest.mark.parametrize("config, words", [
    ({"max_steps": 2.7}, "max_steps must be an integer, got 2.7"),
    ({"control_period": 2.5}, "control_period must be an integer, got 2.5"),
    ({"npc_count": 1.5}, "npc_count must be an integer, got 1.5"),
    ({"lidar": {"beams": 2.5}}, r"lidar\.beams must be an integer, got 2.5"),
    ({"scene": "fragment0-val", "task_index": 1.5}, "task_index must be an integer or None, got 1.5"),
])
def test_counts_must_be_integers(config, words):
    refused(config, words)


# ---------------------------------------------------------------- flags: bools only

@pytest.mark.parametrize("key", ["border", "reverse", "show_lidar", "show_trajectories"])
def test_flags_must_be_bools(key):
    refused({key: "no"}, f"{key} must be true or false, got 'no'")


# ---------------------------------------------------------------- strings where numbers go

@pytest.mark.parametrize("config, words", [
    ({"max_steps": "abc"}, "max_steps must be an integer, got 'abc'"),
    ({"limits": {"dt": "x"}}, r"limits\.dt must be a finite positive number, got 'x'"),
    ({"map_size": "big"}, "map_size must be two positive numbers, got 'big'"),
    ({"vehicle": {"length": "long"}}, r"vehicle\.length must be a finite positive number, got 'long'"),
    ({"lidar": {"range": "far"}}, r"lidar\.range must be a finite positive number, got 'far'"),
    ({"goal_tolerance": {"distance": "near"}}, r"goal_tolerance\.distance must be a positive number, got 'near'"),
    ({"reward_weights": "big"}, "reward_weights must be 7 numbers"),
    ({"reverse_speed": "fast"}, "reverse_speed must be a finite positive number, got 'fast'"),
    ({"obstacles": "none"}, r"obstacles must be a list of \[x, y, theta, length, width\] rows"),
    ({"obstacles": [[20, 20, 0, "4", 4]]}, r"obstacles\[0\] must be 5 finite numbers"),
    ({"limits": "fast"}, "limits must be a dict"),
    ({"screen_width": "wide"}, "screen_width must be an integer, got 'wide'"),
    ({"scaling": "x"}, "scaling must be None or a finite positive number, got 'x'"),
    ({"start": "here", "goal": [30, 20, 0, 0, 0]}, "task start must have 5 numbers"),
])
def test_strings_where_numbers_go_name_the_key(config, words):
    refused(config, words)


# ---------------------------------------------------------------- explicit start and goal

@pytest.mark.parametrize("config, words", [
    ({"start": [10, 20, 0, 0, 3.0]}, r"start gamma 3 is beyond gamma_max = 0\.5236"),
    ({"goal": [30, 20, 0, 0, -0.6]}, r"goal gamma -0\.6 is beyond gamma_max = 0\.5236"),
    ({"start": [10, 20, 0, 9.0, 0]}, r"start v 9 is outside \[v_min, v_max\] = \[0, 4\]"),
    ({"start": [10, 20, 0, -1.0, 0]}, r"start v -1 is outside \[v_min, v_max\] = \[0, 4\]"),
    ({"start": [10, 20, 0, -3.0, 0], "reverse": True}, r"start v -3 is outside \[v_min, v_max\] = \[-2, 4\]"),
])
def test_start_and_goal_must_respect_the_car_limits(config, words):
    refused({**TASK, **config}, words)


@pytest.mark.parametrize("start, words", [
    ([10, 20, 0, 0], "task start must have 5 numbers"),
    ([10, 20, 0, 0, 0, 0], "task start must have 5 numbers"),
    ([[10, 20, 0, 0, 0]], "task start must have 5 numbers"),
    ([10, math.nan, 0, 0, 0], "task start must be finite"),
    ([10, "y", 0, 0, 0], "task start must have 5 numbers"),
])
def test_start_must_be_five_finite_numbers(start, words):
    refused({**TASK, "start": start}, words)


def test_start_and_goal_of_three_numbers_are_poses_at_rest():
    env = make_env(start=[10, 20, 0.1], goal=[30, 20, 0.0])
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    np.testing.assert_array_equal(env.unwrapped.state, [10, 20, 0.1, 0, 0])
    np.testing.assert_array_equal(env.unwrapped.goal, [30, 20, 0, 0, 0])


def test_start_at_the_limits_is_kept():
    env = make_env(start=[10, 20, 0, 4.0, math.pi / 6], goal=[30, 20, 0, 0, -math.pi / 6])
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


# ---------------------------------------------------------------- NPCs

@pytest.mark.parametrize("npc, words", [
    ({**NPC, "controls": [[1, 0.1, 2, 0.2]]}, r"npcs\[0\]\.controls must be an \(n, 2\) array .* got shape \(1, 4\)"),
    ({**NPC, "controls": [1, 0.1]}, r"npcs\[0\]\.controls must be an \(n, 2\) array .* got shape \(2,\)"),
    ({**NPC, "controls": [[0, "a"]]}, r"npcs\[0\]\.controls must be an \(n, 2\) array of finite numbers"),
    ({**NPC, "controls": [[0, math.nan]]}, r"npcs\[0\]\.controls must be an \(n, 2\) array of finite numbers"),
    ({**NPC, "state": [20, 30, 0]}, r"npcs\[0\]\.state must be 5 finite numbers"),
    ({"state": NPC["state"], "control": [[0, 0]]}, r"npcs\[0\] needs the keys controls, state; got control, state"),
])
def test_npc_scripts_must_be_well_formed(npc, words):
    refused({**TASK, "npcs": [npc]}, words)


@pytest.mark.parametrize("config", [TASK, {"scene": "fragment0-val"}, {}])
def test_npc_start_outside_the_map_is_refused(config):
    npcs = [NPC, {"state": [-5, 20, 0, 0, 0], "controls": [[0, 0]]}]
    words = r"npcs\[1\]\.state: the NPC at \(-5\.00, 20\.00, 0\.000\) leaves the map"
    refused({**config, "npcs": npcs}, words)
    with pytest.raises(ConfigError, match=words):
        BatchedParkingEnv(1, {**config, "npcs": npcs})


def test_the_batched_env_checks_the_config_alike():
    with pytest.raises(ConfigError, match="border must be true or false"):
        BatchedParkingEnv(1, {"border": "no"})
    with pytest.raises(ConfigError, match=r"npcs\[0\]\.controls must be an \(n, 2\) array"):
        BatchedParkingEnv(1, {**TASK, "npcs": [{**NPC, "controls": [[1, 0.1, 2, 0.2]]}]})


# ---------------------------------------------------------------- scene files

def scene_dict() -> dict:
    return {"format": "polamp-scene", "version": 1, "name": "s", "size": [40.0, 40.0], "control_period": 10,
            "boxes": [], "tasks": [{"start": [10, 20, 0, 0, 0], "goal": [30, 20, 0, 0, 0], "npcs": [NPC]}],
            "meta": {"any": {"keys": "here"}}}


def test_a_good_scene_dict_reads():
    assert len(scene_from_dict(scene_dict()).tasks[0].npcs) == 1


@pytest.mark.parametrize("edit, words", [
    (lambda d: d["tasks"][0].update(npc=d["tasks"][0].pop("npcs")),
     r"tasks\[0\]: unknown key 'npc'; known keys: goal, npcs, start"),
    (lambda d: d.update(box=d.pop("boxes")),
     r"top level: unknown key 'box'; known keys: boxes, control_period, format, meta, name, polygons, size, "
     r"tasks, version"),
    (lambda d: d["tasks"][0]["npcs"][0].update(speed=1.0),
     r"tasks\[0\]\.npcs\[0\]: unknown key 'speed'; known keys: controls, state"),
])
def test_unknown_scene_keys_are_errors(tmp_path, edit, words):
    data = scene_dict()
    edit(data)
    path = tmp_path / "typo.json"
    path.write_text(json.dumps(data))
    with pytest.raises(SceneError, match=words):
        read(path)


def test_deeply_nested_scene_file_is_a_scene_error(tmp_path):
    path = tmp_path / "deep.json"
    path.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(SceneError, match=r"deep\.json: file: nested too deeply"):
        read(path)


def test_a_failed_reconfiguring_reset_keeps_the_config_before_it():
    env = gym.make("polamp-parking-v0", config={"max_steps": 50})
    env.reset(seed=0)
    inside_a_box = {"obstacles": [[20.0, 20.0, 0.0, 6.0, 6.0]], "start": [20.0, 20.0, 0.0, 0.0, 0.0],
                    "goal": [30.0, 30.0, 0.0, 0.0, 0.0]}
    with pytest.raises(ConfigError, match="inside an obstacle"):
        env.reset(options={"config": inside_a_box})
    obs, _ = env.reset(seed=1)  # the config before the failed one still works
    assert env.unwrapped.config["max_steps"] == 50 and env.unwrapped.config["start"] is None
    assert obs in env.observation_space


def test_the_batched_env_refuses_to_step_before_reset():
    env = BatchedParkingEnv(3, {})
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((3, 2)))
    env.reset_one(1)
    with pytest.raises(RuntimeError, match=r"envs \[0, 2\]"):
        env.step(np.zeros((3, 2)))
    env.reset(seed=0)
    env.step(np.zeros((3, 2)))
