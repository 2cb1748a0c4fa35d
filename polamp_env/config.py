"""The env configuration (highway-env style: defaults merged with the user's), the car
model it describes, and the spaces it implies. Shared by the pymunk env and its batched twin.
"""

from __future__ import annotations

import copy
import math
import numbers

import gymnasium as gym
import numpy as np

from polamp_env.core import DELTA_SCALE, POSITION_SCALE, REWARD_TERMS, ObsSpec, Shaping
from polamp_env.reeds_shepp import PROGRESS, shaping
from polamp_env.tasks import ConfigError, number_array, task_state
from scenarios.kinematics import CarShape, VehicleLimits
from scenarios.tolerance import TRAIN_TOLERANCE

FEATURES = ("dx", "dy", "dtheta", "dv", "dgamma", "theta", "v", "gamma", "a", "omega")
CAR_FEATURES = ("presence", "x", "y", "vx", "vy", "cos_h", "sin_h")  # per nearby car (nearest_cars)
OFFSET_BOUND = 50.0  # the space's bound on a scaled goal offset: 1 km, beyond any map here
# the sections that shape what a steering policy observes and how its car moves; a checkpoint
# carries its overrides of them (agents.policy), so a planner builds the env it was trained in
POLICY_KEYS = ("vehicle", "limits", "reverse", "reverse_speed", "lidar", "nearest_cars")


def merge(base: dict, update: dict, path: str = "") -> dict:
    """``base`` updated by ``update`` recursively; unknown keys are an error, not ignored, and so
    is a plain value where a section (``limits``, ``lidar``, ...) belongs."""
    for key, value in update.items():
        if key not in base:
            known = ", ".join(sorted(base))
            raise ConfigError(f"unknown config key {path + key!r}; known keys: {known}")
        if isinstance(base[key], dict):
            if not isinstance(value, dict):
                known = ", ".join(sorted(base[key]))
                raise ConfigError(f"{path + key} must be a dict with keys {known}, got {value!r}")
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
        # r_field's distance: "euclidean" (the paper's), or "reeds_shepp", the path length of a car
        # that may reverse (the shaping for reverse training: polamp_env.reeds_shepp)
        "progress": "euclidean",
        "goal_tolerance": TRAIN_TOLERANCE.config(),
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
    if update is not None and not isinstance(update, dict):
        raise ConfigError(f"the config must be a dict, got {type(update).__name__}")
    merged = merge(copy.deepcopy(base), copy.deepcopy(dict(update or {})))
    check_config(merged)
    return merged


def policy_config(overrides: dict) -> dict:
    """The part of the config overrides ``overrides`` that a policy depends on (POLICY_KEYS),
    checked: what a checkpoint records of the env it was trained in."""
    resolve(default_config(), overrides)
    return {key: copy.deepcopy(value) for key, value in overrides.items() if key in POLICY_KEYS}


def check_config(c: dict) -> None:
    """Raise a ConfigError naming the first unusable value: a wrong type (a string, a float
    count, a non-bool flag) or a value the simulation cannot run with (NaN, inf, out of range)
    would otherwise crash later or, worse, run silently wrong."""
    for key in ("length", "width", "wheelbase"):
        _positive(f"vehicle.{key}", c["vehicle"][key])
    overhang = c["vehicle"]["rear_overhang"]
    if not (_is_number(overhang) and 0 <= overhang < c["vehicle"]["length"]):
        raise ConfigError(f"vehicle.rear_overhang must be a number in [0, vehicle.length), got {overhang!r}")
    for key, value in c["limits"].items():
        _positive(f"limits.{key}", value)
    if not c["limits"]["gamma_max"] < math.pi / 2:
        raise ConfigError(f"limits.gamma_max must be below pi/2, got {c['limits']['gamma_max']!r}")
    _integer("lidar.beams", c["lidar"]["beams"], 1)
    _positive("lidar.range", c["lidar"]["range"])
    for key in ("border", "reverse", "show_lidar", "show_trajectories"):
        _flag(key, c[key])
    _flag("lidar.deltas", c["lidar"]["deltas"])
    predict = c["lidar"]["predict"]
    if not isinstance(predict, (list, tuple)) or not all(
            isinstance(t, (int, float)) and not isinstance(t, bool) and math.isfinite(t) and t > 0 for t in predict):
        raise ConfigError(f"lidar.predict must be a list of positive seconds, got {predict!r}")
    k = c["nearest_cars"]
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
        raise ConfigError(f"nearest_cars must be an integer >= 0, got {k!r}")
    weights = number_array(c["reward_weights"])
    if weights is None or weights.shape != (len(REWARD_TERMS),):
        raise ConfigError(f"reward_weights must be {len(REWARD_TERMS)} numbers, one per term {REWARD_TERMS}, "
                          f"got {c['reward_weights']!r}")
    for i, w in enumerate(weights):
        if not math.isfinite(w):
            raise ConfigError(f"reward_weights[{i}] must be a finite number ({REWARD_TERMS[i]}), got {float(w)}")
    if c["scene"] is None or (isinstance(c["scene"], list) and None in c["scene"]):
        size = number_array(c["map_size"])
        if size is None or size.shape != (2,) or not np.all(np.isfinite(size) & (size > 0)):
            raise ConfigError(f"map_size must be two positive numbers, got {c['map_size']!r}")
    for key in ("max_steps", "control_period", "screen_width", "screen_height"):
        _integer(key, c[key], 1)
    _integer("npc_count", c["npc_count"], 0)
    if c["task_index"] is not None and not _is_integer(c["task_index"]):
        raise ConfigError(f"task_index must be an integer or None, got {c['task_index']!r}")
    if c["scaling"] is not None and not (_is_number(c["scaling"]) and 0 < c["scaling"] < math.inf):
        raise ConfigError(f"scaling must be None or a finite positive number, got {c['scaling']!r}")
    tol = c["goal_tolerance"]
    for key in ("distance", "heading"):
        if not (_is_number(tol[key]) and tol[key] > 0):
            raise ConfigError(f"goal_tolerance.{key} must be a positive number, got {tol[key]!r}")
    if tol["speed"] is not None and not (_is_number(tol["speed"]) and tol["speed"] >= 0):
        raise ConfigError(f"goal_tolerance.speed must be None or a number >= 0, got {tol['speed']!r}")
    _positive("reverse_speed", c["reverse_speed"])
    if c["progress"] not in PROGRESS:
        raise ConfigError(f"progress must be one of {', '.join(map(repr, PROGRESS))}, got {c['progress']!r}")
    _check_obstacles(c["obstacles"])
    _check_npcs(c["npcs"])
    if (c["start"] is None) != (c["goal"] is None):
        raise ConfigError("give both start and goal, or neither")
    if c["start"] is not None:
        _, limits = vehicle_model(c)
        for key in ("start", "goal"):
            _check_state(key, c[key], limits)


def _is_number(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_integer(value: object) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _positive(key: str, value: object) -> None:
    if not (_is_number(value) and 0 < value < math.inf):
        raise ConfigError(f"{key} must be a finite positive number, got {value!r}")


def _integer(key: str, value: object, minimum: int) -> None:
    if not _is_integer(value):
        raise ConfigError(f"{key} must be an integer, got {value!r}")
    if value < minimum:
        raise ConfigError(f"{key} must be >= {minimum}, got {value!r}")


def _flag(key: str, value: object) -> None:
    if not isinstance(value, bool):
        raise ConfigError(f"{key} must be true or false, got {value!r}")


def _check_obstacles(obstacles: object) -> None:
    wanted = "a list of [x, y, theta, length, width] rows"
    if not isinstance(obstacles, (list, tuple, np.ndarray)):
        raise ConfigError(f"obstacles must be {wanted}, got {obstacles!r}")
    for i, row in enumerate(obstacles):
        box = number_array(row)
        if box is None or box.shape != (5,) or not np.all(np.isfinite(box)):
            raise ConfigError(f"obstacles[{i}] must be 5 finite numbers [x, y, theta, length, width], got {row!r}")
        if not (box[3] > 0 and box[4] > 0):
            raise ConfigError(f"obstacles[{i}] needs a positive length and width, got {box[3]:g}, {box[4]:g}")


def _check_npcs(npcs: object) -> None:
    if not isinstance(npcs, (list, tuple)):
        raise ConfigError(f"npcs must be a list of {{'state': [...], 'controls': [[a, omega], ...]}}, got {npcs!r}")
    for i, npc in enumerate(npcs):
        if not isinstance(npc, dict) or set(npc) != {"state", "controls"}:
            got = ", ".join(sorted(map(str, npc))) if isinstance(npc, dict) else repr(npc)
            raise ConfigError(f"npcs[{i}] needs the keys controls, state; got {got}")
        state = number_array(npc["state"])
        if state is None or state.shape != (5,) or not np.all(np.isfinite(state)):
            raise ConfigError(f"npcs[{i}].state must be 5 finite numbers (x, y, theta, v, gamma), got {npc['state']!r}")
        wanted = "an (n, 2) array of finite numbers (a, omega)"
        controls = number_array(npc["controls"])
        if controls is not None and controls.size and (controls.ndim != 2 or controls.shape[1] != 2):
            raise ConfigError(f"npcs[{i}].controls must be {wanted}, got shape {controls.shape}")
        if controls is None or not np.all(np.isfinite(controls)):
            raise ConfigError(f"npcs[{i}].controls must be {wanted}, got {npc['controls']!r}")


def _check_state(key: str, value: object, limits: VehicleLimits) -> None:
    """An explicit start or goal must be a state the car can be in: outside the limits the
    first observation leaves the observation space."""
    _, _, _, v, gamma = task_state(value, key)
    if not limits.v_min <= v <= limits.v_max:
        hint = " (set reverse: true for negative speeds)" if v < 0 and limits.v_min == 0 else ""
        raise ConfigError(f"{key} v {v:g} is outside [v_min, v_max] = [{limits.v_min:g}, {limits.v_max:g}]{hint}")
    if not abs(gamma) <= limits.gamma_max:
        raise ConfigError(f"{key} gamma {gamma:g} is beyond gamma_max = {limits.gamma_max:.4g} (limits.gamma_max)")


def vehicle_model(c: dict) -> tuple[CarShape, VehicleLimits]:
    """The car and its limits as the config describes them."""
    v_min = -c["reverse_speed"] if c["reverse"] else 0.0
    return CarShape(**c["vehicle"]), VehicleLimits(v_min=v_min, **c["limits"])


def progress_shaping(c: dict) -> Shaping:
    """How r_field measures the distance to the goal (``progress``), for the kernels."""
    return shaping(c["progress"], float(c["vehicle"]["wheelbase"]), float(c["limits"]["gamma_max"]))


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
