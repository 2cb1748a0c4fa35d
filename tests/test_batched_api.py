"""The batched env through gymnasium.make_vec and SB3; errors name the problem."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import VecMonitor

from polamp_env.batched import BatchedParkingEnv
from polamp_env.sb3 import PolampVecEnv


def test_make_vec_gives_the_batched_env():
    envs = gym.make_vec("polamp-parking-v0", num_envs=8, config={"max_steps": 20})
    assert isinstance(envs.unwrapped, BatchedParkingEnv)
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (8, 49) and envs.single_observation_space.contains(obs[0])
    assert envs.observation_space.shape == (8, 49) and envs.action_space.shape == (8, 2)
    for _ in range(20):
        obs, reward, terminated, truncated, infos = envs.step(np.zeros((8, 2)))
    assert truncated.all() and infos["_final_obs"].all()  # all reset within the step
    assert (envs.unwrapped.steps == 0).all()


def test_seeded_resets_repeat():
    a, b = BatchedParkingEnv(4), BatchedParkingEnv(4)
    np.testing.assert_array_equal(a.reset(seed=5)[0], b.reset(seed=5)[0])
    assert not np.array_equal(a.reset(seed=6)[0], b.reset(seed=5)[0])


def test_bad_actions_raise():
    env = BatchedParkingEnv(3)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((2, 2)))
    bad = np.zeros((3, 2))
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match=r"finite; envs \[1\]"):
        env.step(bad)


def test_sb3_vecenv_reports_terminal_observations_and_success():
    venv = VecMonitor(PolampVecEnv(4, {"max_steps": 5}), info_keywords=("is_success",))
    venv.seed(0)
    obs = venv.reset()
    assert obs.shape == (4, 49)
    for _ in range(5):
        obs, rewards, dones, infos = venv.step(np.zeros((4, 2), dtype=np.float32))
    assert dones.all()
    for info in infos:
        assert info["terminal_observation"].shape == (49,)
        assert info["TimeLimit.truncated"] and info["is_success"] is False
        assert info["episode"]["l"] == 5
