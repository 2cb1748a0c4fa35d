"""Steps per second of ``polamp-parking-v0`` against highway-env's ``parking-v0``, same run,
and the cost of a step against the number of static boxes (the broad phase).

1. A 100 x 60 m map, 40 static boxes and 10 NPC cars on random control scripts, render off,
   random actions, auto-reset: polamp-parking-v0 (pymunk) against parking-v0.
2. A 1 km x 1 km map with 60, 1,000 and 10,000 car-sized boxes: microseconds per car-step of
   the batched env (N = 16, numba kernels with a uniform grid over the boxes) beside the pymunk
   env (Chipmunk's spatial index) on the same scene and tasks.

Writes both tables into BENCHMARKS.md (the sections between the markers) and prints them.

    python benchmarks/env_speed.py [--seconds 12] [--rounds 3] [--broad-phase-only]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import polamp_env  # noqa: F401  (registers the id)
from polamp_env.batched import BatchedParkingEnv
from report import BENCHMARKS_MD, machine_line, write_section
from scenarios import kinematics
from scenarios.generators import sample_static_task
from scenarios.scene import Box, NPCScript, Scene, Task

BOX_COUNTS = (60, 1_000, 10_000)


def benchmark_scene(seed: int = 0, n_boxes: int = 40, n_npcs: int = 10) -> Scene:
    """A 100 x 60 m lot with ``n_boxes`` car-sized boxes and ``n_npcs`` scripted cars."""
    rng = np.random.default_rng(seed)
    size = (100.0, 60.0)
    start = np.array([5.0, 30.0, 0.0, 0.0, 0.0])
    goal = np.array([95.0, 30.0, 0.0, 0.0, 0.0])
    keep_clear = [kinematics.footprint(start).mean(0), kinematics.footprint(goal).mean(0)]
    boxes: list[Box] = []
    while len(boxes) < n_boxes:
        x, y = rng.uniform(8, 92), rng.uniform(5, 55)
        if all(np.hypot(x - c[0], y - c[1]) > 6 for c in keep_clear) and \
                all(np.hypot(x - b.x, y - b.y) > 5 for b in boxes):
            boxes.append(Box(x, y, rng.choice([0.0, np.pi / 2]), 4.5, 2.2))
    npcs = []
    while len(npcs) < n_npcs:
        x, y = rng.uniform(10, 90), rng.uniform(5, 55)
        if all(np.hypot(x - b.x, y - b.y) > 5 for b in boxes) and np.hypot(x - start[0], y - start[1]) > 8 and \
                all(np.hypot(x - n.state[0], y - n.state[1]) > 5 for n in npcs):
            controls = np.column_stack([rng.uniform(-1, 1, 30), rng.uniform(-np.pi / 12, np.pi / 12, 30)])
            npcs.append(NPCScript([x, y, rng.uniform(-np.pi, np.pi), 1.0, 0.0], controls))
    return Scene("benchmark-100x60", size, tuple(boxes), (Task(start, goal, tuple(npcs)),))


def steps_per_second(env: gym.Env, seconds: float, seed: int = 0) -> float:
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(1000)]
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        _, _, terminated, truncated, _ = env.step(actions[steps % 1000])
        steps += 1
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def large_map_scene(n_boxes: int, seed: int = 0, n_tasks: int = 64) -> Scene:
    """A 1 km x 1 km map with ``n_boxes`` car-sized boxes at random and tasks by the static sampler."""
    rng = np.random.default_rng(seed)
    size = (1000.0, 1000.0)
    boxes = tuple(Box(rng.uniform(5, 995), rng.uniform(5, 995), rng.uniform(-np.pi, np.pi), 3.8, 2.0)
                  for _ in range(n_boxes))
    tasks = tuple(sample_static_task(rng, boxes, size) for _ in range(n_tasks))
    return Scene(f"1km-{n_boxes}-boxes", size, boxes, tasks)


def microseconds_per_car_step(scene: Scene, seconds: float, batched: bool) -> float:
    """Forward-biased random actions with auto-reset, on the batched env (N = 16) or the pymunk env."""
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (64, 16, 2))
    actions[..., 0] = np.abs(actions[..., 0])
    if batched:
        env = BatchedParkingEnv(16, {"scene": scene})
        env.reset(seed=0)
        env.step(actions[0])  # compiles
        k, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds:
            env.step(actions[k % 64])
            k += 1
        return (time.perf_counter() - start) / (k * 16) * 1e6
    env = gym.make("polamp-parking-v0", config={"scene": scene})
    env.reset(seed=0)
    k, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        _, _, terminated, truncated, _ = env.step(actions[k % 64, k % 16])
        k += 1
        if terminated or truncated:
            env.reset()
    return (time.perf_counter() - start) / k * 1e6


def broad_phase_section(seconds: float) -> str:
    lines = ["| boxes on 1 km x 1 km | batched env, us per car-step | pymunk env, us per step | batched / pymunk |",
             "|---:|---:|---:|---:|"]
    for n_boxes in tqdm(BOX_COUNTS, desc="broad phase"):
        scene = large_map_scene(n_boxes)
        ours, theirs = (microseconds_per_car_step(scene, seconds, b) for b in (True, False))
        lines.append(f"| {n_boxes:,} | {ours:.1f} | {theirs:.1f} | {ours / theirs:.2f} |")
    table = "\n".join(lines)
    print(table)
    return (f"## Step cost against the number of boxes (`python benchmarks/env_speed.py`)\n\n"
            f"Forward-biased random actions with auto-reset, no NPCs, {seconds:g} s per cell; {machine_line()}.\n\n"
            f"{table}\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=12.0, help="time per environment, over all rounds")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--broad-phase-only", action="store_true", help="only the step cost against box count")
    parser.add_argument("--out", type=Path, default=BENCHMARKS_MD)
    args = parser.parse_args()
    write_section(args.out, "broad_phase", broad_phase_section(args.seconds / 3))
    if args.broad_phase_only:
        return
    import highway_env  # noqa: F401  (registers parking-v0)

    envs = {"polamp-parking-v0 (100x60 m, 40 boxes, 10 NPCs, 39-beam lidar)":
            gym.make("polamp-parking-v0", config={"scene": benchmark_scene(), "max_steps": 300}),
            "highway-env parking-v0 (default config)": gym.make("parking-v0")}
    # alternate short rounds so that a noisy neighbour slows both alike; report the median
    rounds = {name: [] for name in envs}
    for r in tqdm(range(args.rounds), desc="rounds"):
        for name, env in envs.items():
            rounds[name].append(steps_per_second(env, args.seconds / args.rounds, seed=r))
    rows = [(name, float(np.median(v))) for name, v in rounds.items()]
    ratio = rows[0][1] / rows[1][1]
    lines = ["| environment | steps/s |", "|---|---:|"] + [f"| {name} | {sps:,.0f} |" for name, sps in rows]
    lines.append(f"| ratio polamp / parking-v0 | {ratio:.1f}x (target >= 40x) |")
    table = "\n".join(lines)
    print(table)
    section = (f"## Environment speed (`python benchmarks/env_speed.py --seconds {args.seconds:g} "
               f"--rounds {args.rounds}`)\n\n"
               f"Random actions, render off, one process, median of {args.rounds} alternating rounds; "
               f"{machine_line()}. The pymunk env casts its lidar through pymunk's public API "
               f"(`segment_query_first`); until 2026-12-20 it called Chipmunk through pymunk's private cffi "
               f"module, 2-3x faster on the lidar (the ratio was then 55.8x, on a quieter machine), which the "
               f"project's rule against private names ended.\n\n{table}\n")
    write_section(args.out, "env_speed", section)


if __name__ == "__main__":
    main()
