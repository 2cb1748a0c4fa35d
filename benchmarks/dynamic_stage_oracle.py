"""How far could waiting take a policy on the dynamic stage? A wait-then-go oracle.

The dynamic stage's validation tasks (the 12 fragments, one adversarial NPC each) are where
#4's target (85 % success) is missed. This asks how much of the gap is timing: for every task
it stands the car still for w seconds (w = 0, 0.5, ..., ``--max-wait``) and then drives a
policy to the goal (RL-Steer: exactly an env episode started at that step, against the NPC's
known poses), within the episode's 300 steps in all. A task counts as solved by the oracle if
some w works. So the oracle's rate is what a policy that had learnt only *when* to set off
would reach, and a lower bound on how many tasks can be solved at all.

A second bound asks no policy: the expert, A*-CMP's local solver (``solve_local``: a lattice of
the car's own rollouts with exact knowledge of the NPC), plans from the start to the goal at the
validation's 0.3 m / 10 deg within the episode's 30 s (``--expert-time-limit`` s of search per
task). What it solves a forward-only car can solve; what it misses may still be solvable.

    python benchmarks/dynamic_stage_oracle.py [--checkpoint agents/checkpoints/polamp_ppo_dynamic.zip ...]
        [--expert-time-limit 10]

Results accumulate in benchmarks/results/dynamic_stage_oracle.json, one entry per policy file,
named by its path and the first 16 hex digits of its sha256 (a run replaces the entries of the
files it is given; a file retrained under the old name is another entry), and one per expert
time limit (made once; ``--expert`` makes it again), and the table shows them all.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
from datetime import date
from pathlib import Path

import numpy as np
from tqdm import tqdm

import scenarios
from planners import Problem, env_config_for, policy_net
from planners.astar_cmp import solve_local
from planners.steer import RLSteer
from polamp.sweeps import checkpoint_id
from report import BENCHMARKS_MD, ROOT, write_section

SETS = [f"fragment{k}-dyn-val" for k in range(12)]
TOLERANCES = {"1 m / 20 deg": (1.0, math.radians(20)), "0.3 m / 10 deg": (0.3, math.radians(10))}
EXPERT = "A*-CMP expert"


def oracle(net, scene_names: list[str], waits: np.ndarray, episode_steps: int = 300) -> dict:
    """Per tolerance: for each task, the shortest wait (s) after which the policy succeeds, or None."""
    found = {name: [] for name in TOLERANCES}
    for scene_name in tqdm(scene_names, desc="fragments", leave=False):
        scene = scenarios.load(scene_name)
        for task in scene.tasks:
            problem = Problem(scene, task.start, task.goal, task.npcs, horizon=episode_steps * 0.1 + 1)
            steer = RLSteer(net, problem.for_policy(env_config_for(net)))  # observed as the policy was trained
            starts, first_steps, limits = [], [], []
            for w in waits:
                if w == 0:
                    starts.append(task.start), first_steps.append(0), limits.append(episode_steps)
                    continue
                held = steer.hold(task.start[None], [0], float(w))[0]
                if not held.reached:   # the NPC runs into the standing car
                    starts.append(None), first_steps.append(None), limits.append(None)
                    continue
                starts.append(held.end), first_steps.append(held.last_step)
                limits.append(episode_steps - held.last_step)
            for name, tol in TOLERANCES.items():
                best = None
                for w, s, k, n in zip(waits, starts, first_steps, limits):
                    if s is None or n <= 0:
                        continue
                    seg = steer.steer(np.asarray(s)[None], [k], task.goal[None], tol, n)[0]
                    if seg.reached:
                        best = float(w)
                        break
                found[name].append(best)
    return found


def expert(scene_names: list[str], time_limit: float, episode_steps: int = 300) -> dict:
    """Per task at 0.3 m / 10 deg: the expert's plan duration (s) if it reached the goal within
    the episode, else None."""
    tol = TOLERANCES["0.3 m / 10 deg"]
    out = []
    for scene_name in tqdm(scene_names, desc="expert, fragments", leave=False):
        scene = scenarios.load(scene_name)
        for task in scene.tasks:
            problem = Problem(scene, task.start, task.goal, task.npcs, horizon=episode_steps * 0.1 + 1)
            local = solve_local(problem, task.start, 0, task.goal, tolerance=tol, time_limit=time_limit)
            steps = None if local is None else len(local.controls)
            out.append(None if steps is None or steps > episode_steps else steps * problem.dt)
    return {"0.3 m / 10 deg": out, "time_limit": time_limit}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", nargs="*", default=["agents/checkpoints/polamp_ppo_dynamic.zip"])
    parser.add_argument("--max-wait", type=float, default=10.0)
    parser.add_argument("--expert-time-limit", type=float, default=10.0, help="s of search per task")
    parser.add_argument("--expert", action="store_true", help="plan the expert's entry again")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "dynamic_stage_oracle.json")
    args = parser.parse_args()
    waits = np.arange(0.0, args.max_wait + 1e-9, 0.5)
    saved = json.loads(args.out.read_text()) if args.out.exists() else {}
    if saved and saved.get("waits") != waits.tolist():
        raise SystemExit(f"dynamic_stage_oracle.py: {args.out} holds results of waits up to {saved['waits'][-1]:g} s, "
                         f"not {args.max_wait:g} s: give this run its own --out, or delete that file")
    results = saved.get("results", {})
    for ckpt in args.checkpoint:
        path = Path(ckpt) if Path(ckpt).exists() else ROOT / ckpt
        if not path.exists():
            raise SystemExit(f"dynamic_stage_oracle.py: no checkpoint {ckpt}")
        results[f"{ckpt} (sha256 {checkpoint_id(path)})"] = oracle(policy_net(path), SETS, waits)
        args.out.write_text(json.dumps({**saved, "waits": waits.tolist(), "results": results}, indent=1))
    experts = saved.get("experts", {})  # time limit (s, as text) -> the expert's entry
    if args.expert or f"{args.expert_time_limit:g}" not in experts:
        experts[f"{args.expert_time_limit:g}"] = expert(SETS, args.expert_time_limit)
    args.out.write_text(json.dumps({"waits": waits.tolist(), "results": results, "experts": experts}, indent=1))
    lines = ["## Dynamic stage: a wait-then-go oracle (`python benchmarks/dynamic_stage_oracle.py`)", "",
             f"The {len(SETS)} fragments' dynamic validation tasks (one adversarial NPC each). \"go\": the policy "
             "drives from the start at once (what the validation measures). \"wait, then go\": the car first stands "
             f"still 0-{args.max_wait:g} s (0.5 s steps) and a task counts if some wait works, within 300 steps in "
             f"all. {EXPERT}: `solve_local` (exact knowledge of the NPC, the row's seconds of search per task; it "
             "may stand and wait) from the start, within the episode's 30 s: what a forward-only car can do at least. "
             f"{platform.machine()}, Python {platform.python_version()}, {date.today()}.", "",
             "| policy | tolerance | tasks | go | wait, then go | median wait of the oracle's successes, s |",
             "|---|---|---:|---:|---:|---:|"]
    for ckpt, per_tol in results.items():
        for name, best in per_tol.items():
            n = len(best)
            go = sum(b == 0.0 for b in best)
            any_ = [b for b in best if b is not None]
            median = f"{np.median(any_):.1f}" if any_ else "-"
            file, _, sha = ckpt.partition(" (")
            shown = f"`{file}`" + (f" ({sha}" if sha else "")
            lines.append(f"| {shown} | {name} | {n} | {100 * go / n:.1f} % | {100 * len(any_) / n:.1f} % | {median} |")
    for limit, entry in sorted(experts.items(), key=lambda item: float(item[0])):
        plans = entry["0.3 m / 10 deg"]
        solved = sum(d is not None for d in plans)
        share = 100 * solved / len(plans)
        lines.append(f"| {EXPERT}, {limit} s per task | 0.3 m / 10 deg | {len(plans)} | {share:.1f} % | - | - |")
    table = "\n".join(lines)
    print(table)
    write_section(BENCHMARKS_MD, "dynamic_stage_oracle", table + "\n")


if __name__ == "__main__":
    main()
