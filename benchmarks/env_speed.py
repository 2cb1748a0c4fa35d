"""Steps per second of ``polamp-parking-v0`` against highway-env's ``parking-v0``, same run.

The polamp scene is the issue's: a 100 x 60 m map, 40 static boxes and 10 NPC cars on
random control scripts, render off, random actions, auto-reset. Writes its table into
BENCHMARKS.md (the section between the markers) and prints it.

    python benchmarks/env_speed.py [--seconds 12] [--rounds 3]
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import polamp_env  # noqa: F401  (registers the id)
from report import BENCHMARKS_MD, write_section
from scenarios import kinematics
from scenarios.scene import Box, NPCScript, Scene, Task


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=12.0, help="time per environment, over all rounds")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--out", type=Path, default=BENCHMARKS_MD)
    args = parser.parse_args()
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
               f"{platform.processor() or platform.machine()}, "
               f"Python {platform.python_version()}, {time.strftime('%Y-%m-%d')}.\n\n{table}\n")
    write_section(args.out, "env_speed", section)


if __name__ == "__main__":
    main()
