"""Evaluate a steering policy on a task set: every task once, deterministic actions.

All tasks run at once, one batched env per task, so a 240-task validation set costs about
as much as a few hundred steps of one env.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

import scenarios
from polamp_env.batched import BatchedParkingEnv
from scenarios.scene import Scene

REVERSING_SPEED = 0.5  # m/s: faster than this backwards is reversing, not a brake overshooting zero


@dataclass
class Evaluation:
    """Outcome rates over a task set; time to goal averages the successful episodes;
    ``reversed_rate`` is the share of episodes that drove backwards at some step (a car with
    reverse gear may reach a goal behind it by a forward loop instead)."""

    task_set: str
    tasks: int
    success_rate: float
    collision_rate: float
    timeout_rate: float
    mean_time_to_goal: float | None
    mean_return: float
    reversed_rate: float = 0.0

    def table(self) -> str:
        ttg = "-" if self.mean_time_to_goal is None else f"{self.mean_time_to_goal:.1f} s"
        return ("| task set | tasks | success | collision | timeout | mean time to goal | mean return |\n"
                "|---|---:|---:|---:|---:|---:|---:|\n"
                f"| {self.task_set} | {self.tasks} | {100 * self.success_rate:.1f} % | "
                f"{100 * self.collision_rate:.1f} % | {100 * self.timeout_rate:.1f} % | {ttg} | "
                f"{self.mean_return:.2f} |")

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2)


def resolve_scenes(task_set: str | Scene | Sequence[str | Scene]) -> list[Scene]:
    """Scenes from a name, a Scene, a list of them, or a comma-separated list of names."""
    if isinstance(task_set, str):
        task_set = [s.strip() for s in task_set.split(",") if s.strip()]
    elif isinstance(task_set, Scene):
        task_set = [task_set]
    return [scenarios.load(s) if isinstance(s, str) else s for s in task_set]


def evaluate(policy: Callable[[np.ndarray], np.ndarray], task_set, config: dict | None = None,
             name: str | None = None) -> Evaluation:
    """Run ``policy`` (batch of observations -> batch of actions) on every task of ``task_set``."""
    scenes = resolve_scenes(task_set)
    pairs = [(i, task) for i, scene in enumerate(scenes) for task in scene.tasks]
    if not pairs:
        raise ValueError(f"task set {task_set!r} holds no tasks")
    env = BatchedParkingEnv(len(pairs), {**(config or {}), "scene": scenes, "task_index": None})
    for j, (scene_index, task) in enumerate(pairs):
        env.reset_one(j, task, scene_index)
    obs = env.observations()
    n = len(pairs)
    outcome = np.zeros(n, dtype=np.int8)  # 0 running, 1 success, 2 collision, 3 timeout
    time_to_goal = np.full(n, np.nan)
    returns = np.zeros(n)
    backed_up = np.zeros(n, dtype=bool)
    dt = env.limits.dt
    while (outcome == 0).any():
        steps_before = env.steps.copy()
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        running = outcome == 0
        returns[running] += reward[running]
        # an episode that ended now shows its next start (same-step reset): its last step is not counted
        backed_up |= running & (env.state[:, 3] < -REVERSING_SPEED)
        outcome[running & info["is_success"]] = 1
        outcome[running & info["is_collision"]] = 2
        outcome[running & truncated & ~terminated] = 3
        done_now = running & info["is_success"]
        time_to_goal[done_now] = (steps_before[done_now] + 1) * dt
    succeeded = outcome == 1
    names = [s.name for s in scenes]
    default_name = ",".join(names) if len(names) <= 3 else f"{names[0]} ... {names[-1]} ({len(names)} sets)"
    return Evaluation(
        task_set=name or default_name,
        tasks=n,
        success_rate=float(succeeded.mean()),
        collision_rate=float((outcome == 2).mean()),
        timeout_rate=float((outcome == 3).mean()),
        mean_time_to_goal=float(np.nanmean(time_to_goal)) if succeeded.any() else None,
        mean_return=float(returns.mean()),
        reversed_rate=float(backed_up.mean()),
    )


def sb3_policy(model) -> Callable[[np.ndarray], np.ndarray]:
    """An SB3 model as a deterministic batch policy."""
    def act(obs: np.ndarray) -> np.ndarray:
        return model.predict(obs, deterministic=True)[0]
    return act


def save_report(evaluation: Evaluation, path: str | Path) -> None:
    Path(path).write_text(evaluation.to_json() + "\n")
