"""Behaviour cloning: fit a PPO policy's mean action to an expert's, before PPO fine-tunes it.

The demonstrations (observation, normalised action) come from a planner that knows the
moving cars (``planners.expert``); this module only does the supervised step, so it stays
below the planners in the layering. Only the actor's mean moves: the loss is the squared
error of the Gaussian's mean against the expert action, so the critic and the action noise
are left as they were for PPO to carry on from.
"""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3 import PPO
from tqdm.auto import tqdm


def behaviour_clone(model: PPO, obs: np.ndarray, actions: np.ndarray, epochs: int = 20, batch_size: int = 1024,
                    learning_rate: float = 3e-4, seed: int = 0, progress: bool = True) -> list[float]:
    """Train ``model``'s policy mean on (``obs``, ``actions``) in place; the mean loss per epoch."""
    obs = np.asarray(obs, dtype=np.float32)
    actions = np.asarray(actions, dtype=np.float32)
    if obs.ndim != 2 or obs.shape[1:] != model.observation_space.shape:
        raise ValueError(f"observations must be (n, {model.observation_space.shape[0]}), got {obs.shape}")
    if actions.shape != (len(obs),) + model.action_space.shape:
        raise ValueError(f"actions must be ({len(obs)}, {model.action_space.shape[0]}), got {actions.shape}")
    if not (np.isfinite(obs).all() and np.isfinite(actions).all()):
        raise ValueError("demonstrations must be finite")
    policy = model.policy
    policy.set_training_mode(True)
    optimiser = torch.optim.Adam(policy.parameters(), lr=learning_rate)
    rng = np.random.default_rng(seed)
    x_all, y_all = torch.as_tensor(obs), torch.as_tensor(actions)
    losses = []
    for _ in tqdm(range(epochs), desc="behaviour cloning", unit="epoch", disable=not progress):
        order = rng.permutation(len(obs))
        total = 0.0
        for start in range(0, len(order), batch_size):
            idx = torch.as_tensor(order[start:start + batch_size])
            mean = policy.get_distribution(x_all[idx]).distribution.mean
            loss = ((mean - y_all[idx]) ** 2).mean()
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / len(order))
    policy.set_training_mode(False)
    return losses
