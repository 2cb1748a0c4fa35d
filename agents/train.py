"""Curriculum training of the steering policy with SB3 PPO (paper: "Curriculum policy learning").

The paper: B. Angulo, A. Panov and K. Yakovlev, "Policy Optimization to Learn Adaptive
Motion Primitives in Path Planning With Dynamic Obstacles", IEEE Robotics and Automation
Letters, 2023.

Three stages, each on the batched env: empty 40 x 40 m maps -> the 12 static fragments of
Map1 -> the same fragments with one adversarial NPC. Inside a stage the goal tolerance
tightens in steps (1.0 m / 20 deg -> 0.6 m / 15 deg -> 0.45 m / 12 deg -> the paper's 0.3 m / 10 deg), each
step taken at 80 % validation success (docs/design.md: this made the empty stage learnable in
minutes); a stage ends when validation success at the paper's tolerance reaches its
target, and the weights carry over to the next stage.

A run lives in one folder: ``latest.zip`` (model and optimiser), ``best-<stage>.zip`` (the
best validation success at the paper's tolerance so far), ``state.json`` (stage, tolerance,
history), TensorBoard logs under ``tb/``. Running the same command again continues from there.
SIGTERM or Ctrl-C saves the run where it is (``StopRequest``) and returns; the rerun finishes that
interval, so validations stay at the same steps.

The algorithm is a setting (``TrainSettings.algo``): PPO (POLAMP's) or SB3's DDPG (the paper's
RL-RRT baseline, trained on the same stages, task sets and tolerance schedule). A DDPG run also
keeps its replay buffer in ``replay.pkl`` beside ``latest.zip``, so a resume continues it.
``orientation=False`` trains for success on position only (the paper's "w/o theta" agents).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import DDPG, PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.utils import ConstantSchedule
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize
from tqdm.auto import tqdm

from agents.evaluate import Evaluation, evaluate, sb3_policy
from agents.imitation import BCRegulariser, load_demos
from agents.policy import load_policy, stamp_env_config
from polamp_env.batched import BatchedParkingEnv
from polamp_env.config import POLICY_KEYS
from polamp_env.sb3 import PolampVecEnv
from scenarios.generators import sample_empty_task
from scenarios.geometry import corners_of
from scenarios.kinematics import wrap_angle
from scenarios.scene import Box, Scene, Task

# 1.0 -> 0.6 -> 0.3 m collapsed a policy from 70 % to 4 % success at 0.3 m (a run of 2026-12-14):
# an intermediate step lets it learn to pass the goal closer before misses stop counting
TOLERANCES = ((1.0, math.radians(20)), (0.6, math.radians(15)), (0.45, math.radians(12)), (0.3, math.pi / 18))
GATE = 0.8
N_FRAGMENTS = 12
ALGOS = ("ppo", "ddpg")
REPLAY = "replay.pkl"  # a DDPG run's replay buffer, beside latest.zip
# what a state.json written before these settings existed means by them: a PPO run, with the heading
LEGACY_SETTINGS = {"algo": "ppo", "orientation": True}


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


# the reverse stages (issue 13): the car may reverse and r_field is the decrease of the Reeds-Shepp
# path length (Euclidean progress stalled at 9-21 % on goals all around after 3M steps); goals lie
# all around the start, headings within 90 degrees of the start's (a stall beside the aisle), near
# ones first (REVERSE_NEAR m) and then near and far (REVERSE_FAR m)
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


# the corridor stage: goals ahead and behind in corridors too narrow to turn in (3.6 m, less than the
# car is long, so it cannot turn round however it shunts): a goal behind is reached only by backing up
# (in open maps the reverse stages' goals behind were reached by forward loops, which the reward prefers)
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


# the parking-lot stage (issue 13): small lots of ``scenarios.lots.stall_lot``'s kind (one or two aisles of 6-7 m,
# 8-12 stalls a row, 30-80 % of them taken) with its four task kinds, reverse gear allowed: lot-stalls' manoeuvres
# at the scale of one steer. The shipped evaluation lot (lot-stalls) is never trained on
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


# the lot-arcs stage: what POLAMP-A* asks of its steer in a lot (benchmarks showed it: on lot-stalls every one of
# its 24,532 backward primitives collided with the shipped reverse policy), the arcs of its motion primitives,
# forward and backward, from the small lots' start and goal poses (at rest) and from one primitive further on,
# arriving as the search's nodes do: still moving along that primitive (on lot-stalls the nodes' median speed is
# 3.8 m/s) with its steering angle. The constants are AStarSettings' defaults (speed, horizon, n_steering;
# tests/test_lot_arcs.py keeps them equal)
ARC_SPEED, ARC_DURATION, ARC_STEERING = 2.0, 3.0, 7
ARC_VALIDATION_PER_LOT = 20
# the lot-stops stage: the same arcs from rest to rest, as POLAMP-A* and POLAMP-RRT ask for them with the
# setting node_speed (every node reached at most this fast, m/s), so that each node is a place to change
# gear; its goal tolerance has this speed too, and its tasks include each arc driven into a pose (the last
# primitive of a plan, into a stall) besides out of it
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


# in the traffic stage a traffic task (0-10 cars besides the one-NPC car) is drawn this many
# times as often as it would be among the one-NPC tasks: 40 traffic tasks against 400 one-NPC
# tasks per fragment makes that half of the episodes
TRAFFIC_WEIGHT = 10


# the "planner queries" validation set: what POLAMP-RRT and POLAMP-A* asked of RL-Steer on
# windows of Map2 and Map3 (unseen in training); its training twin comes from Map1 and the fragments
QUERY_VALIDATION = [f"map{m}-window{k}-queries-val" for m in (2, 3) for k in range(6)]
QUERY_TRAINING = ["map1-queries-train"] + [f"fragment{k}-queries-train" for k in range(N_FRAGMENTS)]


def stage(name: str, n_empty_tasks: int = 20_000, goal_bearing: float = math.pi / 4) -> Stage:
    """The curriculum's stages: empty maps, the static fragments, the fragments with one NPC;
    "traffic", the one-NPC stage with half its episodes among 1-11 moving cars (the dynamic
    maps' generator); and "queries", the traffic stage with a quarter of its episodes drawn
    from the planners' logged queries. The moving-car stages are validated on the same one-NPC
    sets and also report the traffic, planner-query and static validation sets. "reverse-near" and
    "reverse" drive with reverse gear on empty maps (``reverse_stage``), goals all around: near
    ones, then near and far ones; "reverse-corridor" backs up in corridors too narrow to turn in
    (``corridor_tasks``); "lots" parks with reverse gear in small stall lots (``lot_scenes``),
    "lot-arcs" drives POLAMP-A*'s primitives there, forward and backward (``lot_arc_scenes``), and
    "lot-stops" drives them from rest to rest, out of and into the lots' poses (``STOP_SPEED``)."""
    if name == "lots":
        return Stage("lots", list(lot_scenes("lots-train", 300, 5)), list(lot_scenes("lots-val", 30, 2029)), 0.90,
                     dict(LOT_ENV))
    if name in ("lot-arcs", "lot-stops"):
        stop = STOP_SPEED if name == "lot-stops" else None
        validation = lot_arc_scenes("lots-val", 30, 2029, ARC_VALIDATION_PER_LOT, stop)
        behind = [by_bearing(v, f"{v.name}-behind", math.pi / 2, math.pi) for v in validation]
        return Stage(name, list(lot_arc_scenes("lots-train", 300, 5, None, stop)), list(validation), 0.90,
                     dict(LOT_ENV if stop is None else STOP_ENV), report={"behind": behind})
    if name == "reverse-corridor":
        validation = corridor_tasks("reverse-corridor-val", 500, 2027)
        behind = by_bearing(validation, "reverse-corridor-val-behind", 3 * math.pi / 4, math.pi)
        return Stage("reverse-corridor", [corridor_tasks("reverse-corridor-train", n_empty_tasks, 3)], [validation],
                     0.90, {"reverse": True, "progress": "reeds_shepp"}, report={"behind": [behind]})
    if name == "reverse-near":
        return reverse_stage("reverse-near", REVERSE_NEAR, n_empty_tasks, 0.90)
    if name == "reverse":
        return reverse_stage("reverse", REVERSE_FAR, n_empty_tasks, 0.90)
    frags = range(N_FRAGMENTS)
    if name == "empty":
        # the paper's "empty environment": no walls either, so the car can learn its turning circles
        # anywhere (with the 40 x 40 m border as a wall, a third of the tasks ask for a loop next
        # to it; runs with it stalled at 3-10 % success after 6M steps)
        return Stage("empty", [empty_tasks("empty-train", n_empty_tasks, 1, goal_bearing)],
                     [empty_tasks("empty-val", 500, 2026, goal_bearing)], 0.95, {"border": False})
    if name == "static":
        return Stage("static", [f"fragment{k}-train" for k in frags], [f"fragment{k}-val" for k in frags], 0.90)
    one_npc = [f"fragment{k}-dyn-train" for k in frags]
    validation = [f"fragment{k}-dyn-val" for k in frags]
    # the static stage's validation too: the moving-car stages must not unlearn it (target 95 %)
    report = {"traffic": [f"fragment{k}-traffic-val" for k in frags], "queries": QUERY_VALIDATION,
              "static": [f"fragment{k}-val" for k in frags]}
    traffic = [f"fragment{k}-traffic-train" for k in frags] * TRAFFIC_WEIGHT
    if name == "dynamic":
        return Stage("dynamic", one_npc, validation, 0.85, report=report)
    if name == "traffic":
        return Stage("traffic", traffic + one_npc, validation, 0.85, report=report)
    if name == "queries":
        # 3000 query tasks beside the traffic stage's 9600 weighted draws: a quarter of the episodes
        return Stage("queries", traffic + one_npc + QUERY_TRAINING, validation, 0.85, report=report)
    raise ValueError(f"unknown stage {name!r}: use empty, static, dynamic, traffic, queries, reverse-near, reverse, "
                     "reverse-corridor, lots or lot-arcs")


@dataclass
class TrainSettings:
    """PPO and schedule settings; the defaults are the ones measured to work here (docs/design.md).
    ``algo="ddpg"`` trains SB3's DDPG instead, with the shared fields that apply to it (n_envs,
    batch_size, learning rates, gamma, net_arch, the schedule) and the DDPG fields below."""

    algo: str = "ppo"  # "ppo" or "ddpg"
    # False: success ignores the goal's heading (every tolerance step's heading is pi), the paper's
    # "w/o theta" DDPG agents; the reward's progress term is on position already, so it is unchanged
    orientation: bool = True
    n_envs: int = 128
    n_steps: int = 64
    batch_size: int = 256
    n_epochs: int = 5
    learning_rate: float = 3e-4
    # at the paper's tolerance 3e-4 made success swing 89 % -> 46 % within 1.5M steps, 1e-4 held
    # 84-89 % (two runs of 2026-12-14), so the last tolerance step trains with this rate
    final_learning_rate: float = 1e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    ent_coef: float = 0.0
    net_arch: tuple[int, ...] = (256, 256)
    max_steps: int = 300
    eval_every: int = 500_000
    stage_budget: int = 30_000_000
    seed: int = 0
    stages: tuple[str, ...] = ("empty", "static", "dynamic")
    n_empty_tasks: int = 20_000  # size of the empty stage's training task set
    # the empty stage's goals lie within this bearing of the start heading; goals all around
    # (pi) stalled PPO without reverse, and a forward-only car cannot reach close goals behind it
    goal_bearing: float = math.pi / 4
    normalize_reward: bool = False  # scale rewards by a running return std (VecNormalize; obs untouched)
    curriculum: bool = True  # False: train on the last stage from scratch (the comparison run)
    extra: dict = field(default_factory=dict)  # env config for training and validation (e.g. reward_weights)
    # a new run starts from this checkpoint's weights (its observation may be a prefix of ours)
    init_from: str | None = None
    # steps at the start of a run with the actor frozen, so that the critic learns the values of
    # the policy it starts from (a behaviour-cloned actor on a critic trained for another policy
    # collapsed to 0 % within 0.5M steps of PPO: docs/training/levers.md)
    critic_warmup: int = 0
    # PPO only: a demonstrations file (``polamp imitate``'s demos.npz) to keep cloning during PPO,
    # ``bc_steps`` Adam steps of the cloning loss (batches of ``batch_size``) before each rollout,
    # at PPO's learning rate (``agents.imitation.BCRegulariser``); 0: none
    bc_demos: str | None = None
    bc_steps: int = 0
    # each stage starts its tolerance schedule at the step with this distance (m; None: the first,
    # 1.0 m). A policy that already reaches 0.3 m (the static stage's) loses that precision while
    # a stage trains at 1.0 m and never passes the gate to tighten (docs/training/levers.md)
    start_tolerance: float | None = None
    # DDPG only (SB3's names): the replay buffer (transitions), the random steps before learning,
    # the target networks' soft-update rate, the exploration noise's std on the [-1, 1] actions,
    # and gradient steps per vec-env step (each step adds n_envs transitions)
    buffer_size: int = 300_000
    learning_starts: int = 10_000
    tau: float = 0.005
    action_noise: float = 0.1
    gradient_steps: int = 16

    def check(self) -> None:
        """Refuse an unknown algorithm, or a PPO-only option on DDPG, before a run folder is made."""
        if self.algo not in ALGOS:
            raise ValueError(f"unknown algo {self.algo!r}: use {' or '.join(ALGOS)}")
        if (self.bc_demos is None) != (self.bc_steps == 0) or self.bc_steps < 0:
            raise ValueError(f"behaviour cloning during PPO needs both bc_demos (a file) and bc_steps >= 1, "
                             f"got {self.bc_demos!r} and {self.bc_steps}")
        if self.bc_demos is not None and not Path(self.bc_demos).is_file():
            raise ValueError(f"bc_demos: no such file {self.bc_demos}")
        if self.algo == "ddpg":
            if self.critic_warmup:
                raise ValueError("critic_warmup freezes PPO's actor; DDPG has no such option (set it to 0)")
            if self.bc_steps:
                raise ValueError("bc_demos and bc_steps clone PPO's Gaussian mean; DDPG has no such option")
            if not (self.buffer_size > 0 and self.gradient_steps > 0 and self.learning_starts >= 0
                    and self.action_noise >= 0 and 0 < self.tau <= 1):
                raise ValueError("DDPG needs buffer_size > 0, gradient_steps > 0, learning_starts >= 0, "
                                 f"action_noise >= 0 and tau in (0, 1], got {self.buffer_size}, "
                                 f"{self.gradient_steps}, {self.learning_starts}, {self.action_noise}, {self.tau}")


def policy_env(names: list[str | Stage], settings: TrainSettings) -> dict:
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


def checkpoint_steps(path: str | Path) -> int | None:
    """The training steps behind the checkpoint at ``path``, so that a run continued from it
    (``--init-from``: a new run folder, as when a campaign moves to a new machine) counts its
    steps on: from the record beside a shipped file (``<name>.json``, its ``lineage_timesteps``,
    else its run's best step), or from the ``state.json`` of the run folder it lies in
    (``latest.zip``: the run's steps; ``best-<stage>.zip``: that best's). None where neither says."""
    path = Path(path)
    record = path.with_suffix(".json")
    if record.exists():
        data = json.loads(record.read_text())
        if "lineage_timesteps" in data:
            return int(data["lineage_timesteps"])
        if "best" in data and "timesteps" in data["best"]:
            return int(data["best"]["timesteps"])
    state_path = path.parent / "state.json"
    if state_path.exists():
        state = json.loads(state_path.read_text())
        before = run_init_steps(state) or 0
        if path.name == "latest.zip":
            return before + int(state["timesteps"])
        best = state.get("best", {}).get(path.stem.removeprefix("best-"))
        if path.name.startswith("best-") and best:
            return before + int(best["timesteps"])
    return None


def run_init_steps(state: dict) -> int | None:
    """The steps behind the checkpoint a run was initialised from (0 for a run from scratch), kept
    in its state as ``init_steps``; a run begun before that was recorded gets it from its
    ``init_from`` now. A run's own ``timesteps`` count from 0; its lineage's are the two added."""
    if "init_steps" not in state:
        init = state["settings"].get("init_from")
        state["init_steps"] = 0 if not init else checkpoint_steps(init)
    return state["init_steps"]


def file_sha256(path: str | Path) -> str:
    """The sha256 of a file: which checkpoint a run began from, even after a file of that name
    is replaced (a shipped policy retrained under its old name)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def tolerance_schedule(orientation: bool = True) -> list[tuple[float, float]]:
    """The tolerance steps (m, rad); without orientation each step takes any heading (pi)."""
    return [(d, h if orientation else math.pi) for d, h in TOLERANCES]


def actor_parameters(model: PPO) -> list:
    """The parameters that move the policy's actions (not the critic's)."""
    policy = model.policy
    return [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters(), policy.log_std]


def grow_into(model: BaseAlgorithm, source: BaseAlgorithm) -> None:
    """Copy ``source``'s policy weights into ``model``, whose observation may be longer: the
    extra inputs (e.g. the lidar's deltas, appended after the plain layout) get zero weights,
    so the new policy starts out acting exactly as the old one. Both must be of one algorithm."""
    if type(model) is not type(source):
        raise ValueError(f"cannot start a {type(model).__name__} run from a {type(source).__name__} checkpoint")
    ours, theirs = model.policy.state_dict(), source.policy.state_dict()
    n_old = source.observation_space.shape[0]
    for key, value in theirs.items():
        if key not in ours:
            raise ValueError(f"{key} of the source checkpoint has no counterpart: a different network")
        target = ours[key]
        if value.shape == target.shape:
            target.copy_(value)
        elif value.ndim == 2 and value.shape[0] == target.shape[0] and value.shape[1] == n_old < target.shape[1]:
            target.zero_()
            target[:, :n_old] = value  # a first layer: the old inputs keep their weights
        else:
            raise ValueError(f"{key}: shape {tuple(value.shape)} does not grow into {tuple(target.shape)}")
    model.policy.load_state_dict(ours)


class StopRequest:
    """While training: SIGTERM (a scheduler, ``kill``) or SIGINT (Ctrl-C, Jupyter's interrupt) asks the
    run to stop after its current step and save itself, so that no work since the last validation is
    lost; a second signal stops at once (KeyboardInterrupt). Handlers only where signals can be
    caught: the main thread."""

    SIGNALS = (signal.SIGTERM, signal.SIGINT)

    def __init__(self, log=print) -> None:
        self.requested, self.log, self.previous = False, log, {}

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            self.previous = {sig: signal.signal(sig, self._handle) for sig in self.SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)

    def _handle(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        self.log(f"{signal.Signals(signum).name}: saving the run after this step (send it again to stop at once)")


class _Progress(BaseCallback):
    """A tqdm bar over the timesteps of one learn() call, which ends it early on a ``StopRequest``.
    ``learned``: the model's steps when its unfinished rollout began, the steps it has learned from
    (SB3 drops the rollout a callback stops, a PPO rollout or a DDPG step, before learning from it)."""

    def __init__(self, total: int, desc: str, stop: StopRequest | None = None) -> None:
        super().__init__()
        self.total, self.desc, self.bar, self.stop, self.learned = total, desc, None, stop, None

    def _on_training_start(self) -> None:
        self.bar = tqdm(total=self.total, desc=self.desc, unit="step", unit_scale=True, leave=False)

    def _on_rollout_start(self) -> None:
        self.learned = self.model.num_timesteps

    def _on_step(self) -> bool:
        self.bar.update(self.training_env.num_envs)
        return self.stop is None or not self.stop.requested

    def _on_training_end(self) -> None:
        self.bar.close()


def new_model(venv, settings: TrainSettings, tensorboard_log: Path | None = None) -> BaseAlgorithm:
    """A fresh PPO (or DDPG) of ``settings`` on ``venv``, with ``settings.init_from``'s weights if given."""
    tb = None if tensorboard_log is None else str(tensorboard_log)
    if settings.algo == "ddpg":
        n_actions = venv.action_space.shape[0]
        noise = NormalActionNoise(np.zeros(n_actions), np.full(n_actions, settings.action_noise))
        model = DDPG("MlpPolicy", venv, learning_rate=settings.learning_rate, buffer_size=settings.buffer_size,
                     learning_starts=settings.learning_starts, batch_size=settings.batch_size, tau=settings.tau,
                     gamma=settings.gamma, train_freq=1, gradient_steps=settings.gradient_steps, action_noise=noise,
                     seed=settings.seed, policy_kwargs={"net_arch": list(settings.net_arch)}, tensorboard_log=tb,
                     device="cpu", verbose=0)
    else:
        model = PPO("MlpPolicy", venv, n_steps=settings.n_steps, batch_size=settings.batch_size,
                    n_epochs=settings.n_epochs, learning_rate=settings.learning_rate, gamma=settings.gamma,
                    gae_lambda=settings.gae_lambda, ent_coef=settings.ent_coef, seed=settings.seed,
                    policy_kwargs={"net_arch": list(settings.net_arch)}, tensorboard_log=tb, device="cpu", verbose=0)
    if settings.init_from:
        # load_policy: the shipped checkpoints are weights only, which PPO.load refuses
        grow_into(model, load_policy(settings.init_from))
    stamp_env_config(model, settings.extra)
    return model


def load_model(run: Path, venv, settings: TrainSettings) -> BaseAlgorithm:
    """The run's ``latest.zip`` on ``venv``, with this call's settings winning over the saved ones
    (e.g. a lower learning rate to settle a policy that swings); a DDPG run gets its replay buffer back."""
    if settings.algo == "ddpg":
        model = DDPG.load(run / "latest.zip", env=venv, device="cpu",
                          custom_objects={"learning_rate": settings.learning_rate, "batch_size": settings.batch_size,
                                          "gradient_steps": settings.gradient_steps})
        if (run / REPLAY).exists():
            model.load_replay_buffer(run / REPLAY)
        return model
    return PPO.load(run / "latest.zip", env=venv, device="cpu",
                    custom_objects={"learning_rate": settings.learning_rate, "ent_coef": settings.ent_coef,
                                    "n_epochs": settings.n_epochs, "batch_size": settings.batch_size})


def stage_env(current: Stage, settings: TrainSettings, tolerance: tuple[float, float], seed: int):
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


def validate(model: BaseAlgorithm, current: Stage, settings: TrainSettings, tolerance) -> Evaluation:
    """Success of ``model`` on the stage's validation sets at ``tolerance`` (m, rad)."""
    config = with_tolerance({"max_steps": settings.max_steps, **current.env, **settings.extra}, tolerance)
    return evaluate(sb3_policy(model), current.validation, config, name=f"{current.name}-val")


def train(run_dir: str | Path, settings: TrainSettings | None = None, log=print) -> dict:
    """Train (or continue training) the run in ``run_dir`` (with ``TrainSettings()`` unless
    ``settings`` are given); returns its final state."""
    settings = TrainSettings() if settings is None else settings
    settings.check()
    run = Path(run_dir)
    run.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    state_path = run / "state.json"
    names = list(settings.stages) if settings.curriculum else [settings.stages[-1]]
    policy_env(names, settings)  # an unknown stage, or stages of different cars, fail now, not hours into the run
    start_index(TOLERANCES, settings.start_tolerance)
    if state_path.exists():
        state = json.loads(state_path.read_text())
        log(f"resuming {run} at stage {names[state['stage']] if state['stage'] < len(names) else 'done'}, "
            f"{state['timesteps']:,} steps"
            + (f", {state['interval_steps']:,} into an interval" if state.get("interval_steps") else ""))
    else:
        state = {"stage": 0, "tolerance": 0, "timesteps": 0, "stage_start": 0, "wall": 0.0, "history": [],
                 "stages": [], "settings": {k: v for k, v in vars(settings).items()}}
    # what defines the run's tasks and env stays as the run began: a resume may leave it out
    saved, defaults = state["settings"], TrainSettings()
    for key in ("goal_bearing", "extra", "start_tolerance", "algo", "orientation", "bc_demos", "bc_steps"):
        if key not in saved and key not in LEGACY_SETTINGS:
            continue
        was = saved.get(key, LEGACY_SETTINGS.get(key))
        if was != getattr(settings, key):
            if getattr(settings, key) != getattr(defaults, key):
                raise ValueError(f"{run} was started with {key} = {was!r}; this call asks for "
                                 f"{getattr(settings, key)!r}. Start a new run folder to change it.")
            settings = dataclasses.replace(settings, **{key: was})
    settings.check()  # again: the run's own algorithm may have come from its state
    # the run keeps the tolerance schedule it started with, even if TOLERANCES changes later
    tolerances = [tuple(t) for t in state.setdefault(
        "tolerances", [list(t) for t in tolerance_schedule(settings.orientation)])]
    first = start_index(tolerances, settings.start_tolerance)
    if not state["history"] and state["timesteps"] == 0:
        state["tolerance"] = first
    if run_init_steps(state):
        log(f"{run} continues a checkpoint trained {state['init_steps']:,} steps before it")
    cloning = None
    if settings.bc_demos is not None:
        sha = file_sha256(settings.bc_demos)
        if state.setdefault("bc_demos_sha256", sha) != sha:
            raise ValueError(f"{settings.bc_demos} is not the demonstrations file {run} was started with "
                             "(its sha256 differs). Start a new run folder to change it.")
        cloning = BCRegulariser(*load_demos(settings.bc_demos), settings.bc_steps, settings.batch_size,
                                seed=settings.seed)
    with StopRequest(log) as stop:
        return _curriculum(run, state, names, tolerances, first, settings, cloning, stop, log)


def _curriculum(run: Path, state: dict, names: list, tolerances: list, first: int, settings: TrainSettings,
                cloning, stop: StopRequest, log) -> dict:
    """The stages from where ``state`` stands: learn, validate, step the tolerance, save, every
    ``eval_every`` steps; a ``StopRequest`` saves the run mid-interval and returns."""
    model_path = run / "latest.zip"
    model = None
    while state["stage"] < len(names):
        current = stage(names[state["stage"]], settings.n_empty_tasks, settings.goal_bearing)
        tolerance = tolerances[state["tolerance"]]
        venv = stage_env(current, settings, tolerance, settings.seed + state["timesteps"])
        if model is None:
            if model_path.exists():
                # each resume with this call's settings is recorded in state["resumes"]
                model = load_model(run, venv, settings)
                stamp_env_config(model, policy_env(names, settings))  # a checkpoint saved before models carried it
                state.setdefault("resumes", []).append(
                    {"timesteps": state["timesteps"], "learning_rate": settings.learning_rate,
                     "final_learning_rate": settings.final_learning_rate,
                     "ent_coef": settings.ent_coef, "n_epochs": settings.n_epochs, "batch_size": settings.batch_size})
            else:
                model = new_model(venv, settings, run / "tb")
                stamp_env_config(model, policy_env(names, settings))
                if settings.init_from:
                    state["init_sha256"] = file_sha256(settings.init_from)
                    log(f"initialised from {settings.init_from} (sha256 {state['init_sha256'][:16]})")
        else:
            model.set_env(venv)
        rate = settings.final_learning_rate if state["tolerance"] == len(tolerances) - 1 else settings.learning_rate
        model.learning_rate, model.lr_schedule = rate, ConstantSchedule(rate)
        started = time.time()
        if state["timesteps"] < settings.critic_warmup:
            frozen = actor_parameters(model)
            for p in frozen:
                p.requires_grad_(False)
            warmup = settings.critic_warmup - state["timesteps"]
            progress = _Progress(warmup, f"{current.name} critic warm-up", stop)
            model.learn(warmup, reset_num_timesteps=False, tb_log_name=settings.algo, callback=progress)
            for p in frozen:
                p.requires_grad_(True)
            if stop.requested:
                return _stopped(model, progress.learned, state, run, started, 0, log)
            state.setdefault("critic_warmup", int(model.num_timesteps))
        # an interval a stop cut short is finished first, so that validations keep their steps
        before, interval = model.num_timesteps, settings.eval_every - state.get("interval_steps", 0)
        progress = _Progress(interval, f"{current.name} tol {tolerance[0]:g} m", stop)
        callbacks = [progress]
        if cloning is not None:
            cloning.learning_rate = rate
            callbacks.append(cloning)
        model.learn(interval, reset_num_timesteps=False, tb_log_name=settings.algo,
                    callback=CallbackList(callbacks))
        if stop.requested:
            return _stopped(model, progress.learned, state, run, started, progress.learned - before, log)
        state["interval_steps"] = 0
        state["timesteps"] = int(model.num_timesteps)
        result = validate(model, current, settings, tolerance)
        at_last_step = state["tolerance"] == len(tolerances) - 1
        final = result if at_last_step else validate(model, current, settings, tolerances[-1])
        reports = {label: validate(model, dataclasses.replace(current, validation=scenes), settings, tolerance)
                   for label, scenes in current.report.items()}
        state["wall"] += time.time() - started
        entry = {"timesteps": state["timesteps"], "stage": current.name, "tolerance": tolerance[0],
                 "learning_rate": rate, "success": result.success_rate, "collision": result.collision_rate,
                 "timeout": result.timeout_rate, "success_paper_tolerance": final.success_rate, "wall": state["wall"],
                 "train_return": _mean(model.ep_info_buffer, "r"),
                 "train_success": _mean(model.ep_info_buffer, "is_success"), "reversed": result.reversed_rate}
        for label, extra in reports.items():
            entry[f"success_{label}"], entry[f"collision_{label}"] = extra.success_rate, extra.collision_rate
        state["history"].append(entry)
        for key in ("success", "collision", "success_paper_tolerance", "train_return", "train_success",
                    *(f"success_{label}" for label in reports)):
            if entry[key] is not None:
                model.logger.record(f"eval/{key}", entry[key])
        model.logger.dump(state["timesteps"])
        log(f"[{current.name}] {state['timesteps']:,} steps, tol {tolerance[0]:g} m: "
            f"val success {result.success_rate:.1%} (collisions {result.collision_rate:.1%}), "
            f"at 0.3 m {final.success_rate:.1%}, "
            + "".join(f"{label} {r.success_rate:.1%}, " for label, r in reports.items())
            + (f"reversed in {result.reversed_rate:.1%}, " if result.reversed_rate else "")
            + f"{state['wall'] / 60:.1f} min")
        best = state.setdefault("best", {}).get(current.name)
        if best is None or final.success_rate > best["success_paper_tolerance"]:
            # a tighter tolerance can set a policy back for a while: keep the best one seen
            model.save(run / f"best-{current.name}.zip")
            state["best"][current.name] = {"timesteps": state["timesteps"],
                                           "success_paper_tolerance": final.success_rate,
                                           "collision": final.collision_rate, "wall_min": round(state["wall"] / 60, 1)}
        if state["tolerance"] < len(tolerances) - 1 and result.success_rate >= GATE:
            state["tolerance"] += 1
        spent = state["timesteps"] - state["stage_start"]
        done = final.success_rate >= current.target or (spent >= settings.stage_budget and final.success_rate >= GATE)
        if done or spent >= settings.stage_budget:
            state["stages"].append({"stage": current.name, "timesteps": spent, "end_timesteps": state["timesteps"],
                                    "wall_min": round(state["wall"] / 60, 1), "val_success": final.success_rate,
                                    "target": current.target, "reached_target": final.success_rate >= current.target})
            model.save(run / f"stage-{current.name}.zip")
            if not done:
                log(f"[{current.name}] budget spent below the {GATE:.0%} gate: stopping here")
                _save(model, state, run)
                return state
            state["stage"] += 1
            state["tolerance"] = first
            state["stage_start"] = state["timesteps"]
        _save(model, state, run)
    return state


def train_seeds(run_dir: str | Path, seeds: list[int], settings: TrainSettings | None = None, backend: str = "local",
                ray_address: str | None = None, log=print) -> dict[int, dict]:
    """Train (or continue) one run per seed, in ``run_dir/seed-<k>`` with ``settings`` but that seed:
    each an ordinary run folder, so rerunning the same call continues every seed from its own.
    ``backend`` "local" trains them one after another here; "ray" as Ray tasks of one CPU each,
    side by side (on a local Ray instance, or the cluster at ``ray_address``, whose nodes must all
    see ``run_dir``). Returns each seed's final state."""
    settings = TrainSettings() if settings is None else settings
    seeds = [int(s) for s in seeds]
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct and at least one, got {seeds}")
    runs = {s: (Path(run_dir).resolve() / f"seed-{s}", dataclasses.replace(settings, seed=s)) for s in seeds}
    for folder, _ in runs.values():
        if folder.exists() and not folder.is_dir():
            raise ValueError(f"{folder} exists and is not a folder")
    if backend == "local":
        return {s: train(folder, mine, log) for s, (folder, mine) in runs.items()}
    if backend != "ray":
        raise ValueError(f"unknown backend {backend!r}: use local or ray")
    from polamp.ray_backend import completed, connect, train_task

    ray = connect(ray_address)
    task = ray.remote(num_cpus=1)(train_task)
    states = {}
    for seed, state in completed([task.remote(str(folder), mine) for folder, mine in runs.values()]):
        states[seed] = state
        log(f"seed {seed}: {state['timesteps']:,} steps, in {runs[seed][0]}")
    return {s: states[s] for s in seeds}


def start_index(tolerances, distance: float | None) -> int:
    """The schedule step whose distance is ``distance`` (m); 0 for None."""
    if distance is None:
        return 0
    distances = [t[0] for t in tolerances]
    for i, d in enumerate(distances):
        if math.isclose(d, distance):
            return i
    raise ValueError(f"start tolerance {distance!r} m is not a step of the schedule; its steps are "
                     f"{', '.join(f'{d:g}' for d in distances)} m")


def _mean(buffer, key: str):
    values = [float(e[key]) for e in buffer if key in e]
    return float(np.mean(values)) if values else None


def _stopped(model: BaseAlgorithm, learned: int, state: dict, run: Path, started: float, steps: int, log) -> dict:
    """Save a run a ``StopRequest`` cut short at ``learned`` steps (the ones it learned from: the
    dropped rollout's are not counted), ``steps`` of them in this validation interval; its state."""
    model.num_timesteps = int(learned)
    state["interval_steps"] = state.get("interval_steps", 0) + int(steps)
    state["timesteps"] = int(learned)
    state["wall"] += time.time() - started
    _save(model, state, run)
    log(f"stopped and saved at {state['timesteps']:,} steps, {state['interval_steps']:,} into the interval "
        f"before the next validation: run the same command again to continue")
    return state


def _save(model: BaseAlgorithm, state: dict, run: Path) -> None:
    """Model (and a DDPG's replay buffer) first, then state: an interruption between them repeats
    at most one interval."""
    tmp = run / "latest.tmp.zip"
    model.save(tmp)
    tmp.replace(run / "latest.zip")
    if isinstance(model, DDPG):
        model.save_replay_buffer(run / "replay.tmp.pkl")
        (run / "replay.tmp.pkl").replace(run / REPLAY)
    (run / "state.json.tmp").write_text(json.dumps(state, indent=2, default=str))
    (run / "state.json.tmp").replace(run / "state.json")
