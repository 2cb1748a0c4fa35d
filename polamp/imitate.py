"""``polamp imitate``: warm-start the steering policy from an expert that knows the moving cars.

1. Demonstrations: A*-CMP's local solver on the training tasks of one stage or several (say,
   the stall lots beside the corridors, for a policy that backs up), each replayed in its stage's
   training env (``planners.expert``), cached in the run folder.
2. Behaviour cloning of the policy mean (``agents.imitation``), starting from ``init_from``.
3. Validation on each stage's validation sets, at the first tolerance and the paper's.

The result, ``<run>/bc.zip``, is a full SB3 checkpoint for ``polamp train --init-from`` (PPO
fine-tuning). ``<run>/record.json`` holds the settings, the expert's solve rate, the losses and
the validations. Rerunning with the same settings reuses the cached demonstrations; other
settings in the same folder are refused, so one folder never mixes two experiments.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import torch

from agents.imitation import behaviour_clone
from agents.policy import stamp_env_config
from agents.settings import TOLERANCES, PPOSettings
from agents.stages import policy_env, stage, stage_env, validate
from agents.train import new_model
from planners.expert import Demos, expert_demos


@dataclass(frozen=True)
class ImitationSettings:
    stage: str = "dynamic"         # a curriculum stage, or several joined by commas
    tasks_per_set: int = 150       # expert tasks from each of a stage's training sets
    tasks_per_stage: int | None = None  # and at most this many from each stage
    expert_time_limit: float = 5.0  # s per task
    epochs: int = 30
    batch_size: int = 1024
    learning_rate: float = 3e-4
    init_from: str | None = None   # the policy to start from (its observation may be a prefix of ours)
    env: tuple = ()                # env config items (training env options), as sorted (key, value) pairs
    seed: int = 0


def imitate(run_dir: str | Path, settings: ImitationSettings, log=print) -> dict:
    run = Path(run_dir)
    run.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    wanted = json.loads(json.dumps(asdict(settings)))
    settings_path = run / "settings.json"
    if settings_path.exists() and json.loads(settings_path.read_text()) != wanted:
        raise ValueError(f"{run} holds an imitation run with other settings ({settings_path}); "
                         "use a new run folder")
    settings_path.write_text(json.dumps(wanted, indent=2))
    env_config = dict(settings.env)
    stages = [stage(name) for name in settings.stage.split(",")]
    train_settings = PPOSettings(stages=tuple(c.name for c in stages), extra=env_config,
                                 init_from=settings.init_from, seed=settings.seed)
    car = policy_env(stages, train_settings)  # refuses stages of two cars (say, one with reverse gear)
    demos_path = run / "demos.npz"
    started = time.time()
    if demos_path.exists():
        demos = Demos.load(demos_path)
        log(f"reusing {len(demos.obs):,} demonstration steps from {demos_path}")
    else:
        parts = []
        for current in stages:
            # each training set once, in the stage's order (a stage may list a set many times, and may
            # hold Scenes rather than names)
            sets = list({s if isinstance(s, str) else s.name: s for s in current.train}.values())
            parts.append(expert_demos(sets, {**current.env, **env_config}, settings.tasks_per_set,
                                      time_limit=settings.expert_time_limit, max_tasks=settings.tasks_per_stage))
        demos = Demos.concatenate(parts)
        demos.save(demos_path)
    demo_seconds = time.time() - started
    log(f"expert solved {demos.solved:.1%} of {len(demos.tasks)} tasks: {len(demos.obs):,} steps")
    venv = stage_env(stages[0], train_settings, TOLERANCES[0], settings.seed)
    model = new_model(venv, train_settings)
    stamp_env_config(model, car)  # bc.zip says which car it drives, as training's checkpoints do
    tolerances = (TOLERANCES[0], TOLERANCES[-1])

    def validations() -> tuple[dict, dict]:
        """Success per stage and tolerance, and the collision and backing-up rates beside it."""
        found = {f"{c.name} {t[0]:g} m": validate(model, c, train_settings, t) for c in stages for t in tolerances}
        if len(stages) == 1:  # one stage keeps the record's old keys
            found = {k.split(" ", 1)[1]: v for k, v in found.items()}
        return ({k: e.success_rate for k, e in found.items()},
                {k: {"collision": e.collision_rate, "reversed": e.reversed_rate} for k, e in found.items()})

    before, outcomes_before = validations()
    started = time.time()
    losses = behaviour_clone(model, demos.obs, demos.actions, settings.epochs, settings.batch_size,
                             settings.learning_rate, settings.seed)
    bc_seconds = time.time() - started
    after, outcomes_after = validations()
    model.save(run / "bc.zip")
    reached = sum(t["reached"] for t in demos.tasks) / max(len(demos.tasks), 1)
    record = {"settings": wanted, "expert_solved": demos.solved, "expert_reached": reached,
              "demo_steps": len(demos.obs),
              "demo_seconds": round(demo_seconds, 1), "bc_seconds": round(bc_seconds, 1), "losses": losses,
              "validation_before": before, "validation_after": after,
              "outcomes_before": outcomes_before, "outcomes_after": outcomes_after}
    (run / "record.json").write_text(json.dumps(record, indent=2))
    log(f"validation success before {before}, after behaviour cloning {after}; wrote {run / 'bc.zip'}")
    return record
