"""The env configuration (highway-env style: defaults merged with the user's), the car
model it describes, and the spaces it implies. Shared by the pymunk env and its batched twin.
"""

from __future__ import annotations

import copy
import math

import gymnasium as gym
import numpy as np

from polamp_env.core import DELTA_SCALE, POSITION_SCALE, REWARD_TERMS, ObsSpec
from polamp_env.tasks import ConfigError
from scenarios.kinematics import CarShape, VehicleLimits

FEATURES = ("dx", "dy", "dtheta", "dv", "dgamma", "theta", "v", "gamma", "a", "omega")
CAR_FEATURES = ("presence", "x", "y", "vx", "vy", "cos_h", "sin_h")  # per nearby car (nearest_cars)
OFFSET_BOUND = 50.0  # the space's bound on a scaled goal offset: 1 km, beyond any map here


def merge(base: dict, update: dict, path: str = "") -> dict:
    """``base`` updated by ``update`` recursively; unknown keys are an error, not ignored."""
    for key, value in update.items():
        if key not in base:
            known = ", ".join(sorted(base))
            raise ConfigError(f"unknown config key {path + key!r}; known keys: {known}")
        if isinstance(base[key], dict) and isinstance(value, dict):
            merge(base[key], value, path + key + ".")
        else:
            base[key] = value
    return base


def default_config() -> dict:
    """Every key the env takes, with the paper's values; user config is merged into a copy."""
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
        # deltas: also observe each beam's change since the last step, so a single observation
        # shows which way the cars around are moving (the authors stacked 4 frames instead)
        # predict: seconds ahead at which the beams are cast again against the NPCs' known poses
        # (the robot where it is now), so one observation shows where the moving cars will be
        "lidar": {"beams": 39, "range": 20.0, "deltas": False, "predict": []},
        # the K nearest NPC cars within lidar range, each as CAR_FEATURES in the robot's frame
        "nearest_cars": 0,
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


def resolve(base: dict, update: dict | None) -> dict:
    """``update`` merged into a copy of ``base``, checked."""
    merged = merge(copy.deepcopy(base), copy.deepcopy(dict(update or {})))
    check_config(merged)
    return merged


def check_config(c: dict) -> None:
    """Raise a ConfigError naming the first unusable value."""
    for key in ("length", "width", "wheelbase"):
        if not c["vehicle"][key] > 0:
            raise ConfigError(f"vehicle.{key} must be positive, got {c['vehicle'][key]!r}")
    for key, value in c["limits"].items():
        if not value > 0:
            raise ConfigError(f"limits.{key} must be positive, got {value!r}")
    if not c["lidar"]["range"] > 0 or int(c["lidar"]["beams"]) < 1:
        raise ConfigError(f"lidar needs range > 0 and beams >= 1, got {c['lidar']}")
    if not isinstance(c["lidar"]["deltas"], bool):
        raise ConfigError(f"lidar.deltas must be true or false, got {c['lidar']['deltas']!r}")
    predict = c["lidar"]["predict"]
    if not isinstance(predict, (list, tuple)) or not all(
            isinstance(t, (int, float)) and not isinstance(t, bool) and math.isfinite(t) and t > 0 for t in predict):
        raise ConfigError(f"lidar.predict must be a list of positive seconds, got {predict!r}")
    k = c["nearest_cars"]
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
        raise ConfigError(f"nearest_cars must be an integer >= 0, got {k!r}")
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


def vehicle_model(c: dict) -> tuple[CarShape, VehicleLimits]:
    """The car and its limits as the config describes them."""
    v_min = -c["reverse_speed"] if c["reverse"] else 0.0
    return CarShape(**c["vehicle"]), VehicleLimits(v_min=v_min, **c["limits"])


def beam_offsets(c: dict) -> np.ndarray:
    """Beam angles relative to the heading: evenly over 360 degrees, the first straight ahead."""
    n = int(c["lidar"]["beams"])
    return 2.0 * np.pi * np.arange(n) / n


def observation_spec(c: dict) -> ObsSpec:
    """The observation layout the kernels fill (``polamp_env.core.observe``)."""
    dt = float(c["limits"]["dt"])
    predict = np.array([max(int(round(t / dt)), 1) for t in c["lidar"]["predict"]], dtype=np.int64)
    return ObsSpec(beam_offsets(c), float(c["lidar"]["range"]), bool(c["lidar"]["deltas"]), predict,
                   int(c["nearest_cars"]))


def spaces(c: dict) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    """Observation space (ranges, FEATURES, then the optional channels in the order of
    ``core.ObsSpec``; all scaled) and action space ([-1, 1]^2)."""
    n_beams = int(c["lidar"]["beams"])
    _, limits = vehicle_model(c)
    v_low = limits.v_min / limits.v_max
    low = np.concatenate([np.zeros(n_beams), [-OFFSET_BOUND, -OFFSET_BOUND, -1, -2, -2, -1, v_low, -1, -1, -1]])
    high = np.concatenate([np.ones(n_beams), [OFFSET_BOUND, OFFSET_BOUND, 1, 2, 2, 1, 1, 1, 1, 1]])
    if c["lidar"]["deltas"]:  # after the features, so their indices stay those of the plain layout
        bound = float(c["lidar"]["range"]) / DELTA_SCALE
        low, high = np.concatenate([low, np.full(n_beams, -bound)]), np.concatenate([high, np.full(n_beams, bound)])
    n_ahead = len(c["lidar"]["predict"])
    low, high = np.concatenate([low, np.zeros(n_beams * n_ahead)]), np.concatenate([high, np.ones(n_beams * n_ahead)])
    if int(c["nearest_cars"]):
        # presence, x, y (within range / POSITION_SCALE), relative vx, vy (/ v_max), cos, sin
        reach = float(c["lidar"]["range"]) / POSITION_SCALE
        car_low, car_high = [0, -reach, -reach, -3, -3, -1, -1], [1, reach, reach, 3, 3, 1, 1]
        low = np.concatenate([low, np.tile(car_low, int(c["nearest_cars"]))])
        high = np.concatenate([high, np.tile(car_high, int(c["nearest_cars"]))])
    observation = gym.spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
    return observation, gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
