"""What one car-step of RL-Steer costs, beside the same rollouts driven through the env's API.

    NUMBA_NUM_THREADS=1 python benchmarks/steer_speed.py [--seconds 10] [--rounds 3]

RL-Steer (``planners.steer``) rolls the policy out with its MLP inside the numba loop. Its peer
drives the same rollouts as episodes of the batched env (``BatchedParkingEnv``: one numba call a
step for the whole batch), the policy run by SB3's ``model.predict`` on torch. The rollouts are
Map1's 20 tasks (start towards goal, no moving cars, 300 steps at most, the paper's 0.3 m and
10 degrees), in batches of 1, 5 (POLAMP-RRT's neighbours per sample) and 20. A steer is an
episode of the env, so both drive the same car-steps (checked: the table says where not);
the median of alternating rounds. Writes the BENCHMARKS.md section ``steer_speed``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

import scenarios
from agents.policy import PLANNERS_DEFAULT, load_policy
from planners import Problem, env_config_for, policy_net
from planners.steer import RLSteer
from polamp_env.batched import BatchedParkingEnv
from report import BENCHMARKS_MD, machine_line, write_section
from scenarios.scene import Task
from scenarios.tolerance import TRAIN_TOLERANCE

TOLERANCE = TRAIN_TOLERANCE.pair
MAX_STEPS = 300
BATCHES = (1, 5, 20)


def steer_car_steps(steer: RLSteer, starts: np.ndarray, targets: np.ndarray) -> tuple[int, float]:
    """One batch through RL-Steer: (car-steps driven, seconds)."""
    began = time.perf_counter()
    segments = steer.steer(starts, np.zeros(len(starts), dtype=np.int64), targets)
    return sum(len(s.controls) for s in segments), time.perf_counter() - began


def env_car_steps(env: BatchedParkingEnv, model, starts: np.ndarray, targets: np.ndarray) -> tuple[int, float]:
    """The same batch as episodes of the batched env, SB3's predict choosing the actions: (car-steps
    until each episode's first end, seconds)."""
    n = len(starts)
    began = time.perf_counter()
    for j in range(n):
        env.reset_one(j, Task(starts[j], targets[j]), 0)
    obs, running, steps = env.observations(), np.ones(n, dtype=bool), 0
    while running.any():
        obs, _, terminated, truncated, _ = env.step(model.predict(obs, deterministic=True)[0])
        steps += int(running.sum())
        running &= ~(terminated | truncated)
    return steps, time.perf_counter() - began


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="per cell and round")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--out", type=Path, default=BENCHMARKS_MD)
    args = parser.parse_args()
    scene = scenarios.load("map1")
    net, model = policy_net(None), load_policy(PLANNERS_DEFAULT)
    config = env_config_for(net)
    problem = Problem.from_scene(scene, 0, config=config)
    steer = RLSteer(net, problem, TOLERANCE, MAX_STEPS)
    starts = np.array([t.start for t in scene.tasks], dtype=np.float64)
    targets = np.array([t.goal for t in scene.tasks], dtype=np.float64)
    envs = {b: BatchedParkingEnv(b, {**config, "scene": [scene], "task_index": None, "max_steps": MAX_STEPS,
                                     "goal_tolerance": {"distance": TOLERANCE[0], "heading": TOLERANCE[1]}})
            for b in BATCHES}
    lines = ["| batch | RL-Steer, us per car-step | batched env + SB3 predict, us per car-step | ratio | "
             "car-steps per batch (steer / env) |", "|---:|---:|---:|---:|---|"]
    for b in BATCHES:
        batches = [np.arange(k, k + b) % len(starts) for k in range(0, len(starts), b)]
        # once untimed: numba compiles, and both ways must drive the same car-steps
        counts = [(steer_car_steps(steer, starts[i], targets[i])[0], env_car_steps(envs[b], model, starts[i],
                                                                                   targets[i])[0]) for i in batches]
        cost = {"steer": [], "env": []}
        for _ in range(args.rounds):
            for name in cost:
                spent = steps = 0
                began = time.perf_counter()
                while time.perf_counter() - began < args.seconds:
                    for i in batches:
                        n, s = (steer_car_steps(steer, starts[i], targets[i]) if name == "steer" else
                                env_car_steps(envs[b], model, starts[i], targets[i]))
                        steps, spent = steps + n, spent + s
                cost[name].append(spent / steps * 1e6)
        ours, theirs = statistics.median(cost["steer"]), statistics.median(cost["env"])
        same = all(a == e for a, e in counts)
        mean_steer, mean_env = (statistics.mean(c[k] for c in counts) for k in (0, 1))
        lines.append(f"| {b} | {ours:.1f} | {theirs:.1f} | {theirs / ours:.1f}x | "
                     f"{mean_steer:.0f} / {mean_env:.0f}{'' if same else ' (differ)'} |")
        print(lines[-1], flush=True)
    table = "\n".join(lines)
    print(table)
    write_section(args.out, "steer_speed", (
        f"## RL-Steer's cost per car-step (`python benchmarks/steer_speed.py --seconds {args.seconds:g} "
        f"--rounds {args.rounds}`)\n\n"
        f"Map1's 20 tasks as rollouts (start towards goal, at most {MAX_STEPS} steps, 0.3 m / 10 deg), the shipped "
        f"moving-car policy, one core; median of {args.rounds} alternating rounds; {machine_line()}.\n\n{table}\n"))


if __name__ == "__main__":
    main()
