"""The gymnasium / SB3 contract, highway-env's config conventions, and clear errors on bad input."""

import math
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from polamp_env.envs.parking import ConfigError, PolampParkingEnv
from tests.conftest import make_env


def test_gymnasium_and_sb3_checkers_pass_without_warnings():
    env = gym.make("polamp-parking-v0", render_mode="rgb_array",
                   config={"obstacles": [[20, 20, 0.3, 4, 2]],
                           "npcs": [{"state": [5, 35, 0, 1, 0], "controls": [[0.5, 0.1]]}]})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
        sb3_check_env(env.unwrapped, warn=True)


def test_make_by_module_path_works_without_importing_the_package():
    code = ("import gymnasium as gym; env = gym.make('polamp_env:polamp-parking-v0'); "
            "obs, _ = env.reset(seed=0); print(obs.shape)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "(49,)"


def test_second_import_is_harmless():
    import importlib

    import polamp_env
    importlib.reload(polamp_env)
    assert gym.spec("polamp-parking-v0").entry_point == "polamp_env.envs.parking:PolampParkingEnv"


def test_default_config_merges_with_user_config_and_reset_options():
    env = make_env(lidar={"range": 15.0}, max_steps=7)
    cfg = env.unwrapped.config
    # nested keys merge, they do not replace
    assert cfg["lidar"] == {"beams": 39, "range": 15.0, "deltas": False, "predict": []}
    assert cfg["reward_weights"] == PolampParkingEnv.default_config()["reward_weights"]
    env.reset(seed=0, options={"config": {"max_steps": 3}})
    for _ in range(3):
        _, _, terminated, truncated, _ = env.step(np.zeros(2))
    assert truncated and not terminated and env.unwrapped.config["max_steps"] == 3
    space = env.observation_space
    env.reset(options={"config": {"max_steps": 5}})
    assert env.unwrapped.observation_space is space  # spaces are not rebuilt at every reset


def test_reaching_the_goal_terminates_with_success_and_the_goal_reward():
    # the goal is straight ahead: drive at 1 m/s; success once within 0.3 m and pi/18
    env = make_env(map_size=[60, 40], start=[10, 20, 0, 1.0, 0], goal=[13, 20, 0.05, 0, 0])
    env.reset(seed=0)
    for k in range(1, 40):  # noqa: B007 (k, the step that ended it, is checked below)
        _, reward, terminated, truncated, info = env.step(np.zeros(2))
        if terminated:
            break
    assert info["is_success"] and not info["is_collision"] and info["r_goal"] == 1.0
    assert k == 28 and info["distance"] <= 0.3  # 3 m at 0.1 m a step; inside 0.3 m from step 27.0
    w = env.unwrapped.config["reward_weights"]
    expected = w[0] * 1 + w[2] * 0.1 + w[3] * -1
    assert reward == pytest.approx(expected)


def test_goal_speed_tolerance_is_optional():
    env = make_env(map_size=[60, 40], start=[10, 20, 0, 1.0, 0], goal=[13, 20, 0, 0, 0],
                   goal_tolerance={"speed": 0.2})
    env.reset(seed=0)
    for _ in range(40):
        _, _, terminated, _, info = env.step(np.zeros(2))
        assert not info["is_success"]  # passes the goal at 1 m/s, which is too fast here


def test_reward_terms_are_in_info_and_weighted():
    env = make_env()
    env.reset(seed=1)
    _, reward, _, _, info = env.step(np.array([0.3, 0.2]))
    terms = [info[t] for t in ("r_goal", "r_col", "r_field", "r_t", "r_backward", "r_vmax", "r_gammamax")]
    assert reward == pytest.approx(float(np.dot([20, 8, 1, 0.1, 0.3, 0.5, 0.5], terms)))
    assert info["r_field"] != 0.0 and info["r_t"] == -1.0


def test_empty_task_sampler_follows_the_paper():
    env = make_env()
    for seed in range(50):
        env.reset(seed=seed)
        u = env.unwrapped
        d = math.hypot(*(u.goal[:2] - u.state[:2]))
        assert 15 <= d <= 30
        assert abs((u.goal[2] - u.state[2] + math.pi) % (2 * math.pi) - math.pi) <= math.pi / 4 + 1e-12


@pytest.mark.parametrize("action, words", [
    (np.array([np.nan, 0.0]), "finite"), (np.array([0.0, np.inf]), "finite"),
    (np.zeros(3), "shape"), (np.zeros((1, 2)), "shape"),
])
def test_bad_actions_raise(action, words):
    env = make_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=words):
        env.unwrapped.step(action)


@pytest.mark.parametrize("config, words", [
    ({"no_such_key": 1}, "unknown config key 'no_such_key'"),
    ({"lidar": {"beam": 39}}, "unknown config key 'lidar.beam'"),
    ({"map_size": [40, -5]}, "map_size"),
    ({"vehicle": {"length": -3.8}}, "vehicle.length"),
    ({"limits": {"dt": 0}}, "limits.dt"),
    ({"start": [20, 20, 0, 0, 0]}, "both start and goal"),
])
def test_bad_config_raises(config, words):
    with pytest.raises(ConfigError, match=words):
        make_env(**config)


@pytest.mark.parametrize("config, words", [
    (dict(obstacles=[[20, 20, 0, 4, 4]], start=[19, 20, 0, 0, 0], goal=[5, 5, 0, 0, 0]), "start .* inside an obstacle"),
    (dict(obstacles=[[20, 20, 0, 4, 4]], start=[5, 5, 0, 0, 0], goal=[20, 21, 1, 0, 0]), "goal .* inside an obstacle"),
    (dict(start=[5, 5, 0, 0, 0], goal=[39.5, 20, 0, 0, 0]), "goal .* outside the map"),
    (dict(start=[-3, 20, 0, 0, 0], goal=[20, 20, 0, 0, 0]), "start .* outside the map"),
    (dict(obstacles=[[20, 20, 0, -4, 4]]), "positive"),
    (dict(obstacles=[[20, 20, 0, np.nan, 4]]), "finite"),
    (dict(start=[10, 10, 0, 0, 0], goal=[30, 30, 0, 0, 0], npcs=[{"state": [11, 10, 0, 0, 0], "controls": [[0, 0]]}]),
     "moving car"),
    (dict(start=[10, 10, 0, 0], goal=[30, 30, 0, 0, 0]), "task start must have 5 numbers"),
])
def test_bad_scene_raises_with_the_problem_named(config, words):
    with pytest.raises(ValueError, match=words):
        make_env(**config)
