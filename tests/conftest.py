"""Shared helpers for the tests: small envs built from explicit scenes."""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # "human" rendering tests need no screen

import gymnasium as gym
import numpy as np
import pytest

import polamp_env  # noqa: F401


def make_env(**config) -> gym.Env:
    """The env through gymnasium.make, with ``config`` merged into its defaults."""
    return gym.make("polamp-parking-v0", config=config)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
