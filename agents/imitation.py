"""Behaviour cloning: fit a PPO policy's mean action to an expert's, before PPO fine-tunes it.

The demonstrations (observation, normalised action) come from a planner that knows the
moving cars (``planners.expert``); this module only does the supervised step, so it stays
below the planners in the layering. Only the actor's mean moves: the loss is the squared
error of the Gaussian's mean against the expert action, so the critic and the action noise
are left as they were for PPO to carry on from.

``BCRegulariser`` applies the same loss during PPO (a callback): a few steps on the
demonstrations before each rollout, so the policy keeps being pulled towards the expert
while PPO goes on improving it, rather than being cloned once and then left to PPO.
"""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from tqdm.auto import tqdm


def load_demos(path) -> tuple[np.ndarray, np.ndarray]:
    """The (observations, actions) of a demonstrations file (``planners.expert.Demos.save``)."""
    with np.load(path, allow_pickle=False) as data:
        if "obs" not in data or "actions" not in data:
            raise ValueError(f"{path} is not a demonstrations file (it needs arrays 'obs' and 'actions')")
        return data["obs"], data["actions"]


def check_demos(model: PPO, obs, actions) -> tuple[torch.Tensor, torch.Tensor]:
    """The demonstrations as tensors, refused unless they fit ``model``'s spaces and are finite."""
    obs = np.asarray(obs, dtype=np.float32)
    actions = np.asarray(actions, dtype=np.float32)
    if obs.ndim != 2 or obs.shape[1:] != model.observation_space.shape:
        raise ValueError(f"observations must be (n, {model.observation_space.shape[0]}), got {obs.shape}")
    if actions.shape != (len(obs),) + model.action_space.shape:
        raise ValueError(f"actions must be ({len(obs)}, {model.action_space.shape[0]}), got {actions.shape}")
    if len(obs) == 0:
        raise ValueError("no demonstrations")
    if not (np.isfinite(obs).all() and np.isfinite(actions).all()):
        raise ValueError("demonstrations must be finite")
    return torch.as_tensor(obs), torch.as_tensor(actions)


def mean_loss(policy, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
    """The cloning loss: squared error of the policy's Gaussian mean against the expert actions."""
    return ((policy.get_distribution(obs).distribution.mean - actions) ** 2).mean()


def behaviour_clone(model: PPO, obs: np.ndarray, actions: np.ndarray, epochs: int = 20, batch_size: int = 1024,
                    learning_rate: float = 3e-4, seed: int = 0, progress: bool = True) -> list[float]:
    """Train ``model``'s policy mean on (``obs``, ``actions``) in place; the mean loss per epoch."""
    x_all, y_all = check_demos(model, obs, actions)
    policy = model.policy
    policy.set_training_mode(True)
    optimiser = torch.optim.Adam(policy.parameters(), lr=learning_rate)
    rng = np.random.default_rng(seed)
    losses = []
    for _ in tqdm(range(epochs), desc="behaviour cloning", unit="epoch", disable=not progress):
        order = rng.permutation(len(x_all))
        total = 0.0
        for start in range(0, len(order), batch_size):
            idx = torch.as_tensor(order[start:start + batch_size])
            loss = mean_loss(policy, x_all[idx], y_all[idx])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / len(order))
    policy.set_training_mode(False)
    return losses


class BCRegulariser(BaseCallback):
    """Behaviour cloning beside PPO: before each rollout (so after PPO's last update, and the
    rollout's log-probabilities are the cloned policy's) ``steps`` Adam steps of the cloning
    loss on random batches of the demonstrations, at
    ``learning_rate`` (the trainer keeps it at PPO's). One object serves every ``learn`` call
    of a run, so its optimiser's state carries over. Logs the loss as ``train/bc_loss``."""

    def __init__(self, obs: np.ndarray, actions: np.ndarray, steps: int, batch_size: int = 256,
                 learning_rate: float = 1e-4, seed: int = 0) -> None:
        super().__init__()
        if steps < 1 or batch_size < 1:
            raise ValueError(f"BC steps and batch size must be >= 1, got {steps} and {batch_size}")
        self.obs, self.actions, self.steps, self.batch_size = obs, actions, steps, batch_size
        self.learning_rate = learning_rate
        self.rng = np.random.default_rng(seed)
        self.optimiser = None

    def _on_training_start(self) -> None:
        if self.optimiser is None:  # the first learn call: check and convert the demonstrations once
            self.x, self.y = check_demos(self.model, self.obs, self.actions)
            self.optimiser = torch.optim.Adam(self.model.policy.parameters(), lr=self.learning_rate)

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        policy = self.model.policy
        for group in self.optimiser.param_groups:
            group["lr"] = self.learning_rate
        policy.set_training_mode(True)
        total = 0.0
        for _ in range(self.steps):
            idx = torch.as_tensor(self.rng.integers(0, len(self.x), self.batch_size))
            loss = mean_loss(policy, self.x[idx], self.y[idx])
            self.optimiser.zero_grad()
            loss.backward()
            self.optimiser.step()
            total += float(loss.detach())
        policy.set_training_mode(False)
        self.logger.record("train/bc_loss", total / self.steps)
