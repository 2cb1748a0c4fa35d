"""Does the reverse stage learn at all, and does the Reeds-Shepp shaping help? A short probe.

    NUMBA_NUM_THREADS=1 python benchmarks/reverse_probe.py --steps 200000 --progress euclidean reeds_shepp

Trains the ``reverse-near`` stage (agents.train; goals 3-12 m all around, reverse on) from scratch,
once per ``progress`` value with the same seed and steps, and validates each on the stage's 500
validation tasks and their goals behind and beside, at the stage's first tolerance (1.0 m / 20 deg)
and at the paper's (0.3 m / 10 deg). Writes docs/training/reverse-probe.json. A probe of minutes,
not a training run: the full runs are in docs/training/reverse.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import tempfile
import time
from pathlib import Path

from agents.train import TOLERANCES, TrainSettings, stage, train, validate

OUT = Path(__file__).resolve().parents[1] / "docs" / "training" / "reverse-probe.json"


def probe(progress: str, steps: int, n_envs: int, seed: int) -> dict:
    """Train ``steps`` on reverse-near with ``progress`` shaping; success rates afterwards."""
    settings = TrainSettings(stages=("reverse-near",), n_envs=n_envs, eval_every=steps, stage_budget=steps,
                             n_empty_tasks=5000, seed=seed, extra={"progress": progress})
    started = time.time()
    with tempfile.TemporaryDirectory() as run:
        train(run, settings, log=lambda *_: None)
        from stable_baselines3 import PPO

        model = PPO.load(Path(run) / "latest.zip", device="cpu")
    wall = time.time() - started
    current = stage("reverse-near", settings.n_empty_tasks)
    row = {"progress": progress, "steps": int(model.num_timesteps), "n_envs": n_envs, "seed": seed,
           "wall_s": round(wall, 1)}
    for label, tol in (("1.0m", TOLERANCES[0]), ("0.3m", TOLERANCES[-1])):
        for part, scenes in (("all", current.validation), *current.report.items()):
            result = validate(model, dataclasses.replace(current, validation=scenes), settings, tol)
            row[f"success_{part}_{label}"] = round(result.success_rate, 3)
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--envs", type=int, default=32)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--progress", nargs="+", default=["euclidean", "reeds_shepp"])
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    rows = json.loads(args.out.read_text()) if args.out.exists() else []
    for progress in args.progress:
        row = probe(progress, args.steps, args.envs, args.seed)
        print(json.dumps(row))
        rows.append(row)
        args.out.write_text(json.dumps(rows, indent=2) + "\n")
    print(f"wrote {args.out} (stage tolerance {math.degrees(TOLERANCES[0][1]):.0f} deg first)")


if __name__ == "__main__":
    main()
