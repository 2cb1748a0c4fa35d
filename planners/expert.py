"""Demonstrations from a planner that knows the moving cars: (observation, action) pairs to
warm-start the steering policy by behaviour cloning (``agents.imitation``).

The expert is A*-CMP's local solver (``planners.astar_cmp.solve_local``): a time-aware
lattice of constant-acceleration primitives checked exactly against the NPCs' known poses,
so it shows when to wait and when to go, which one lidar scan cannot. Each solved task is
replayed in the batched env, so the observations are exactly those the policy will see
(whatever channels the env config turns on), and the actions are the expert's controls in
the policy's normalised units.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

import scenarios
from planners.baselines.astar_cmp import solve_local
from planners.problem import PlanningError, Problem
from polamp_env.batched import BatchedParkingEnv
from scenarios.scene import Scene, Task
from scenarios.tolerance import TRAIN_TOLERANCE


@dataclass
class Demos:
    """Expert pairs: ``obs`` (n, n_obs) float32 and ``actions`` (n, 2) in [-1, 1], with what
    was tried: per task, whether the expert solved it and its replay reached the goal."""

    obs: np.ndarray
    actions: np.ndarray
    tasks: list[dict] = field(default_factory=list)

    def save(self, path: str | Path) -> None:
        np.savez_compressed(path, obs=self.obs, actions=self.actions, tasks=np.array(self.tasks, dtype=object))

    @classmethod
    def load(cls, path: str | Path) -> Demos:
        data = np.load(path, allow_pickle=True)
        return cls(data["obs"], data["actions"], list(data["tasks"]))

    @classmethod
    def concatenate(cls, parts: list[Demos]) -> Demos:
        return cls(np.concatenate([d.obs for d in parts]), np.concatenate([d.actions for d in parts]),
                   [t for d in parts for t in d.tasks])

    @property
    def solved(self) -> float:
        return float(np.mean([t["solved"] for t in self.tasks])) if self.tasks else 0.0


def replay(scene: Scene, task: Task, controls: np.ndarray, config: dict) -> tuple[np.ndarray, np.ndarray, bool]:
    """The expert's ``controls`` (n, 2) driven in the batched env on ``task``: the observations
    before each step, the normalised actions, and whether the episode ended in success."""
    env = BatchedParkingEnv(1, {**config, "scene": scene, "task_index": None})
    env.reset_one(0, task, 0)
    bounds = np.array([env.limits.a_max, env.limits.omega_max])
    actions = np.clip(controls / bounds, -1.0, 1.0)
    obs, success = [env.observations()[0]], False
    for k, action in enumerate(actions):
        ob, _, terminated, truncated, info = env.step(action[None])
        if terminated[0] or truncated[0]:
            success = bool(info["is_success"][0])
            actions = actions[:k + 1]
            break
        obs.append(ob[0])
    return np.array(obs[:len(actions)], dtype=np.float32), actions, success


def car_config(config: dict) -> dict:
    """The options of an env ``config`` that a Problem takes: all but the map and the task choice
    (a problem's map is its scene, its task its start and goal)."""
    return {k: v for k, v in config.items() if k not in ("scene", "task_index", "start", "goal")}


def expert_demos(task_sets: list[str | Scene], config: dict | None = None, tasks_per_set: int | None = None,
                 tolerance: tuple[float, ...] = TRAIN_TOLERANCE.pair, time_limit: float = 5.0,
                 progress: bool = True, max_tasks: int | None = None) -> Demos:
    """Solve the first ``tasks_per_set`` tasks of each set (the first ``max_tasks`` of those in
    all) with the expert and replay them in the env of ``config`` (the training env's options:
    observation channels, max_steps). Where that env's goal tolerance checks the speed, the
    expert's ``tolerance`` does too."""
    config = dict(config or {})
    speed = (config.get("goal_tolerance") or {}).get("speed")
    if speed is not None and len(tolerance) == 2:
        tolerance = (*tolerance, speed)
    obs, actions, record = [], [], []
    scenes = [scenarios.load(s) if isinstance(s, str) else s for s in task_sets]
    jobs = [(scene, j) for scene in scenes for j in range(min(len(scene.tasks), tasks_per_set or len(scene.tasks)))]
    jobs = jobs[:max_tasks]
    for scene, j in tqdm(jobs, desc="expert demonstrations", unit="task", disable=not progress):
        task = scene.tasks[j]
        started = time.perf_counter()
        entry = {"scene": scene.name, "task": j, "solved": False, "reached": False}
        try:
            # the expert drives the training env's car: with reverse: True it may back up too
            problem = Problem(scene, task.start, task.goal, task.npcs, config=car_config(config))
            plan = solve_local(problem, task.start, 0, task.goal, tolerance, time_limit)
        except PlanningError as exc:
            plan, entry["error"] = None, str(exc)
        if plan is not None:
            o, a, success = replay(scene, task, plan.controls, config)
            entry.update(solved=True, reached=success, steps=len(a))
            obs.append(o)
            actions.append(a)
        entry["seconds"] = round(time.perf_counter() - started, 3)
        record.append(entry)
    if not obs:
        raise PlanningError(f"the expert solved none of the {len(jobs)} tasks")
    return Demos(np.concatenate(obs), np.concatenate(actions), record)
