"""Shared helpers for the tests: small envs built from explicit scenes."""

from __future__ import annotations

import importlib
import os
import sys
from pathlib import Path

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


BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def _benchmark(name: str):
    """A benchmarks/ script as a module, imported as its siblings import it (their folder on the path)."""
    sys.path.insert(0, str(BENCHMARKS))
    try:
        yield importlib.import_module(name)
    finally:
        sys.path.remove(str(BENCHMARKS))


@pytest.fixture(scope="module")
def report():
    """benchmarks/report.py, the scripts' captions and sections."""
    yield from _benchmark("report")


@pytest.fixture(scope="module")
def reproduce():
    """benchmarks/reproduce.py."""
    yield from _benchmark("reproduce")
