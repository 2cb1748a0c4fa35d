"""A planning query: a map, a start, a goal and the moving cars, checked before any search.

The query owns what every planner and the steer read: the scene packed for the simulation
core (static rectangles and convex polygon parts in their grid, map size, border), the car's parameters, the
observation layout, and the NPCs' body-centre poses at every step of the planning horizon,
``Obs(t)`` as one table the compiled steer indexes.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np

import scenarios
from polamp_env import config as env_config, core, reeds_shepp
from polamp_env.tasks import ConfigError, TaskSource
from polamp_env.traffic import Traffic
from scenarios.scene import NPCScript, Scene, Task


class PlanningError(ValueError):
    """A query no planner can take: a start or goal in collision or off the map, a bad option."""


def short(value) -> str:
    """``value``'s repr in at most 80 characters, for an error message."""
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


# the env options that only say what a policy observes (not the car or the task): a problem takes a
# policy's own (Problem.for_policy)
OBSERVATION_KEYS = ("lidar", "nearest_cars")


@dataclass
class Problem:
    """``start`` and ``goal`` are rear-axle states (x, y, theta, v, gamma) on ``scene``'s map."""

    scene: Scene
    start: np.ndarray
    goal: np.ndarray
    npcs: tuple[NPCScript, ...] = ()
    horizon: float = 300.0      # s: NPC poses are known (and plans may last) this long
    config: dict | None = None  # env config overrides (car, limits, lidar); the map comes from ``scene``

    def __post_init__(self) -> None:
        self.start = _state(self.start, "start")
        self.goal = _state(self.goal, "goal")
        self.npcs = tuple(self.npcs)
        if not (math.isfinite(self.horizon) and self.horizon > 0):
            raise PlanningError(f"horizon must be a positive number of seconds, got {self.horizon!r}")
        bare = Scene(self.scene.name, self.scene.size, self.scene.boxes, (), self.scene.control_period,
                     polygons=self.scene.polygons)
        overrides = dict(self.config or {})
        if "scene" in overrides:
            raise PlanningError("give the map as Problem.scene, not in config")
        try:
            self.env_config = env_config.resolve(env_config.default_config(),
                                                 {**overrides, "scene": bare, "border": True})
        except ConfigError as exc:
            raise PlanningError(str(exc)) from exc
        c = self.env_config
        self.car, self.limits = env_config.vehicle_model(c)
        self.params = core.car_params(self.limits, self.car)
        self.obs_spec = env_config.observation_spec(c)
        self.observation_space, self.action_space = env_config.spaces(c)
        boxes = TaskSource.from_config({**c, "start": None, "goal": None}).boxes[0]  # the scene's and config's boxes
        self.packed = core.pack_scenes([boxes], [self.scene.size], border=True, polygons=[self.scene.convex_parts()])
        self.dt = self.limits.dt
        self.horizon_steps = int(round(self.horizon / self.dt))
        traffic = Traffic(self.npcs, self.scene.control_period, self.limits, self.car)
        # (steps + 1, n_npcs, 3): contiguous per step, as the steer reads it
        self.npc_centers = np.ascontiguousarray(traffic.centers_until(self.horizon_steps).transpose(1, 0, 2))
        self.traffic = traffic
        lim = self.limits
        for state, what in ((self.start, "start"), (self.goal, "goal")):
            if not (lim.v_min <= state[3] <= lim.v_max and abs(state[4]) <= lim.gamma_max):
                raise PlanningError(f"the {what}'s speed and steering {state[3:].tolist()} lie outside the car's "
                                    f"limits: v in [{lim.v_min:g}, {lim.v_max:g}] m/s, "
                                    f"|gamma| <= {lim.gamma_max:.4f} rad")
        for state, what in ((self.start, "start"), (self.goal, "goal")):
            problem = self.pose_problem(state)
            if problem:
                raise PlanningError(f"the {what} {np.round(state[:3], 3).tolist()} puts the car {problem}")
        if len(self.npcs):
            problem = self.pose_problem(self.start, self.npc_centers[0])
            if problem:
                raise PlanningError(f"the start {np.round(self.start[:3], 3).tolist()} puts the car {problem}")

    @classmethod
    def from_scene(cls, scene: str | Scene, task: int = 0, npcs: bool = True, **kwargs) -> Problem:
        """Task ``task`` of a shipped scene (by name) or a Scene, with its moving cars."""
        scene = scenarios.load(scene) if isinstance(scene, str) else scene
        if not scene.tasks:
            raise PlanningError(f"scene {scene.name!r} has no tasks; build a Problem with start and goal")
        if not 0 <= task < len(scene.tasks):
            raise PlanningError(f"scene {scene.name!r} has tasks 0..{len(scene.tasks) - 1}, not {task}")
        t: Task = scene.tasks[task]
        return cls(scene, t.start, t.goal, t.npcs if npcs else (), **kwargs)

    def for_policy(self, policy_config: dict) -> Problem:
        """This problem as a policy trained with the env options ``policy_config`` observes it
        (``planners.env_config_for``): the same scene, start, goal and cars, with the policy's
        observation options (``OBSERVATION_KEYS``: its lidar channels, the nearest cars) over this
        problem's own, so that ``plan(Problem.from_scene(...), "rrt")`` works with any policy. The
        car itself (its gear, limits) is the task's, not the policy's: a mismatch there is left to
        RL-Steer, which refuses it. The problem itself where nothing changes; a PlanningError
        where this problem's own config sets an observation option otherwise."""
        own = dict(self.config or {})
        policy_config = {k: v for k, v in policy_config.items() if k in OBSERVATION_KEYS}
        try:
            theirs = env_config.resolve(env_config.default_config(), dict(policy_config))
        except ConfigError as exc:
            raise PlanningError(f"the policy's env config {policy_config} is unusable: {exc}") from exc
        changed = [k for k in policy_config if theirs[k] != self.env_config[k]]
        clash = [k for k in changed if k in own]
        if clash:
            raise PlanningError(f"the problem's config sets {', '.join(clash)} to "
                                f"{', '.join(repr(own[k]) for k in clash)}, the policy was trained with "
                                f"{', '.join(repr(policy_config[k]) for k in clash)}: build the problem with "
                                "config=planners.env_config_for(policy), or leave those keys out")
        if not changed:
            return self
        return Problem(self.scene, self.start, self.goal, self.npcs, self.horizon,
                       {**own, **{k: policy_config[k] for k in changed}})

    @property
    def size(self) -> tuple[float, float]:
        return self.scene.size

    def pose_problem(self, state: np.ndarray, npc_poses: np.ndarray | None = None) -> str | None:
        """What is wrong with the car at ``state`` (off the map, in a box, on one of the cars at
        ``npc_poses``), or None."""
        return core.pose_problem(self.packed, 0, np.asarray(state, dtype=np.float64), self.params, npc_poses)

    def pose_is_free(self, state: np.ndarray) -> bool:
        """The car at ``state`` is inside the map and off every box and polygon (moving cars ignored)."""
        return self.pose_problem(state) is None

    def arc_is_free(self, state: np.ndarray, curvature: float, length: float) -> bool:
        """The car driving ``length`` m at ``curvature`` (1/m, + to the left) from ``state`` stays
        inside the map and off every static box (checked every quarter metre)."""
        return bool(arc_free(float(state[0]), float(state[1]), float(state[2]), float(curvature), float(length),
                             self.packed, self.params, np.zeros(3)))

    def reeds_shepp_lengths(self, states: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """The Reeds-Shepp path length (m) from each state (rows of x, y, heading, ...) to ``pose``
        for this car (its least turning radius; reversing allowed), ignoring obstacles: the env's
        table of OMPL's lengths (``polamp_env.reeds_shepp``)."""
        states = np.ascontiguousarray(np.atleast_2d(states), dtype=np.float64)
        return reeds_shepp_lengths(states, np.asarray(pose, dtype=np.float64), self._reeds_shepp)

    @functools.cached_property
    def _reeds_shepp(self) -> core.Shaping:
        return reeds_shepp.shaping("reeds_shepp", self.car.wheelbase, self.limits.gamma_max)

    @functools.cached_property
    def npc_speed(self) -> float:
        """The fastest any NPC's body centre moves (m/s) over the horizon: how far a car can
        come in a given time, for a broad phase (0 without moving cars)."""
        table = self.npc_centers
        if not len(self.npcs) or len(table) < 2:
            return 0.0
        return float(np.hypot(*np.diff(table[:, :, :2], axis=0).transpose(2, 0, 1)).max()) / self.dt

    def npc_poses_at_steps(self, steps: np.ndarray) -> np.ndarray:
        """Body-centre poses ``(n_npcs, len(steps), 3)`` of every NPC at the given step indices."""
        steps = np.asarray(steps, dtype=np.int64)
        if len(steps) and steps.max() > self.horizon_steps:
            self.traffic.states_at_step(int(steps.max()))
            return self.traffic.centers_until(int(steps.max()))[:, steps]
        return self.npc_centers[steps].transpose(1, 0, 2)


@numba.njit(cache=True)
def reeds_shepp_lengths(states, pose, shaping):
    lengths = np.empty(states.shape[0])
    for i in range(states.shape[0]):
        lengths[i] = core.progress_distance(states[i], pose, shaping)
    return lengths


@numba.njit(cache=True)
def arc_free(x, y, th, kappa, length, packed, p, out):
    """Drive ``length`` m at curvature ``kappa`` from (x, y, th) on map 0 of ``packed``; False if
    the car hits a box or the border on the way (``out``: the last free pose reached)."""
    n = max(int(math.ceil(length / 0.25)), 1)
    car = np.empty(core.RECT)
    state = np.zeros(5)
    for k in range(1, n + 1):
        nx, ny, nth = core.arc_pose(x, y, th, kappa, length * k / n)
        state[0], state[1], state[2] = nx, ny, nth
        core.car_rect(state, p, car)
        if core.hits_static(car, packed, 0):
            return False
        out[0], out[1], out[2] = nx, ny, nth
    return True


def _state(value, what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    if arr.shape == (3,):
        arr = np.concatenate([arr, [0.0, 0.0]])
    if arr.shape != (5,):
        raise PlanningError(f"the {what} must be (x, y, theta) or (x, y, theta, v, gamma), got {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise PlanningError(f"the {what} must be finite, got {arr.tolist()}")
    return arr
