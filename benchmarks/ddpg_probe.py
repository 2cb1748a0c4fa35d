"""A three-minute DDPG probe: the training loop's speed with TrainSettings' DDPG defaults, and
whether the return improves at all, on the curriculum's empty stage (docs/training/ddpg.md).

    NUMBA_NUM_THREADS=1 python benchmarks/ddpg_probe.py --run /tmp/ddpg-probe [--steps 98304]

Trains ``--steps`` steps in a fresh run folder (validating every half of them, as training
does), then evaluates the untrained and the trained actor on 100 fixed empty-stage validation
tasks, and prints steps/s, the mean returns, success rates and the run's history as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--run", type=Path, required=True, help="a new run folder")
    p.add_argument("--steps", type=int, default=98_304)
    args = p.parse_args(argv)
    if (args.run / "state.json").exists():
        p.error(f"--run {args.run} holds a run already: the probe measures a fresh one")

    from agents.evaluate import evaluate, sb3_policy
    from agents.policy import load_policy
    from agents.train import TrainSettings, empty_tasks, new_model, stage, stage_env, train

    s = TrainSettings(algo="ddpg", eval_every=args.steps // 2, stage_budget=args.steps, stages=("empty",))
    val, config = empty_tasks("empty-val", 100, 2026), {"border": False}
    before = evaluate(sb3_policy(new_model(stage_env(stage("empty", 1), s, (1.0, 0.35), 0), s)), val, config)
    started = time.time()
    state = train(args.run, s, log=lambda *a: print(*a, file=sys.stderr, flush=True))
    wall = time.time() - started
    after = evaluate(sb3_policy(load_policy(args.run / "latest.zip")), val, config)
    print(json.dumps({"steps": state["timesteps"], "wall_s": round(wall, 1),
                      "steps_per_s": round(state["timesteps"] / wall, 1),
                      "return_before": round(before.mean_return, 2), "return_after": round(after.mean_return, 2),
                      "success_before": before.success_rate, "success_after": after.success_rate,
                      "history": state["history"]}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
