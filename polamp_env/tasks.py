"""Where an episode's task comes from, resolved once from the env config.

Both simulators, the pymunk env and the batched twin, draw their tasks here, so the same
config means the same task distribution in both. In order of precedence: an explicit
``start``/``goal``; the tasks of the ``scene`` (a shipped name, a ``Scene``, or a list of
them: the curriculum trains on several fragments at once); the paper's empty-stage sampler
on ``map_size``. ``obstacles`` and ``npcs`` add to any of them; ``npc_count`` adds random
NPC cars with generated scripts.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

import scenarios
from scenarios.generators import place_npcs, sample_empty_task
from scenarios.geometry import inside_map
from scenarios.kinematics import CarShape, footprint
from scenarios.scene import Box, NPCScript, Scene, Task


class ConfigError(ValueError):
    """A configuration value the environment cannot use."""


def number_array(value: object) -> np.ndarray | None:
    """``value`` as a float array, or None if it is not numbers: strings, bools, None and ragged
    lists (numpy would raise a bare error on them, or quietly turn True into 1.0)."""
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):
        return None
    return arr.astype(np.float64) if arr.dtype.kind in "iuf" else None


def task_state(value: object, what: str) -> np.ndarray:
    """An explicit start or goal as a rear-axle state (x, y, theta, v, gamma); 3 numbers are a
    pose, the car at rest with its wheels straight."""
    wanted = "5 numbers (x, y, theta, v, gamma) or 3 (x, y, theta: at rest)"
    state = number_array(value)
    if state is None:
        raise ConfigError(f"task {what} must have {wanted}, got {value!r}")
    if state.shape not in ((5,), (3,)):
        raise ConfigError(f"task {what} must have {wanted}, got shape {state.shape}")
    if not np.all(np.isfinite(state)):
        raise ConfigError(f"task {what} must be finite, got {state.tolist()}")
    return np.concatenate([state, np.zeros(5 - len(state))])


@dataclass(frozen=True, eq=False)
class TaskSource:
    """The scenes in force (each with its static boxes) and how tasks are drawn from them."""

    scenes: tuple[Scene, ...]
    boxes: tuple[np.ndarray, ...]       # per scene: (n, 5) scene boxes + config obstacles
    tasks: tuple[tuple[int, int], ...]  # (scene, task) pairs of every scene task, flattened
    explicit: Task | None
    task_index: int | None
    extra_npcs: tuple[NPCScript, ...]
    npc_count: int
    control_period: int

    @classmethod
    def from_config(cls, c: dict) -> TaskSource:
        spec = c["scene"]
        specs = spec if isinstance(spec, (list, tuple)) else [spec]
        scenes = []
        for s in specs:
            if s is None:
                scenes.append(Scene("custom", tuple(c["map_size"]), control_period=int(c["control_period"])))
            elif isinstance(s, str):
                scenes.append(scenarios.load(s))
            elif isinstance(s, Scene):
                scenes.append(s)
            else:
                raise ConfigError("scene must be a scene name, a Scene, a list of them or None, "
                                  f"got {type(s).__name__}")
        if not scenes:
            raise ConfigError("scene is an empty list")
        extra = np.asarray(c["obstacles"], dtype=np.float64).reshape(-1, 5) if len(c["obstacles"]) else np.zeros((0, 5))
        for row in extra:
            Box(*row)  # validates sizes and finiteness with a clear message
        boxes = tuple(np.concatenate([s.box_array(), extra]) for s in scenes)
        tasks = tuple((i, j) for i, s in enumerate(scenes) for j in range(len(s.tasks)))
        # check_config made each controls an (n, 2) array or empty; reshape gives [] its 2 columns
        extra_npcs = tuple(NPCScript(np.asarray(n["state"], dtype=np.float64),
                                     np.asarray(n["controls"], dtype=np.float64).reshape(-1, 2))
                           for n in c["npcs"])
        _check_npcs_inside(extra_npcs, scenes, CarShape(**c["vehicle"]))
        explicit = None
        if c["start"] is not None:
            explicit = Task(task_state(c["start"], "start"), task_state(c["goal"], "goal"), extra_npcs)
        index = c["task_index"]
        if index is not None and not 0 <= int(index) < len(tasks):
            raise ConfigError(f"task_index {index} out of range: the scene(s) hold {len(tasks)} tasks")
        if int(c["npc_count"]) and any(s.polygons for s in scenes):
            named = next(s.name for s in scenes if s.polygons)
            raise ConfigError(f"npc_count places random NPCs among boxes only, and scene {named!r} has polygon "
                              "obstacles; give the scene's tasks their NPCs instead")
        periods = {s.control_period for s in scenes}
        if len(periods) > 1:
            raise ConfigError(f"the scenes given disagree on control_period: {sorted(periods)}")
        period = periods.pop()
        return cls(tuple(scenes), boxes, tasks, explicit, None if index is None else int(index), extra_npcs,
                   int(c["npc_count"]), period)

    @property
    def max_npcs(self) -> int:
        """The most NPC cars any drawn task can have (sizes the batched env's arrays)."""
        most = max((len(self.scenes[i].tasks[j].npcs) for i, j in self.tasks), default=0)
        return (0 if self.explicit is not None else most) + len(self.extra_npcs) + self.npc_count

    def draw(self, rng: np.random.Generator, is_free: Callable[[int, np.ndarray], bool]) -> tuple[int, Task]:
        """A scene index and a task; ``is_free(scene, state)`` vets sampled starts and goals."""
        if self.explicit is not None:
            scene, task = 0, self.explicit
        elif self.tasks:
            i = self.task_index if self.task_index is not None else int(rng.integers(len(self.tasks)))
            scene, j = self.tasks[i]
            t = self.scenes[scene].tasks[j]
            task = Task(t.start, t.goal, t.npcs + self.extra_npcs)
        else:
            scene = int(rng.integers(len(self.scenes)))
            for _ in range(1000):  # the built-in sampler: the paper's empty-stage tasks
                t = sample_empty_task(rng, size=self.scenes[scene].size)
                if is_free(scene, t.start) and is_free(scene, t.goal):
                    break
            else:
                raise ConfigError("could not sample a collision-free task in 1000 tries on map "
                                  f"{self.scenes[scene].size}")
            task = Task(t.start, t.goal, self.extra_npcs)
        if self.npc_count:
            s = self.scenes[scene]
            boxes = tuple(Box(*b) for b in self.boxes[scene])
            npcs, _ = place_npcs(rng, self.npc_count, s.size, boxes, [task.start, task.goal],
                                 control_period=self.control_period)
            task = Task(task.start, task.goal, task.npcs + tuple(npcs))
        return scene, task


def _check_npcs_inside(npcs: tuple[NPCScript, ...], scenes: list[Scene], shape: CarShape) -> None:
    """The config's NPCs join every task of every scene, so each must start inside every map
    (the rule the scene reader applies to a file's NPCs)."""
    for i, npc in enumerate(npcs):
        car = footprint(npc.state, shape)
        for scene in scenes:
            if not inside_map(car, scene.size):
                x, y, theta = npc.state[:3]
                raise ConfigError(f"npcs[{i}].state: the NPC at ({x:.2f}, {y:.2f}, {theta:.3f}) leaves the map "
                                  f"{scene.size} of scene {scene.name!r}")
