"""Training speed: the batched env alone, and PPO end to end against PPO on a free env.

1. ``BatchedParkingEnv`` steps/s at N = 16, 64, 256 on 40 x 40 m maps with 12 and with 60
   car-sized boxes (forward-biased random actions, task lists, auto-reset included).
2. SB3 PPO (the training settings of ``agents.train``) on the batched env, and the same PPO
   on a zero-cost VecEnv of the same spaces, measured in the same run; the ratio is what
   the environment costs training.

    python benchmarks/train_speed.py [--seconds 4] [--ppo-steps 200000]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, VecMonitor
from tqdm import tqdm

from agents.settings import PPOSettings
from polamp_env.batched import BatchedParkingEnv
from polamp_env.sb3 import PolampVecEnv
from report import BENCHMARKS_MD, machine_line, write_section
from scenarios.generators import sample_static_task
from scenarios.scene import Box, Scene


def box_scene(n_boxes: int, seed: int = 0, n_tasks: int = 200) -> Scene:
    rng = np.random.default_rng(seed)
    boxes = tuple(Box(rng.uniform(2, 38), rng.uniform(2, 38), rng.uniform(-3, 3), 3.8, 2.0) for _ in range(n_boxes))
    tasks = tuple(sample_static_task(rng, boxes, (40.0, 40.0)) for _ in range(n_tasks))
    return Scene(f"{n_boxes}-boxes", (40.0, 40.0), boxes, tasks)


def batched_steps_per_second(scene: Scene, n: int, seconds: float) -> float:
    env = BatchedParkingEnv(n, {"scene": scene})
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (64, n, 2))
    actions[..., 0] = np.abs(actions[..., 0])
    env.step(actions[0])
    k, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        env.step(actions[k % 64])
        k += 1
    return k * n / (time.perf_counter() - start)


class FreeVecEnv(VecEnv):
    """The batched env's spaces at no cost: zero observations, episodes of 300 steps."""

    def __init__(self, like: VecEnv) -> None:
        super().__init__(like.num_envs, like.observation_space, like.action_space)
        self._obs = np.zeros((like.num_envs,) + like.observation_space.shape, dtype=np.float32)
        self._t = 0

    def reset(self):
        return self._obs.copy()

    def step_async(self, actions):
        pass

    def step_wait(self):
        self._t += 1
        done = self._t % 300 == 0
        dones = np.full(self.num_envs, done)
        infos = [{"is_success": False, **({"terminal_observation": self._obs[i]} if done else {})}
                 for i in range(self.num_envs)]
        return self._obs.copy(), np.zeros(self.num_envs, dtype=np.float32), dones, infos

    def close(self): pass
    def get_attr(self, name, indices=None): return [None] * self.num_envs
    def set_attr(self, name, value, indices=None): pass
    def env_method(self, name, *args, indices=None, **kwargs): return [None] * self.num_envs
    def env_is_wrapped(self, cls, indices=None): return [False] * self.num_envs
    def seed(self, seed=None): return [None] * self.num_envs


def ppo_steps_per_second(venv: VecEnv, steps: int, s: PPOSettings) -> float:
    model = PPO("MlpPolicy", venv, n_steps=s.n_steps, batch_size=s.batch_size, n_epochs=s.n_epochs,
                learning_rate=s.learning_rate, policy_kwargs={"net_arch": list(s.net_arch)}, seed=0, device="cpu")
    model.learn(s.n_steps * venv.num_envs)  # warm-up: compile, allocate
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=4.0, help="per batched-env measurement")
    parser.add_argument("--ppo-steps", type=int, default=200_000, help="per PPO measurement")
    parser.add_argument("--out", type=Path, default=BENCHMARKS_MD)
    args = parser.parse_args()
    torch.set_num_threads(1)
    lines = ["| boxes | N | batched env steps/s |", "|---:|---:|---:|"]
    scenes = {n: box_scene(n) for n in (12, 60)}
    for n_boxes, n in tqdm([(b, n) for b in (12, 60) for n in (16, 64, 256)], desc="batched env"):
        sps = batched_steps_per_second(scenes[n_boxes], n, args.seconds)
        lines.append(f"| {n_boxes} | {n} | {sps:,.0f} |")
    s = PPOSettings()
    venv = VecMonitor(PolampVecEnv(BatchedParkingEnv(s.n_envs, {"scene": scenes[12]})))
    ours = ppo_steps_per_second(venv, args.ppo_steps, s)
    free = ppo_steps_per_second(FreeVecEnv(venv), args.ppo_steps, s)
    arch = "x".join(map(str, s.net_arch))
    lines += ["", f"| PPO ({s.n_envs} envs x {s.n_steps} steps, minibatch {s.batch_size}, {s.n_epochs} epochs, "
                  f"MLP {arch}, 1 torch thread) | steps/s |",
              "|---|---:|", f"| on the batched env (12 boxes) | {ours:,.0f} |",
              f"| on a zero-cost VecEnv | {free:,.0f} |",
              f"| ratio | {ours / free:.2f} (target >= 0.8) |"]
    table = "\n".join(lines)
    print(table)
    section = (f"## Training speed (`python benchmarks/train_speed.py --seconds {args.seconds:g} "
               f"--ppo-steps {args.ppo_steps}`)\n\n"
               f"Forward-biased random actions with auto-reset; {machine_line()}.\n\n{table}\n")
    write_section(args.out, "train_speed", section)


if __name__ == "__main__":
    main()
