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

from polamp_env import config as config_module
from polamp_env import dynamics
from polamp_env.config import DELTA_SCALE, POSITION_SCALE, REWARD_TERMS
from polamp_env.tasks import ConfigError, TaskSource
from polamp_env.traffic import Traffic
from polamp_env.world import World
from scenarios import kinematics

def _wrap(angle: float) -> float:
    """A scalar angle wrapped into [-pi, pi) (the same rule as kinematics.wrap_angle)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class PolampParkingEnv(AbstractEnv):
    """Drive from a start state to a goal state without touching anything.

    Observation (float32, 49 values): 39 lidar ranges / range, then the paper's features
    (dx, dy, dtheta, dv, dgamma, theta, v, gamma, a, omega), scaled to O(1). The goal offset
    (dx, dy) is in the car's own frame, dtheta is the wrapped heading error and theta the
    heading relative to the episode's start heading, so the observation does not change
    when the whole scene is moved rigidly. Action: (a, omega) normalised to [-1, 1]^2.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    @classmethod
    def default_config(cls) -> dict:
        return config_module.default_config()

    def __init__(self, config: dict | None = None, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        super().__init__(config, render_mode)

    # ----------------------------------------------------------------- configuration
    def configure(self, config: dict | None) -> None:
        """Merge ``config`` into the current configuration, checking every value."""
        if not config:
            return
        self.config = config_module.resolve(self.config, config)

    def define_spaces(self) -> None:
        """The car, its limits, and the spaces; the spaces are rebuilt only when they change."""
        c = self.config
        self.car, self.limits = config_module.vehicle_model(c)
        self._params = dynamics.params(self.limits, self.car)
        self._beam_angles = config_module.beam_offsets(c)
        key = (len(self._beam_angles), self.limits.v_min / self.limits.v_max)
        if getattr(self, "_spaces_key", None) != key:
            self._spaces_key = key
            self.observation_space, self.action_space = config_module.spaces(c)

    # ----------------------------------------------------------------- the scene
    @property
    def task_source(self) -> TaskSource:
        """The scenes and task rule of the current config (resolved once per configuration)."""
        if getattr(self, "_task_source_config", None) is not self.config:
            self._task_source = TaskSource.from_config(self.config)
            self._task_source_config = self.config
        return self._task_source

    def _world_for(self, size: tuple[float, float], boxes: np.ndarray, n_npcs: int) -> World:
        """A pymunk world for these boxes and NPC count, reused across resets while they stay the same."""
        car = (self.car.length, self.car.width)
        key = (tuple(size), boxes.tobytes(), n_npcs, car, bool(self.config["border"]))
        if getattr(self, "_world_key", None) != key:
            self._world_key = key
            self._world = World(size, boxes, n_npcs, car, car, self.config["border"])
        return self._world

    def _is_free(self, world: World, state: np.ndarray, npcs: bool = True) -> bool:
        world.place_robot(kinematics.center_pose(state, self.car))
        return not world.robot_collides(npcs)

    def _reset(self) -> None:
        source = self.task_source
        extra = len(source.extra_npcs)
        extra_poses = Traffic(source.extra_npcs, 1, self.limits, self.car).centers_at_step(0) if extra else None

        def free(scene: int, state: np.ndarray) -> bool:  # for sampled tasks: clear of everything at t = 0
            world = self._world_for(source.scenes[scene].size, source.boxes[scene], extra)
            if extra:
                world.place_npcs(extra_poses)
            return self._is_free(world, state)

        scene_index, task = source.draw(self.np_random, free)
        scene, boxes = source.scenes[scene_index], source.boxes[scene_index]
        self.scene_size = scene.size
        self.task = task
        self.traffic = Traffic(task.npcs, source.control_period, self.limits, self.car)
        self.world = self._world_for(scene.size, boxes, len(self.traffic))
        for state, what in ((task.start, "start"), (task.goal, "goal")):
            self._check_pose(state, what)
        self.world.place_npcs(self.traffic.centers_at_step(0))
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

    def _check_pose(self, state: np.ndarray, what: str) -> None:
        """A start or goal must keep the whole car inside the map and off every static box."""
        corners = kinematics.footprint(state, self.car)
        w, h = self.scene_size
        if corners.min() < 0 or np.any(corners[:, 0] > w) or np.any(corners[:, 1] > h):
            raise ConfigError(f"the {what} {np.round(state[:3], 3).tolist()} puts the car outside the map [0, {w}] x [0, {h}]")
        if not self._is_free(self.world, state, npcs=False):
            raise ConfigError(f"the {what} {np.round(state[:3], 3).tolist()} puts the car inside an obstacle")

    # ----------------------------------------------------------------- the loop
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        gym.Env.reset(self, seed=seed)
        if options and "config" in options:
            self.configure(options["config"])
        self.define_spaces()
        self.done = False
        self._reset()
        obs = self._observe()
        info = {"is_success": False, "is_collision": False, "distance": self._distance,
                "time": 0.0, **{t: 0.0 for t in REWARD_TERMS}}
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (2,):
            raise ValueError(f"action must have shape (2,) = (a, omega) in [-1, 1], got shape {action.shape}")
        a, omega = action.tolist()
        if not (math.isfinite(a) and math.isfinite(omega)):
            raise ValueError(f"action must be finite, got {[a, omega]}")
        self.control = np.array([min(max(a, -1.0), 1.0) * self.limits.a_max,
                                 min(max(omega, -1.0), 1.0) * self.limits.omega_max])
        new_state, wanted = np.empty((1, 5)), np.empty((1, 2))
        dynamics.step_into(self.state[None], self.control[:1], self.control[1:], self._params, new_state, wanted)
        self.state = new_state[0]
        v_wanted, gamma_wanted = wanted[0].tolist()
        self.steps += 1
        self.time = self.steps * self.limits.dt
        self.trajectory.append(self.state.copy())
        if len(self.traffic):
            self.world.place_npcs(self.traffic.centers_at_step(self.steps))
        self.world.place_robot(self._center())
        collided = self.world.robot_collides()
        last_distance, self._distance = self._distance, self._goal_distance()
        success = not collided and self._goal_reached()
        v = float(self.state[3])
        terms = {
            "r_goal": float(success),
            "r_col": -float(collided),
            "r_field": last_distance - self._distance,
            "r_t": -1.0,
            "r_backward": -float(v < 0),
            "r_vmax": -float(v_wanted > self.limits.v_max or v_wanted < self.limits.v_min < 0),
            "r_gammamax": -float(abs(gamma_wanted) > self.limits.gamma_max),
        }
        reward = float(sum(w * terms[t] for w, t in zip(self.config["reward_weights"], REWARD_TERMS)))
        terminated = success or collided
        truncated = not terminated and self.steps >= int(self.config["max_steps"])
        self.done = terminated or truncated
        info = {"is_success": success, "is_collision": collided, "distance": self._distance,
                "time": self.time, **terms}
        obs = self._observe()
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def _goal_distance(self) -> float:
        return float(math.hypot(self.goal[0] - self.state[0], self.goal[1] - self.state[1]))

    def _goal_reached(self) -> bool:
        tol = self.config["goal_tolerance"]
        heading_error = abs(_wrap(self.goal[2] - self.state[2]))
        ok = self._distance <= tol["distance"] and heading_error <= tol["heading"]
        if tol["speed"] is not None:
            ok = ok and abs(self.goal[3] - self.state[3]) <= tol["speed"]
        return bool(ok)

    def _center(self) -> tuple[float, float, float]:
        """The body centre (x, y, theta) of the robot, where its shape and its lidar sit."""
        x, y, theta = self.state[:3].tolist()
        d = self.car.center_offset
        return x + d * math.cos(theta), y + d * math.sin(theta), theta

    def lidar_angles(self) -> np.ndarray:
        """World-frame angles of the beams: evenly over 360 degrees, the first straight ahead."""
        return self.state[2] + self._beam_angles

    def lidar_ranges(self) -> np.ndarray:
        """Metres to the first obstacle along each beam, cast from the body centre."""
        return self.world.lidar(self._center()[:2], self.lidar_angles(), float(self.config["lidar"]["range"]))

    def _observe(self) -> np.ndarray:
        (x, y, theta, v, gamma), (gx, gy, gtheta, gv, ggamma) = self.state.tolist(), self.goal.tolist()
        a, omega = self.control.tolist()
        lim = self.limits
        c, s = math.cos(theta), math.sin(theta)
        dx, dy = gx - x, gy - y
        features = [
            (c * dx + s * dy) / POSITION_SCALE,
            (-s * dx + c * dy) / POSITION_SCALE,
            _wrap(gtheta - theta) / math.pi,
            (gv - v) / lim.v_max,
            (ggamma - gamma) / lim.gamma_max,
            _wrap(theta - self.start_heading) / math.pi,
            v / lim.v_max,
            gamma / lim.gamma_max,
            a / lim.a_max,
            omega / lim.omega_max,
        ]
        nb, lidar = len(self._beam_angles), self.config["lidar"]
        ranges = self.lidar_ranges()
        obs = np.empty(nb + len(features) + (nb if lidar["deltas"] else 0), dtype=np.float32)
        obs[:nb] = ranges / float(lidar["range"])
        obs[nb:nb + len(features)] = features
        if lidar["deltas"]:
            last = ranges if self.steps == 0 else self._last_ranges
            obs[nb + len(features):] = (ranges - last) / DELTA_SCALE
            self._last_ranges = ranges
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
