"""Ship a run's best checkpoint with the package, with a record of how it was made.

The shipped file holds the policy's weights only: the run's SB3 zip less its optimiser state
(``agents.policy.write_weights_only``), which ``agents.policy.load_policy`` loads.
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import polamp_env.config as env_config
from agents.evaluate import evaluate, sb3_policy
from agents.policy import OPTIMIZER_ENTRY, SHIPPED, load_policy, write_weights_only
from agents.runs import run_init_steps
from agents.settings import PPOSettings
from agents.stages import policy_env, stage as make_stage, with_tolerance

PAPER = "success_paper_tolerance"  # a validation's success at the paper's tolerance, in state.json's best


def ship(run_dir: str | Path, stage_name: str, command: str, out: Path = SHIPPED, latest: bool = False,
         replace: bool = False) -> dict:
    """Copy ``best-<stage>.zip`` of the run (``latest``: its ``latest.zip``) to ``out`` as weights
    only (no optimiser state) and write ``<out>.json`` beside it: the command, the run's per-stage
    steps, wall time and validation success, the steps behind the copied file, and a fresh
    evaluation of it on the stage's validation set at the paper's tolerance. A run folder does
    not outlive the machine it trained on; a campaign's ``latest`` copied into the repository is
    what the next session continues it from (``polamp train --init-from``). A best is not shipped
    over a better one of the same stage (a continued run's best may be below its lineage's) unless
    ``replace``."""
    run = Path(run_dir)
    source = run / ("latest.zip" if latest else f"best-{stage_name}.zip")
    state = json.loads((run / "state.json").read_text())
    if not source.exists() or stage_name not in state.get("best", {}):
        raise FileNotFoundError(f"{source} (or the stage's entry in state.json) is missing: has the run validated "
                                f"stage {stage_name}?")
    if not latest and not replace and out.with_suffix(".json").exists():
        shipped = json.loads(out.with_suffix(".json").read_text())
        before, now = shipped.get("best", {}).get(PAPER), state["best"][stage_name][PAPER]
        if shipped.get("stage") == stage_name and before is not None and before > now:
            raise FileExistsError(f"{out} holds a better {stage_name} checkpoint ({before:.1%} at the paper's "
                                  f"tolerance, made by {shipped.get('made_by')!r}) than {source} ({now:.1%}); "
                                  "pass replace (polamp ship --replace) to overwrite it")
    timesteps = state["timesteps"] if latest else state["best"][stage_name]["timesteps"]
    init_steps = run_init_steps(state) or 0
    extra = state["settings"].get("extra", {})
    trained = policy_env([stage_name], PPOSettings(extra=extra))  # the stage's car with the run's options
    write_weights_only(source, out, env_overrides=trained)  # the file says which env its policy observes
    model = load_policy(out, *env_config.spaces(env_config.resolve(env_config.default_config(), trained)))
    current = make_stage(stage_name, 1)
    config = {"max_steps": state["settings"]["max_steps"], **current.env, **extra}
    if state["settings"].get("orientation") is False:  # a "w/o theta" run: validated on position only
        distance, heading = state["tolerances"][-1]
        config = with_tolerance(config, (distance, heading))
    result = evaluate(sb3_policy(model), current.validation, config, name=f"{stage_name}-val")
    record = {
        "file": out.name,
        "stage": stage_name,
        "weights_only": True,
        "contents": f"the policy's weights only: {source} without {OPTIMIZER_ENTRY} (the optimiser's state); "
                    "load it with agents.policy.load_policy (SB3's PPO.load asks for the optimiser); "
                    "training from it (--init-from) starts a fresh optimiser",
        "made_by": command,
        "settings": state["settings"],
        "best": state["best"][stage_name],
        "timesteps": timesteps,  # of the copied file, in its run
        "init_steps": init_steps,  # behind the checkpoint its run began from
        "lineage_timesteps": init_steps + timesteps,
        # the file the run began from, by content (its name may hold another file by now)
        "init_from": state["settings"].get("init_from"),
        "init_sha256": state.get("init_sha256"),
        "stages_completed": state["stages"],
        "history": state["history"],
        "validation_of_this_file": json.loads(result.to_json()),
        "validation_config": {k: v for k, v in config.items() if k != "max_steps"},
        "env_config": trained,
        "shipped": time.strftime("%Y-%m-%d %H:%M"),
        "machine": f"{platform.machine()}, Python {platform.python_version()}, 1 torch thread",
    }
    out.with_suffix(".json").write_text(json.dumps(record, indent=2, default=str) + "\n")
    return record
