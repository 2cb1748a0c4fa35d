"""``polamp-parking-v0``: the paper's learning problem as a highway-env scenario.

A car-like robot (paper eq. 1) must reach a goal state among static boxes and NPC cars
that follow control scripts. It subclasses highway-env's ``AbstractEnv`` for its
configuration and lifecycle conventions (``default_config()`` merged with the user's,
``reset(options={"config": ...})``, ``info["is_success"]``) and replaces what is slow or
does not fit (road, observation types, ``_simulate``, the viewer) with our car, our pymunk
world and an offscreen pygame renderer.
"""

from __future__ import annotations

import copy
import math
import gymnasium as gym
import numpy as np
from highway_env.envs.common.abstract import AbstractEnv

from polamp_env import dynamics
from polamp_env.tasks import ConfigError, TaskSource
from polamp_env.traffic import Traffic
from polamp_env.world import World
from scenarios import kinematics
from scenarios.kinematics import CarShape, VehicleLimits

REWARD_TERMS = ("r_goal", "r_col", "r_field", "r_t", "r_backward", "r_vmax", "r_gammamax")
FEATURES = ("dx", "dy", "dtheta", "dv", "dgamma", "theta", "v", "gamma", "a", "omega")
POSITION_SCALE = 20.0  # m: goal offsets are divided by this to be O(1)
OFFSET_BOUND = 50.0  # the space's bound on a scaled goal offset: 1 km, beyond any map here


def _wrap(angle: float) -> float:
    """A scalar angle wrapped into [-pi, pi) (the same rule as kinematics.wrap_angle)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _merge(base: dict, update: dict, path: str = "") -> dict:
    """``base`` updated by ``update`` recursively; unknown keys are an error, not ignored."""
    for key, value in update.items():
        if key not in base:
            known = ", ".join(sorted(base))
            raise ConfigError(f"unknown config key {path + key!r}; known keys: {known}")
        if isinstance(base[key], dict) and isinstance(value, dict):
            _merge(base[key], value, path + key + ".")
        else:
            base[key] = value
    return base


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
        return {
            # the scene: a shipped scene name, a Scene, or None for the built-in task sampler
            "scene": None,             # or a list of them: tasks are drawn from all
            "task_index": None,        # a task of the scene(s); None draws one at every reset
            "map_size": [40.0, 40.0],  # m, used when scene is None
            "obstacles": [],           # extra static boxes: [x, y, theta, length, width]
            "start": None,             # explicit task: rear-axle states (x, y, theta, v, gamma)
            "goal": None,
            "npcs": [],                # extra NPCs: {"state": [5 numbers], "controls": [[a, omega], ...]}
            "npc_count": 0,            # random NPC cars with generated scripts, added at every reset
            "control_period": 10,      # NPC script rows last this many steps
            "border": True,            # the map's edge is a wall
            # the car (the authors' values) and its limits (paper)
            "vehicle": {"length": 3.8, "width": 2.0, "wheelbase": 2.5, "rear_overhang": 0.65},
            "limits": {"a_max": 5.0, "omega_max": math.pi / 12, "v_max": 4.0,
                       "gamma_max": math.pi / 6, "dt": 0.1},
            "reverse": False,          # allow v < 0 (then r_backward matters)
            "reverse_speed": 2.0,      # m/s, the largest speed backwards when reverse is on
            "lidar": {"beams": 39, "range": 20.0},
            "reward_weights": [20.0, 8.0, 1.0, 0.1, 0.3, 0.5, 0.5],
            "goal_tolerance": {"distance": 0.3, "heading": math.pi / 18, "speed": None},
            "max_steps": 300,          # truncation
            # rendering, named as in highway-env
            "screen_width": 640,
            "screen_height": 640,
            "scaling": None,           # px per m; None fits the map to the screen
            "show_lidar": True,
            "show_trajectories": True,
        }

    def __init__(self, config: dict | None = None, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        super().__init__(config, render_mode)

    # ----------------------------------------------------------------- configuration
    def configure(self, config: dict | None) -> None:
        """Merge ``config`` into the current configuration, checking every value."""
        if not config:
            return
        merged = _merge(copy.deepcopy(self.config), copy.deepcopy(dict(config)))
        self._check_config(merged)
        self.config = merged

    @staticmethod
    def _check_config(c: dict) -> None:
        for key in ("length", "width", "wheelbase"):
            if not c["vehicle"][key] > 0:
                raise ConfigError(f"vehicle.{key} must be positive, got {c['vehicle'][key]!r}")
        for key, value in c["limits"].items():
            if not value > 0:
                raise ConfigError(f"limits.{key} must be positive, got {value!r}")
        if not c["lidar"]["range"] > 0 or int(c["lidar"]["beams"]) < 1:
            raise ConfigError(f"lidar needs range > 0 and beams >= 1, got {c['lidar']}")
        if len(c["reward_weights"]) != len(REWARD_TERMS):
            raise ConfigError(f"reward_weights needs {len(REWARD_TERMS)} numbers {REWARD_TERMS}")
        if c["scene"] is None or (isinstance(c["scene"], list) and None in c["scene"]):
            size = np.asarray(c["map_size"], dtype=float)
            if size.shape != (2,) or not np.all(size > 0):
                raise ConfigError(f"map_size must be two positive numbers, got {c['map_size']!r}")
        for key in ("max_steps", "control_period"):
            if int(c[key]) < 1:
                raise ConfigError(f"{key} must be >= 1, got {c[key]!r}")
        if int(c["npc_count"]) < 0:
            raise ConfigError(f"npc_count must be >= 0, got {c['npc_count']!r}")
        tol = c["goal_tolerance"]
        if not (tol["distance"] > 0 and tol["heading"] > 0) or (tol["speed"] is not None and not tol["speed"] >= 0):
            raise ConfigError(f"goal_tolerance values must be positive, got {tol}")
        if c["reverse"] and not c["reverse_speed"] > 0:
            raise ConfigError(f"reverse_speed must be positive, got {c['reverse_speed']!r}")
        if (c["start"] is None) != (c["goal"] is None):
            raise ConfigError("give both start and goal, or neither")

    def define_spaces(self) -> None:
        """The car, its limits, and the spaces; the spaces are rebuilt only when they change."""
        c = self.config
        self.car = CarShape(**c["vehicle"])
        v_min = -c["reverse_speed"] if c["reverse"] else 0.0
        self.limits = VehicleLimits(v_min=v_min, **c["limits"])
        self._params = dynamics.params(self.limits, self.car)
        beam_angles = 2.0 * np.pi * np.arange(int(c["lidar"]["beams"])) / int(c["lidar"]["beams"])
        self._beam_angles = beam_angles
        n_beams = int(c["lidar"]["beams"])
        key = (n_beams, v_min / self.limits.v_max)
        if getattr(self, "_spaces_key", None) == key:
            return
        self._spaces_key = key
        low = np.concatenate([np.zeros(n_beams), [-OFFSET_BOUND, -OFFSET_BOUND, -1, -2, -2, -1, v_min / self.limits.v_max, -1, -1, -1]])
        high = np.concatenate([np.ones(n_beams), [OFFSET_BOUND, OFFSET_BOUND, 1, 2, 2, 1, 1, 1, 1, 1]])
        self.observation_space = gym.spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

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

        def free(scene: int, state: np.ndarray) -> bool:  # for sampled tasks: clear of everything at t = 0
            world = self._world_for(source.scenes[scene].size, source.boxes[scene], extra)
            if extra:
                world.place_npcs(Traffic(source.extra_npcs, 1, self.limits, self.car).centers_at_step(0))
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
        obs = np.empty(len(self._beam_angles) + len(features), dtype=np.float32)
        obs[:len(self._beam_angles)] = self.lidar_ranges() / float(self.config["lidar"]["range"])
        obs[len(self._beam_angles):] = features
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
