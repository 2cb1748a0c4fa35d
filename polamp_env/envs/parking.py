"""``polamp-parking-v0``: the paper's learning problem as a highway-env scenario.

A car-like robot (paper eq. 1) must reach a goal state among static boxes and NPC cars
that follow control scripts. It subclasses highway-env's ``AbstractEnv`` for its
configuration and lifecycle conventions (``default_config()`` merged with the user's,
``reset(options={"config": ...})``, ``info["is_success"]``) and replaces what is slow or
does not fit (road, observation types, ``_simulate``, the viewer) with our car, our pymunk
world and an offscreen pygame renderer.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.envs.common.observation import ObservationType

from polamp_env import config as config_module, core
from polamp_env.core import REWARD_TERMS
from polamp_env.tasks import ConfigError, TaskSource
from polamp_env.traffic import Traffic
from polamp_env.world import World
from scenarios import kinematics
from scenarios.tolerance import GoalTolerance

# highway-env's own defaults that describe its road simulation, which this env does not have:
# its observation/action factories (our observation type is PolampObservation, our action is
# (a, omega)), its simulation/policy frequencies (our step is limits.dt), its traffic and its viewer
HIGHWAY_ONLY_KEYS = ("observation", "action", "simulation_frequency", "policy_frequency", "other_vehicles_type",
                     "centering_position", "render_agent", "offscreen_rendering", "manual_control",
                     "real_time_rendering", "neighbour_vehicles_connected_lanes")


class PolampObservation(ObservationType):
    """The env's observation as a highway-env observation type: ``polamp_env.core`` casts the beams
    (now, and against the NPCs' known poses ahead) and assembles every feature."""

    def space(self) -> gym.spaces.Box:
        return config_module.spaces(self.env.config)[0]

    def observe(self) -> np.ndarray:
        return self.env.observation()


class PolampParkingEnv(AbstractEnv):
    """Drive from a start state to a goal state without touching anything.

    Observation (float32, 49 values by default): 39 lidar ranges / range, then the paper's
    features (dx, dy, dtheta, dv, dgamma, theta, v, gamma, a, omega), scaled to O(1), then the
    optional channels the config turns on (``lidar.deltas``, ``lidar.predict``,
    ``nearest_cars``). The goal offset (dx, dy) is in the car's own frame, dtheta is the
    wrapped heading error and theta the heading relative to the episode's start heading, so
    the observation does not change when the whole scene is moved rigidly. Action: (a, omega)
    normalised to [-1, 1]^2.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    @classmethod
    def default_config(cls) -> dict:
        """highway-env's defaults (less those of its road simulation), then ours."""
        config = super().default_config()
        for key in HIGHWAY_ONLY_KEYS:
            config.pop(key, None)
        config.update(config_module.default_config())
        return config

    def __init__(self, config: dict | None = None, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        super().__init__(config, render_mode)

    # ----------------------------------------------------------------- configuration (highway-env hooks)
    def configure(self, config: dict | None) -> None:
        """Merge ``config`` into the current configuration recursively, checking every value
        (highway-env's ``dict.update`` would drop nested defaults and accept typos)."""
        if not config:
            return
        self.config = config_module.resolve(self.config, config)

    def update_metadata(self, video_real_time_ratio: int = 2) -> None:
        """Frames per second of videos: one frame per step of ``limits.dt``, played in real time."""
        self.metadata = {**self.metadata, "render_fps": round(1.0 / float(self.config["limits"]["dt"]))}

    def define_spaces(self) -> None:
        """The car, its limits, and the spaces; the spaces are rebuilt only when they change."""
        c = self.config
        self.car, self.limits = config_module.vehicle_model(c)
        self.params = core.car_params(self.limits, self.car)
        self.obs_spec = config_module.observation_spec(c)
        self.shaping = config_module.progress_shaping(c)
        key = (len(self.obs_spec.offsets), self.limits.v_min / self.limits.v_max, self.obs_spec.deltas,
               tuple(self.obs_spec.predict.tolist()), self.obs_spec.nearest, float(c["lidar"]["range"]))
        if getattr(self, "_spaces_key", None) != key:
            self._spaces_key = key
            self.observation_type = PolampObservation(self)
            self.observation_space = self.observation_type.space()
            self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

    # ----------------------------------------------------------------- the scene
    @property
    def task_source(self) -> TaskSource:
        """The scenes and task rule of the current config (resolved once per configuration)."""
        if getattr(self, "_task_source_config", None) is not self.config:
            self._task_source = TaskSource.from_config(self.config)
            self._task_source_config = self.config
        return self._task_source

    def _world_for(self, size: tuple[float, float], boxes: np.ndarray, n_npcs: int, polygons=()) -> World:
        """A pymunk world for these boxes, polygons (convex parts) and NPC count, reused across
        resets while they stay the same."""
        car = (self.car.length, self.car.width)
        key = (tuple(size), boxes.tobytes(), tuple(p.tobytes() for p in polygons), n_npcs, car,
               bool(self.config["border"]))
        if getattr(self, "_world_key", None) != key:
            self._world_key = key
            self._world = World(size, boxes, n_npcs, car, car, self.config["border"], polygons)
            # the same obstacles for the core's lidar kernel, which casts the beams (pymunk collides)
            self._packed = core.pack_scenes([boxes], [size], bool(self.config["border"]), polygons=[polygons])
        return self._world

    def _is_free(self, world: World, state: np.ndarray, npcs: bool = True) -> bool:
        world.place_robot(kinematics.center_pose(state, self.car))
        return not world.robot_collides(npcs)

    def _reset(self) -> None:
        source = self.task_source
        extra = len(source.extra_npcs)
        extra_poses = Traffic(source.extra_npcs, 1, self.limits, self.car).centers_at_step(0) if extra else None

        def free(scene: int, state: np.ndarray) -> bool:  # for sampled tasks: clear of everything at t = 0
            world = self._world_for(source.scenes[scene].size, source.boxes[scene], extra,
                                    source.scenes[scene].convex_parts())
            if extra:
                world.place_npcs(extra_poses)
            return self._is_free(world, state)

        scene_index, task = source.draw(self.np_random, free)
        scene, boxes = source.scenes[scene_index], source.boxes[scene_index]
        self.scene_size = scene.size
        self.task = task
        self.traffic = Traffic(task.npcs, source.control_period, self.limits, self.car)
        # the NPCs' body-centre poses (T, n, 3) over the episode and what the observation looks ahead
        horizon = int(self.config["max_steps"]) + core.lookahead(self.obs_spec)
        self.npc_table = np.ascontiguousarray(self.traffic.centers_until(horizon).transpose(1, 0, 2))
        self.world = self._world_for(scene.size, boxes, len(self.traffic), scene.convex_parts())
        for state, what in ((task.start, "start"), (task.goal, "goal")):
            self._check_pose(state, what)
        self.world.place_npcs(self.npc_table[0])
        if not self._is_free(self.world, task.start):
            raise ConfigError(f"the start {np.round(task.start[:3], 3).tolist()} overlaps a moving car at t = 0")
        self.state = np.array(task.start, dtype=np.float64)
        self.state[3] = np.clip(self.state[3], self.limits.v_min, self.limits.v_max)
        self.goal = np.array(task.goal, dtype=np.float64)
        self.start_heading = float(self.state[2])
        self.control = np.zeros(2)
        self.steps = 0
        self.time = 0.0
        self.trajectory = [self.state.copy()]
        self.world.place_robot(self._center())
        self._distance = self._goal_distance()
        self._rho = core.progress_distance(self.state, self.goal, self.shaping)
        self._last_ranges = np.zeros(len(self.obs_spec.offsets))
        self._touch_radius = 2.0 * math.hypot(self.car.length / 2, self.car.width / 2) + 0.5
        self._step_facts = None  # what the last step did, for the reward, termination and info hooks

    def _check_pose(self, state: np.ndarray, what: str) -> None:
        """A start or goal must keep the whole car inside the map and off every static box."""
        corners = kinematics.footprint(state, self.car)
        w, h = self.scene_size
        if corners.min() < 0 or np.any(corners[:, 0] > w) or np.any(corners[:, 1] > h):
            raise ConfigError(f"the {what} {np.round(state[:3], 3).tolist()} puts the car outside the map "
                              f"[0, {w}] x [0, {h}]")
        if not self._is_free(self.world, state, npcs=False):
            raise ConfigError(f"the {what} {np.round(state[:3], 3).tolist()} puts the car inside an obstacle")

    # ----------------------------------------------------------------- the loop
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """highway-env's reset (config from ``options["config"]``, ``_reset``, the observation
        type, ``_info``); a config that fails keeps the one before it, so the next reset works."""
        before = self.config  # configure() builds a new dict, so this one stays as it was
        try:
            return super().reset(seed=seed, options=options)
        except Exception:
            self.config = before
            self._task_source_config = None
            raise

    def step(self, action):
        """highway-env's step without its road: ``_simulate``, then the observation type and
        the ``_reward``, ``_is_terminated``, ``_is_truncated`` and ``_info`` hooks."""
        self._simulate(action)
        obs = self.observation_type.observe()
        reward = self._reward(action)
        terminated, truncated = self._is_terminated(), self._is_truncated()
        info = self._info(obs, action)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def _simulate(self, action) -> None:
        """One step of the car (``core.step_into``) and of the NPCs; collision by pymunk."""
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (2,):
            raise ValueError(f"action must have shape (2,) = (a, omega) in [-1, 1], got shape {action.shape}")
        a, omega = action.tolist()
        if not (math.isfinite(a) and math.isfinite(omega)):
            raise ValueError(f"action must be finite, got {[a, omega]}")
        self.control = np.array([min(max(a, -1.0), 1.0) * self.limits.a_max,
                                 min(max(omega, -1.0), 1.0) * self.limits.omega_max])
        new_state, wanted = np.empty((1, 5)), np.empty((1, 2))
        core.step_into(self.state[None], self.control[:1], self.control[1:], self.params, new_state, wanted)
        self.state = new_state[0]
        self.steps += 1
        self.time = self.steps * self.limits.dt
        self.trajectory.append(self.state.copy())
        center = self._center()
        if len(self.traffic):  # only the cars that can touch the robot: both bodies' radii apart
            self.world.place_npcs(self._npc_poses(self.steps), (center[0], center[1], self._touch_radius))
        self.world.place_robot(center)
        collided = self.world.robot_collides()
        self._distance = self._goal_distance()
        last_rho, self._rho = self._rho, core.progress_distance(self.state, self.goal, self.shaping)
        tolerance = GoalTolerance.of(self.config["goal_tolerance"]).array()
        success = not collided and bool(core.goal_reached(self.state, self.goal, tolerance))
        self._step_facts = (success, collided, last_rho, self._rho, float(self.state[3]), wanted[0])

    def _rewards(self, action=None) -> dict[str, float]:
        """The paper's reward terms of the last step (``core.reward_into``), unweighted."""
        return dict(zip(REWARD_TERMS, self._reward_terms()[1].tolist()))

    def _reward(self, action=None) -> float:
        return self._reward_terms()[0]

    def _reward_terms(self) -> tuple[float, np.ndarray]:
        terms = np.zeros(len(REWARD_TERMS))
        if self._step_facts is None:
            return 0.0, terms
        weights = np.asarray(self.config["reward_weights"], dtype=np.float64)
        total = core.reward_into(*self._step_facts, self.params, weights, terms)
        return float(total), terms

    def _is_terminated(self) -> bool:
        """Success or collision."""
        return self._step_facts is not None and (self._step_facts[0] or self._step_facts[1])

    def _is_truncated(self) -> bool:
        return not self._is_terminated() and self.steps >= int(self.config["max_steps"])

    def _info(self, obs, action=None) -> dict:
        success, collided = (False, False) if self._step_facts is None else self._step_facts[:2]
        self.done = self._is_terminated() or self._is_truncated()
        return {"is_success": success, "is_collision": collided, "distance": self._distance,
                "time": self.time, **self._rewards(action)}

    def _goal_distance(self) -> float:
        return float(math.hypot(self.goal[0] - self.state[0], self.goal[1] - self.state[1]))

    def _center(self) -> tuple[float, float, float]:
        """The body centre (x, y, theta) of the robot, where its shape and its lidar sit."""
        x, y, theta = self.state[:3].tolist()
        d = self.car.center_offset
        return x + d * math.cos(theta), y + d * math.sin(theta), theta

    def _npc_poses(self, step: int) -> np.ndarray:
        return self.npc_table[min(step, len(self.npc_table) - 1)]

    def lidar_angles(self) -> np.ndarray:
        """World-frame angles of the beams: evenly over 360 degrees, the first straight ahead."""
        return self.state[2] + self.obs_spec.offsets

    def lidar_ranges(self) -> np.ndarray:
        """Metres to the first obstacle along each beam, cast from the body centre (for drawing:
        the observation's own beams, without advancing its deltas channel)."""
        obs = self._observe(self._last_ranges.copy())
        return obs[:len(self.obs_spec.offsets)].astype(np.float64) * self.obs_spec.max_range

    def observation(self) -> np.ndarray:
        """The observation now, in one call of the core (``core.observe``): the beams against the
        boxes, the border and the NPCs now and where they will be (the core's exact ray-rectangle
        kernel; tests hold it to shapely's ray casts), and every feature."""
        return self._observe(self._last_ranges)

    def _observe(self, last: np.ndarray) -> np.ndarray:
        obs = np.empty(core.obs_size(self.obs_spec), dtype=np.float32)
        core.observe(self.state, self.goal, self.start_heading, self.control, self._packed, 0, self.npc_table,
                     self.steps, len(self.traffic), self.params, self.obs_spec, obs, last, self.steps == 0)
        return obs

    # ----------------------------------------------------------------- rendering
    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn('render() called without a render_mode; make the env with render_mode="rgb_array"')
            return None
        if self.viewer is None:  # highway-env's name for it: AbstractEnv.close() closes it
            from polamp_env.render import Renderer
            self.viewer = Renderer(self, human=self.render_mode == "human")
        return self.viewer.draw()
