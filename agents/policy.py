"""Loading steering policies (SB3 checkpoints), with their spaces checked against the env."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO

CHECKPOINTS = Path(__file__).parent / "checkpoints"
SHIPPED = CHECKPOINTS / "polamp_ppo.zip"  # the empty stage (96 % at 0.3 m): the steer in open space
# the static stage (90 % on the static fragments): the planners' default, since maps have boxes
STATIC = CHECKPOINTS / "polamp_ppo_static.zip"


class CheckpointError(ValueError):
    """A checkpoint that is missing or does not fit the environment."""


def load_policy(path: str | Path | None = None, observation_space: gym.spaces.Box | None = None,
                action_space: gym.spaces.Box | None = None, device: str = "cpu") -> PPO:
    """An SB3 PPO checkpoint (the shipped one by default), refusing one whose spaces differ
    from the env's: a policy fed the wrong observation layout steers silently wrong."""
    path = Path(path) if path is not None else SHIPPED
    if not path.exists() and not path.with_suffix(".zip").exists():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        model = PPO.load(path, device=device)
    except Exception as exc:  # SB3 raises many kinds on a bad zip
        raise CheckpointError(f"{path} is not a readable SB3 PPO checkpoint: {exc}") from exc
    for what, expected, got in (("observation", observation_space, model.observation_space),
                                ("action", action_space, model.action_space)):
        if expected is None:
            continue
        if got.shape != expected.shape or not (np.allclose(got.low, expected.low) and np.allclose(got.high, expected.high)):
            raise CheckpointError(f"{path}: its {what} space {got} does not match the env's {expected} "
                                  f"(shape {got.shape} vs {expected.shape})")
    return model
