"""Every shipped policy on every validation set of the curriculum, at the paper's tolerance: what
each policy is good for, measured in one place rather than in each run's own log.

    NUMBA_NUM_THREADS=1 python benchmarks/policy_sets.py [--policies a.zip,b.zip] [--sets empty,static]

The sets are the stages' validation sets (``agents.stages.stage``): the empty stage's 500 tasks
(no walls, as it trains), the 240 static fragments, the 240 one-NPC fragments, the traffic set
(1-11 moving cars), the planners' logged queries, twelve 40 x 40 m windows of Map2 and Map3 that
no stage trains on, the reverse stage's goals all around and the lots stage's small stall lots
(these two for a policy trained with reverse gear; the forward-only ones cannot drive that car).
Each policy drives the env it was trained in (the options its checkpoint records, reverse gear
included) with 300 steps an episode. Results go to benchmarks/results/policy_sets.json, keyed by
the checkpoint's sha256, the set and the tolerance: a rerun evaluates only what is missing.
Writes the BENCHMARKS.md section ``policy_sets``.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
from pathlib import Path

from agents.evaluate import evaluate, sb3_policy
from agents.policy import DYNAMIC, LOTS, REVERSE, SHIPPED, STATIC, load_policy, trained_env_config
from agents.stages import QUERY_VALIDATION, stage
from polamp.sweeps import checkpoint_id
from report import BENCHMARKS_MD, ROOT, machine_line, shown, write_section
from scenarios.tolerance import TRAIN_TOLERANCE

RESULTS = ROOT / "benchmarks" / "results" / "policy_sets.json"
TOLERANCE = TRAIN_TOLERANCE.pair  # the paper's: 0.3 m, 10 degrees
MAX_STEPS = 300  # the training's episode limit (Schedule.max_steps)
POLICIES = (SHIPPED, STATIC, DYNAMIC, REVERSE, LOTS)
WINDOWS = [f"map{m}-window{k}" for m in (2, 3) for k in range(6)]


SETS = ("empty", "static", "one NPC", "traffic", "queries", "map windows", "reverse", "lots")
STAGE_OF = {"empty": "empty", "static": "static", "one NPC": "dynamic", "traffic": "dynamic", "reverse": "reverse",
            "lots": "lots"}


def task_set(name: str) -> tuple[list, dict]:
    """A set's scenes and the env options its stage validates it with. The stages are built with one
    training task (their validation sets do not depend on it, and 20,000 take a minute to draw)."""
    if name == "queries":
        return list(QUERY_VALIDATION), {}
    if name == "map windows":
        return list(WINDOWS), {}
    built = stage(STAGE_OF[name], n_empty_tasks=1)
    if name == "traffic":
        return built.report["traffic"], {}
    return built.validation, built.env


def reverses(config: dict) -> bool:
    return bool(config.get("reverse", False))


@functools.lru_cache(maxsize=1)
def policy(path: Path):
    """A checkpoint's model, loaded once for all its sets (the sets run one policy at a time)."""
    return load_policy(path)


def evaluate_set(path: Path, name: str) -> dict | None:
    """One policy on one set, or None where the set needs reverse gear and the policy drives forward
    only (a reverse policy drives every set in its car, as it trained the static stage)."""
    model = policy(path)
    trained = trained_env_config(model) or {}
    scenes, env = task_set(name)
    if reverses(env) and not reverses(trained):
        return None
    config = {**env, **trained, "max_steps": MAX_STEPS,
              "goal_tolerance": {"distance": TOLERANCE[0], "heading": TOLERANCE[1]}}
    result = evaluate(sb3_policy(model), scenes, config, name=name)
    return {"tasks": result.tasks, "success": result.success_rate, "collision": result.collision_rate,
            "timeout": result.timeout_rate, "reversed": result.reversed_rate}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policies", default=",".join(str(p) for p in POLICIES),
                        help="comma-separated checkpoints (default: the four shipped policies)")
    parser.add_argument("--sets", default=",".join(SETS), help=f"comma-separated, of {', '.join(SETS)}")
    parser.add_argument("--results", type=Path, default=RESULTS)
    parser.add_argument("--out", type=Path, default=BENCHMARKS_MD)
    args = parser.parse_args()
    sets = [s.strip() for s in args.sets.split(",") if s.strip()]
    unknown = [s for s in sets if s not in SETS]
    if unknown:
        parser.error(f"--sets: unknown {', '.join(unknown)}; choose from {', '.join(SETS)}")
    policies = [Path(p) for p in args.policies.split(",") if p]
    missing = [str(p) for p in policies if not p.is_file()]
    if missing:
        parser.error(f"--policies: no checkpoint at {', '.join(missing)}")
    done = json.loads(args.results.read_text()) if args.results.exists() else {}
    tol = f"{TOLERANCE[0]:g} m, {math.degrees(TOLERANCE[1]):g} deg, {MAX_STEPS} steps"
    for path in policies:
        entry = done.setdefault(checkpoint_id(path), {"file": shown(path), "sets": {}})
        for name in sets:
            key = f"{name} ({tol})"
            if key not in entry["sets"]:
                entry["sets"][key] = evaluate_set(path, name)
                args.results.parent.mkdir(parents=True, exist_ok=True)
                args.results.write_text(json.dumps(done, indent=1) + "\n")  # after each: an interrupted run resumes
                print(path.name, name, entry["sets"][key], flush=True)
    lines = ["| policy | sha256 | " + " | ".join(sets) + " |", "|---|---|" + "---:|" * len(sets)]
    for path in policies:
        entry = done[checkpoint_id(path)]
        cells = []
        for name in sets:
            r = entry["sets"][f"{name} ({tol})"]
            back = f", {100 * r['reversed']:.1f} % backed up" if r and r.get("reversed") else ""
            cells.append("n/a (other gear)" if r is None else
                         f"{100 * r['success']:.1f} % ({100 * r['collision']:.1f} % coll.{back}, {r['tasks']})")
        lines.append(f"| `{entry['file']}` | {checkpoint_id(path)} | " + " | ".join(cells) + " |")
    table = "\n".join(lines)
    print(table)
    write_section(args.out, "policy_sets", (
        "## The shipped policies on every validation set (`python benchmarks/policy_sets.py`)\n\n"
        f"Success at {tol} (collisions, the share of episodes that drove backwards faster than 0.5 m/s where "
        f"any did, tasks), each policy in the env its checkpoint records; the sets are the "
        "curriculum's validation sets (`agents.stages.stage`) and 40 x 40 m windows of Map2 and Map3 that no stage "
        f"trains on (their tasks are not checked for solvability). {machine_line()}.\n\n{table}\n"))


if __name__ == "__main__":
    main()
