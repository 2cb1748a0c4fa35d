"""The curriculum's stages as data: ``STAGES`` declares each stage (what it trains on, what it is
validated on, the success that ends it, its env); the task-set generators draw the sets that are
not shipped scene files (empty maps, corridors, small stall lots), seeded and cached, since a
batched env resets hundreds of times a second; ``stage_env`` and ``validate`` run a stage."""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from agents.evaluate import Evaluation, evaluate, sb3_policy
from agents.settings import Schedule
from polamp_env.batched import BatchedParkingEnv
from polamp_env.config import POLICY_KEYS
from polamp_env.sb3 import PolampVecEnv
from scenarios.generators import sample_empty_task
from scenarios.geometry import corners_of
from scenarios.kinematics import wrap_angle
from scenarios.scene import Box, Scene, Task

N_FRAGMENTS = 12


@dataclass(frozen=True)
class Stage:
    name: str
    train: list            # the env config's "scene": scene names or Scenes
    validation: list       # scene names or Scenes
    target: float          # validation success at the paper's tolerance that ends the stage
    env: dict = field(default_factory=dict)  # env config of the stage (training and validation)
    # further task sets validated (at the current tolerance) and recorded at every validation,
    # without a say in the schedule: name -> scene names
    report: dict = field(default_factory=dict)


@functools.lru_cache(maxsize=4)
def empty_tasks(name: str, n: int, seed: int, max_bearing: float = math.pi / 4) -> Scene:
    """``n`` empty-stage tasks from the paper's sampler, seeded: drawn once per process, since
    the sampler costs about 2 ms a task and a batched env resets hundreds of times a second."""
    rng = np.random.default_rng(seed)
    return Scene(name, (40.0, 40.0), tasks=tuple(sample_empty_task(rng, max_bearing=max_bearing) for _ in range(n)))


# the reverse stages: reverse gear, and r_field the decrease of the Reeds-Shepp path length (Euclidean
# progress stalls on goals behind); goals all around the start, headings within 90 degrees of the
# start's (a stall beside the aisle), near ones first and then near and far
REVERSE_ENV = {"border": False, "reverse": True, "progress": "reeds_shepp"}
REVERSE_NEAR, REVERSE_FAR = (3.0, 12.0), (3.0, 30.0)
REVERSE_HEADING = math.pi / 2


@functools.lru_cache(maxsize=8)
def reverse_tasks(name: str, n: int, seed: int, distance: tuple[float, float]) -> Scene:
    """``n`` seeded empty-map tasks for the reverse stages: goals at ``distance`` (m) all around
    the start (any bearing), the goal's heading within REVERSE_HEADING of the start's."""
    rng = np.random.default_rng(seed)
    tasks = tuple(sample_empty_task(rng, min_distance=distance[0], max_distance=distance[1],
                                    max_heading_difference=REVERSE_HEADING, max_bearing=math.pi) for _ in range(n))
    return Scene(name, (40.0, 40.0), tasks=tasks)


def goal_bearing(task) -> float:
    """The goal's bearing from the start, relative to the start's heading, in [-pi, pi)."""
    dx, dy = task.goal[0] - task.start[0], task.goal[1] - task.start[1]
    return float(wrap_angle(math.atan2(dy, dx) - task.start[2]))


def by_bearing(scene: Scene, name: str, low: float, high: float) -> Scene:
    """The tasks of ``scene`` whose goal bearing is in [low, high] radians either side (``goal_bearing``),
    on the same map (its boxes and polygons)."""
    tasks = tuple(t for t in scene.tasks if low <= abs(goal_bearing(t)) <= high)
    return dataclasses.replace(scene, name=name, tasks=tasks)



# the corridor stage: corridors narrower than the car is long, so that a goal behind is reached only
# by backing up (in open maps a forward loop reaches it, which the reward prefers)
CORRIDOR_WIDTH, CORRIDOR_PITCH, N_CORRIDORS = 3.6, 6.0, 6
CORRIDOR_MAP = (40.0, CORRIDOR_PITCH * N_CORRIDORS)


@functools.lru_cache(maxsize=4)
def corridor_tasks(name: str, n: int, seed: int, distance: tuple[float, float] = (3.0, 12.0)) -> Scene:
    """``n`` seeded tasks in ``N_CORRIDORS`` parallel corridors along x: start and goal in one
    corridor at rest, headed along it (either way, within 0.1 rad) and near its centre line, the goal
    ``distance`` m ahead or behind (half each)."""
    rng = np.random.default_rng(seed)
    (length, height), wall = CORRIDOR_MAP, CORRIDOR_PITCH - CORRIDOR_WIDTH
    # walls between the corridors, and half as thick ones along the map's bottom and top edges
    inner = [Box(length / 2, k * CORRIDOR_PITCH, 0.0, length, wall) for k in range(1, N_CORRIDORS)]
    bottom, top = (Box(length / 2, y, 0.0, length, wall / 2) for y in (wall / 4, height - wall / 4))
    boxes = (bottom, *inner, top)
    tasks = []
    while len(tasks) < n:
        centre = (int(rng.integers(N_CORRIDORS)) + 0.5) * CORRIDOR_PITCH
        heading = math.pi * int(rng.integers(2))
        along = rng.uniform(*distance) * (1 if rng.random() < 0.5 else -1) * math.cos(heading)
        x0 = rng.uniform(8.0, CORRIDOR_MAP[0] - 8.0)
        if not 7.0 <= x0 + along <= CORRIDOR_MAP[0] - 7.0:
            continue
        start = [x0, centre + rng.uniform(-0.3, 0.3), wrap_angle(heading + rng.uniform(-0.1, 0.1)), 0.0, 0.0]
        goal = [x0 + along, centre + rng.uniform(-0.3, 0.3), wrap_angle(heading + rng.uniform(-0.1, 0.1)), 0.0, 0.0]
        tasks.append(Task(start, goal))
    return Scene(name, CORRIDOR_MAP, boxes, tuple(tasks))


# the parking-lot stages: small lots of ``scenarios.lots.stall_lot``'s kind with its four task kinds,
# reverse gear allowed; the shipped evaluation lot (lot-stalls) is never trained on
LOT_ENV = {"reverse": True, "progress": "reeds_shepp"}
LOT_TASKS_PER_KIND = 2


@functools.lru_cache(maxsize=4)
def lot_scenes(name: str, n_lots: int, seed: int) -> tuple[Scene, ...]:
    """``n_lots`` seeded small stall lots, ``LOT_TASKS_PER_KIND`` tasks of each kind in each."""
    from scenarios.lots import KINDS, stall_lot

    rng = np.random.default_rng(seed)
    return tuple(stall_lot(rng, rows=int(rng.choice([2, 4])), stalls_per_row=int(rng.integers(8, 13)),
                           aisle=float(rng.uniform(6.0, 7.0)), lane=float(rng.uniform(6.0, 7.0)),
                           occupancy=float(rng.uniform(0.3, 0.8)), tasks={k: LOT_TASKS_PER_KIND for k in KINDS},
                           name=f"{name}{k}")
                 for k in range(n_lots))


# the lot-arcs stage: what POLAMP-A* asks of its steer in a lot, the arcs of its motion primitives,
# forward and backward, from the lots' poses at rest and from one primitive further on, arriving
# still moving along it as the search's nodes do. The constants are AStarSettings' defaults (speed,
# horizon, n_steering; tests/test_lot_arcs.py keeps them equal)
ARC_SPEED, ARC_DURATION, ARC_STEERING = 2.0, 3.0, 7
ARC_VALIDATION_PER_LOT = 20
# the lot-stops stage: the same arcs from rest to rest, as the planners ask for them with node_speed
# (every node reached at most this fast, m/s, so that each is a place to change gear), and each arc
# also driven into a pose (a plan's last primitive, into a stall)
STOP_SPEED = 0.5
STOP_ENV = {**LOT_ENV, "goal_tolerance": {"speed": STOP_SPEED}}


@functools.lru_cache(maxsize=8)
def lot_arc_scenes(name: str, n_lots: int, seed: int, per_lot: int | None = None,
                   stop_speed: float | None = None) -> tuple[Scene, ...]:
    """The lots of ``lot_scenes(name, n_lots, seed)`` with the arcs' tasks instead of theirs
    (``scenarios.generators.arc_tasks``; ``per_lot`` of them drawn, seeded, where given). With
    ``stop_speed`` the further starts move at most that fast, and every arc out of a task pose is
    also a task driven the other way, into that pose."""
    from scenarios.generators import arc_tasks, free_arcs
    from scenarios.kinematics import CarShape, VehicleLimits, arc_controls, arc_ends

    rng = np.random.default_rng(seed)
    limits, wheelbase = VehicleLimits(), CarShape().wheelbase
    speeds, steering = (ARC_SPEED, -ARC_SPEED), np.linspace(-limits.gamma_max, limits.gamma_max, ARC_STEERING)
    arc_speed, arc_gamma = arc_controls(speeds, steering)
    scenes = []
    for lot in lot_scenes(name, n_lots, seed):
        poses = np.array([p for t in lot.tasks for p in (t.start, t.goal)])
        free = free_arcs(poses, speeds, steering, ARC_DURATION, lot.size, corners_of(lot.boxes))
        further = []
        for pose, free_here in zip(poses, free):
            if free_here.any():
                i = int(rng.choice(np.flatnonzero(free_here)))
                state = arc_ends(pose, speeds, steering, ARC_DURATION, wheelbase)[i]
                top = limits.v_max if arc_speed[i] > 0 else ARC_SPEED
                top = top if stop_speed is None else min(top, stop_speed)
                state[3], state[4] = np.sign(arc_speed[i]) * rng.uniform(0.0, top), arc_gamma[i]
                further.append(state)
        out = arc_tasks(lot, poses, speeds, steering, ARC_DURATION)
        # an arc's end driven back along it (the other gear, the same steering angle) ends at the arc's start
        into = [] if stop_speed is None else [dataclasses.replace(t, start=t.goal, goal=t.start) for t in out]
        tasks = out + into + arc_tasks(lot, further, speeds, steering, ARC_DURATION)
        if per_lot is not None:
            tasks = [tasks[i] for i in sorted(rng.choice(len(tasks), min(per_lot, len(tasks)), replace=False))]
        scenes.append(dataclasses.replace(lot, name=lot.name.replace(name, f"{name}-arcs"), tasks=tuple(tasks)))
    return tuple(scenes)


def reverse_stage(name: str, distance: tuple[float, float], n_tasks: int, target: float) -> Stage:
    """A reverse stage: train on ``n_tasks`` goals at ``distance``, validate on 500 more, and report
    the validation tasks with the goal behind (bearing beyond 135 degrees) and beside (45-135)."""
    validation = reverse_tasks(f"{name}-val", 500, 2027, distance)
    report = {"behind": [by_bearing(validation, f"{name}-val-behind", 3 * math.pi / 4, math.pi)],
              "beside": [by_bearing(validation, f"{name}-val-beside", math.pi / 4, 3 * math.pi / 4)]}
    return Stage(name, [reverse_tasks(f"{name}-train", n_tasks, 3, distance)], [validation], target,
                 dict(REVERSE_ENV), report=report)


def lot_stage(name: str, stop_speed: float | None) -> Stage:
    """A lot-arcs stage: the arcs of ``lot_arc_scenes`` (from rest to rest with ``stop_speed``),
    reporting the validation arcs whose goal lies behind the start."""
    validation = lot_arc_scenes("lots-val", 30, 2029, ARC_VALIDATION_PER_LOT, stop_speed)
    behind = [by_bearing(v, f"{v.name}-behind", math.pi / 2, math.pi) for v in validation]
    return Stage(name, list(lot_arc_scenes("lots-train", 300, 5, None, stop_speed)), list(validation), 0.90,
                 dict(LOT_ENV if stop_speed is None else STOP_ENV), report={"behind": behind})


def fragments(suffix: str) -> list[str]:
    """The 12 Map1 fragments' scene files of one kind, e.g. ``-dyn-val``."""
    return [f"fragment{k}{suffix}" for k in range(N_FRAGMENTS)]


# a traffic task set (0-10 cars besides the one-NPC car; dense: 5-30) is drawn this many times as
# often as one of one-NPC tasks: half of the traffic stage's episodes
TRAFFIC_WEIGHT = 10
# the "planner queries": what POLAMP-RRT and POLAMP-A* asked of RL-Steer, validated on windows of
# Map2 and Map3 (never trained on), trained on their twins from Map1 and the fragments
QUERY_VALIDATION = [f"map{m}-window{k}-queries-val" for m in (2, 3) for k in range(6)]
QUERY_TRAINING = ["map1-queries-train"] + fragments("-queries-train")


def moving_stage(name: str, traffic: list[str], queries: list[str], report: dict | None = None) -> Stage:
    """A moving-car stage: ``traffic`` and ``queries`` around the one-NPC training sets, validated on
    the one-NPC sets, reporting the traffic, planner-query and static sets (which it must not unlearn)."""
    reports = {"traffic": fragments("-traffic-val"), "queries": QUERY_VALIDATION, "static": fragments("-val"),
               **(report or {})}
    return Stage(name, traffic + fragments("-dyn-train") + queries, fragments("-dyn-val"), 0.85, report=reports)


def corridor_stage(n_tasks: int) -> Stage:
    """The corridor stage, reporting the validation tasks whose goal lies behind the start."""
    validation = corridor_tasks("reverse-corridor-val", 500, 2027)
    behind = by_bearing(validation, "reverse-corridor-val-behind", 3 * math.pi / 4, math.pi)
    return Stage("reverse-corridor", [corridor_tasks("reverse-corridor-train", n_tasks, 3)], [validation], 0.90,
                 {"reverse": True, "progress": "reeds_shepp"}, report={"behind": [behind]})


# name -> the stage, from (the empty and reverse stages' training set size, the empty stage's goal bearing)
STAGES: dict[str, Callable[[int, float], Stage]] = {
    # the paper's "empty environment", without walls either, so the car learns its turning circles anywhere
    "empty": lambda n, bearing: Stage("empty", [empty_tasks("empty-train", n, 1, bearing)],
                                      [empty_tasks("empty-val", 500, 2026, bearing)], 0.95, {"border": False}),
    "static": lambda n, bearing: Stage("static", fragments("-train"), fragments("-val"), 0.90),
    "dynamic": lambda n, bearing: moving_stage("dynamic", [], []),
    "traffic": lambda n, bearing: moving_stage("traffic", fragments("-traffic-train") * TRAFFIC_WEIGHT, []),
    # the query tasks are a quarter of the episodes beside the traffic stage's weighted draws
    "queries": lambda n, bearing: moving_stage("queries", fragments("-traffic-train") * TRAFFIC_WEIGHT,
                                               QUERY_TRAINING),
    "dense": lambda n, bearing: moving_stage("dense", fragments("-dense-train") * TRAFFIC_WEIGHT, QUERY_TRAINING,
                                             {"dense": fragments("-dense-val")}),
    "reverse-near": lambda n, bearing: reverse_stage("reverse-near", REVERSE_NEAR, n, 0.90),
    "reverse": lambda n, bearing: reverse_stage("reverse", REVERSE_FAR, n, 0.90),
    "reverse-corridor": lambda n, bearing: corridor_stage(n),
    "lots": lambda n, bearing: Stage("lots", list(lot_scenes("lots-train", 300, 5)),
                                     list(lot_scenes("lots-val", 30, 2029)), 0.90, dict(LOT_ENV)),
    "lot-arcs": lambda n, bearing: lot_stage("lot-arcs", None),
    "lot-stops": lambda n, bearing: lot_stage("lot-stops", STOP_SPEED),
}


def stage(name: str, n_empty_tasks: int = 20_000, goal_bearing: float = math.pi / 4) -> Stage:
    """The stage ``name`` of ``STAGES``."""
    if name not in STAGES:
        raise ValueError(f"unknown stage {name!r}: use {', '.join(STAGES)}")
    return STAGES[name](n_empty_tasks, goal_bearing)


def policy_env(names: list[str | Stage], settings: Schedule) -> dict:
    """The env options of the policy that the stages ``names`` (or Stages) train (``POLICY_KEYS`` of
    each stage's env with ``settings.extra``), which its checkpoints record. One run trains one car: a
    reverse stage after a forward one would change the observation's speed bound under the policy, so
    it must be a new run (``--init-from`` the forward run's checkpoint)."""
    envs = {}
    for named in names:
        current = stage(named, 1) if isinstance(named, str) else named
        env = {**current.env, **settings.extra}
        envs[current.name] = {k: v for k, v in env.items() if k in POLICY_KEYS}
    if len({json.dumps(e, sort_keys=True) for e in envs.values()}) > 1:
        listed = "; ".join(f"{name}: {env}" for name, env in envs.items())
        raise ValueError(f"the stages train different cars ({listed}): train them as separate runs, the second "
                         "with --init-from the first's checkpoint")
    return next(iter(envs.values()))


def stage_env(current: Stage, settings: Schedule, tolerance: tuple[float, float], seed: int):
    """The SB3 VecEnv a stage trains on."""
    config = {"scene": current.train, "max_steps": settings.max_steps, **current.env, **settings.extra}
    batched = BatchedParkingEnv(settings.n_envs, config)
    batched.set_goal_tolerance(*tolerance)
    venv = PolampVecEnv(batched)
    venv.seed(seed)
    venv = VecMonitor(venv, info_keywords=("is_success",))
    if settings.normalize_reward:  # the policy still sees raw observations, so it runs without this wrapper
        venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=settings.gamma)
    return venv


def with_tolerance(config: dict, tolerance) -> dict:
    """``config`` with its goal tolerance's distance and heading set to ``tolerance`` (m, rad); a
    speed tolerance it has (the lot-stops stage's) stays."""
    goal = {**config.get("goal_tolerance", {}), "distance": tolerance[0], "heading": tolerance[1]}
    return {**config, "goal_tolerance": goal}


def validate(model: BaseAlgorithm, current: Stage, settings: Schedule, tolerance) -> Evaluation:
    """Success of ``model`` on the stage's validation sets at ``tolerance`` (m, rad)."""
    config = with_tolerance({"max_steps": settings.max_steps, **current.env, **settings.extra}, tolerance)
    return evaluate(sb3_policy(model), current.validation, config, name=f"{current.name}-val")
